//! Rogue publishers on every command service: while the default graph
//! (deploy/graphs/sim.toml) drives the figure-of-eight on the realtime
//! clock, a thread of this test joins its iceoryx2 prefix as a second
//! publisher of every command service and sends, in turn, NaN, out-of-range,
//! stale-stamped and well-formed samples, the first three and half of the
//! well-formed ones forging the producer's source in their header, the
//! other half naming a source that produces no command (the ekf).
//!
//! Every one of them is dropped by its consumers as foreign and counted
//! there (`Diag::foreign_samples`): at the HAL as many as were sent on its
//! three actuator services (all but the few a stall may overwrite unread,
//! [`RECEIVED_AT_LEAST`]), and none reached an actuator command: the HAL
//! neither refused a non-finite command nor clipped one (none got as far
//! as its rules). The RTC loops count theirs the same way, and the mission
//! tracks as without the rogue.

use etna_contracts::services::{command_producers, COMMAND_SERVICES};
use etna_contracts::{
    flags, ArmCmd, ArmModeCmd, ArmReference, LbmpcModeCmd, PlatformState, PlatformWrench, Sample,
    SourceId, SteeringCmd, SteeringRef, VelocityCmd, WheelCmd, MAX_ARM_JOINTS, N_WHEELS,
};
use etna_runtime::ipc::{self, IpcNode, OutputPort, ZeroCopySend};
use etna_runtime::monotonic_ns;
use etna_tests::{
    default_graph_scored_after_3_s, deploy_run_command, read_metrics, unique_prefix, Guarded,
};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// Realtime run length, s.
const DURATION_S: &str = "10";
/// The rogue sends one sample per command service every period: far longer
/// than the consumers' 1 ms cycle, so that a consumer's depth-1 queue
/// (a realtime consumer keeps one unread sample per publisher) never
/// overwrites an unread rogue sample and every one sent is also received.
const ROGUE_PERIOD: Duration = Duration::from_millis(20);
/// Rounds sent (4 s), unless the HAL reaches [`LAST_TICK`] first.
const ROUNDS: usize = 200;
/// The rogue stops at this HAL tick, 1.5 s before the run ends, so that
/// every sample it sent is received before the consumers stop.
const LAST_TICK: u64 = 8_500;
/// Tracking RMSE after 3 s of the figure-of-eight, realtime, without a rogue:
/// 0.0044 m measured (docs/reliability.md); the bound leaves room for the
/// scheduling noise of a loaded 2-core machine.
const RMSE_AT_MOST_M: f64 = 0.02;
/// Share of the rogue samples a consumer must have received and dropped.
/// A realtime consumer's depth-1 queue keeps one unread sample per
/// publisher: when the machine keeps a consumer off its CPU for longer than
/// [`ROGUE_PERIOD`], the rogue's next sample replaces the unread one, which
/// is then neither received nor counted (nor acted on). CI saw this once:
/// 390 of 400 at the steering loop. That no rogue sample reached an
/// actuator is shown at the HAL by its rules' counters, which the rogue's
/// NaN and out-of-range samples would have raised.
const RECEIVED_AT_LEAST: f64 = 0.95;

/// The kinds of rogue sample, sent in turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    /// A float field NaN (the mode commands have none: an unknown mode).
    NaN,
    /// Far beyond the limits (refused by validation or clipped by the HAL, if it got there).
    OutOfRange,
    /// Stamped 2 s (2000 ticks) in the past.
    Stale,
    /// Valid, current tick, newest sequence, the producer's source forged.
    ForgedSource,
    /// Valid, current tick, from the ekf, which produces no command.
    ForeignSource,
}

const KINDS: [Kind; 5] = [
    Kind::NaN,
    Kind::OutOfRange,
    Kind::Stale,
    Kind::ForgedSource,
    Kind::ForeignSource,
];

/// A command sample type as the rogue corrupts it.
trait Rogue: Sample + ZeroCopySend + std::fmt::Debug + Copy + 'static {
    const SERVICE: &'static str;
    /// Sets a float field to NaN; `false` if the type has none.
    fn poison(&mut self) -> bool;
    fn out_of_range(&mut self);
    /// What a valid sample of the type needs beyond zeros and the header.
    fn complete(&mut self, _seq: u64) {}
}

impl Rogue for SteeringCmd {
    const SERVICE: &'static str = "etna/hal/steering_cmd";
    fn poison(&mut self) -> bool {
        self.angle[0] = f64::NAN;
        true
    }
    fn out_of_range(&mut self) {
        self.angle = [4.0; N_WHEELS];
    }
}

impl Rogue for WheelCmd {
    const SERVICE: &'static str = "etna/hal/wheel_cmd";
    fn poison(&mut self) -> bool {
        self.speed[1] = f64::NAN;
        true
    }
    fn out_of_range(&mut self) {
        self.speed = [1.0e3; N_WHEELS];
    }
}

impl Rogue for ArmCmd {
    const SERVICE: &'static str = "etna/hal/arm_cmd";
    fn poison(&mut self) -> bool {
        self.n_joints = 6;
        self.tau[2] = f64::NAN;
        true
    }
    fn out_of_range(&mut self) {
        self.n_joints = 6;
        self.tau = [1.0e3; MAX_ARM_JOINTS];
    }
}

impl Rogue for VelocityCmd {
    const SERVICE: &'static str = "etna/obc/velocity_cmd";
    fn poison(&mut self) -> bool {
        self.velocity[0] = f64::NAN;
        true
    }
    fn out_of_range(&mut self) {
        self.velocity = [50.0, 0.0, 20.0];
    }
}

impl Rogue for PlatformWrench {
    const SERVICE: &'static str = "etna/rtc/platform_wrench";
    fn poison(&mut self) -> bool {
        self.wrench[0] = f64::NAN;
        true
    }
    fn out_of_range(&mut self) {
        self.wrench = [1.0e5; 3];
    }
}

impl Rogue for SteeringRef {
    const SERVICE: &'static str = "etna/rtc/steering_ref";
    fn poison(&mut self) -> bool {
        self.beta = f64::NAN;
        true
    }
    fn out_of_range(&mut self) {
        self.nu = 100.0;
        self.kappa = 1.0e3;
    }
}

impl Rogue for ArmReference {
    const SERVICE: &'static str = "etna/obc/arm_reference";
    fn poison(&mut self) -> bool {
        self.q[0] = f64::NAN;
        true
    }
    fn out_of_range(&mut self) {
        self.n_joints = 6;
        self.q = [100.0; MAX_ARM_JOINTS];
    }
}

impl Rogue for ArmModeCmd {
    const SERVICE: &'static str = "etna/obc/arm_mode";
    fn poison(&mut self) -> bool {
        false
    }
    fn out_of_range(&mut self) {
        self.mode = 99;
    }
    fn complete(&mut self, seq: u64) {
        self.request_id = seq as u32;
    }
}

impl Rogue for LbmpcModeCmd {
    const SERVICE: &'static str = "etna/obc/lbmpc_mode";
    fn poison(&mut self) -> bool {
        false
    }
    fn out_of_range(&mut self) {
        self.mode = 99;
    }
}

/// What the rogue knows of the graph: the newest platform state.
#[derive(Clone, Copy)]
struct Now {
    tick: u64,
    state_stamp_ns: u64,
}

/// The rogue sample of `kind` at `now`, sequence `seq`.
fn sample<T: Rogue>(kind: Kind, now: Now, seq: u64) -> T {
    let producer = command_producers(T::SERVICE)[0];
    let mut s = T::zeroed();
    s.complete(seq);
    let h = s.header_mut();
    h.flags = flags::VALID;
    // Newer than anything the producer sent: it would win if it got in.
    h.seq = (1 << 40) + seq;
    h.tick = now.tick;
    h.stamp_ns = monotonic_ns();
    h.input_stamp_ns = now.state_stamp_ns;
    h.source_id = producer as u32;
    match kind {
        Kind::NaN => {
            if !s.poison() {
                s.out_of_range();
            }
        }
        Kind::OutOfRange => s.out_of_range(),
        Kind::Stale => {
            let h = s.header_mut();
            h.tick = now.tick.saturating_sub(2000);
            h.stamp_ns = h.stamp_ns.saturating_sub(2_000_000_000);
        }
        Kind::ForgedSource => {}
        Kind::ForeignSource => s.header_mut().source_id = SourceId::Ekf as u32,
    }
    s
}

/// One rogue port: sends and counts per kind.
struct Port<T: Rogue> {
    port: OutputPort<T>,
    sent: BTreeMap<Kind, u64>,
}

impl<T: Rogue> Port<T> {
    fn new(node: &IpcNode) -> Self {
        // What the rogue calls well-formed passes every check of a consumer.
        let ok: T = sample(
            Kind::ForgedSource,
            Now {
                tick: 1,
                state_stamp_ns: 1,
            },
            1,
        );
        assert!(ok.validate().is_ok(), "{}: {:?}", T::SERVICE, ok.validate());
        Self {
            port: OutputPort::new(node, T::SERVICE).unwrap(),
            sent: BTreeMap::new(),
        }
    }

    fn send(&mut self, kind: Kind, now: Now, seq: u64) {
        self.port.publish(&sample::<T>(kind, now, seq)).unwrap();
        *self.sent.entry(kind).or_default() += 1;
    }
}

/// Sent per service, per kind.
type Sent = BTreeMap<&'static str, BTreeMap<Kind, u64>>;

/// Waits (bounded) until the HAL ticks and the producers of the HAL's
/// commands and of the velocity command have been heard, then sends
/// [`ROUNDS`] rounds on every command service.
fn rogue(prefix: &str, log: &Path) -> Sent {
    let node = ipc::create_node_with_prefix("rogue", prefix).unwrap();
    let state = ipc::subscriber::<PlatformState>(&node, "etna/hal/platform_state").unwrap();
    let steer = ipc::subscriber::<SteeringCmd>(&node, SteeringCmd::SERVICE).unwrap();
    let wheel = ipc::subscriber::<WheelCmd>(&node, WheelCmd::SERVICE).unwrap();
    let arm = ipc::subscriber::<ArmCmd>(&node, ArmCmd::SERVICE).unwrap();
    let velocity = ipc::subscriber::<VelocityCmd>(&node, VelocityCmd::SERVICE).unwrap();
    let mut now = Now {
        tick: 0,
        state_stamp_ns: 0,
    };
    let mut heard = [false; 4];
    let start = Instant::now();
    while !heard.iter().all(|h| *h) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the graph's producers were not heard within 60 s (heard {heard:?}):\n{}",
            std::fs::read_to_string(log).unwrap_or_default()
        );
        while let Ok(Some(s)) = steer.receive() {
            heard[0] |= s.payload().header.source_id == SourceId::SteeringPositionLoop as u32;
        }
        while let Ok(Some(s)) = wheel.receive() {
            heard[1] |= s.payload().header.source_id == SourceId::WheelTorqueInterface as u32;
        }
        while let Ok(Some(s)) = arm.receive() {
            heard[2] |= s.payload().header.source_id == SourceId::ArmTorqueLoop as u32;
        }
        while let Ok(Some(s)) = velocity.receive() {
            heard[3] |= s.payload().header.source_id == SourceId::Lbmpc as u32;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // The consumers have taken a genuine sample of each by now.
    std::thread::sleep(Duration::from_millis(100));
    drop((steer, wheel, arm, velocity));

    let mut steering = Port::<SteeringCmd>::new(&node);
    let mut wheel = Port::<WheelCmd>::new(&node);
    let mut arm = Port::<ArmCmd>::new(&node);
    let mut velocity = Port::<VelocityCmd>::new(&node);
    let mut wrench = Port::<PlatformWrench>::new(&node);
    let mut steering_ref = Port::<SteeringRef>::new(&node);
    let mut arm_ref = Port::<ArmReference>::new(&node);
    let mut arm_mode = Port::<ArmModeCmd>::new(&node);
    let mut lbmpc_mode = Port::<LbmpcModeCmd>::new(&node);
    let mut release = Instant::now();
    for round in 0..ROUNDS {
        while let Ok(Some(s)) = state.receive() {
            now = Now {
                tick: s.payload().header.tick,
                state_stamp_ns: s.payload().header.stamp_ns,
            };
        }
        if now.tick > LAST_TICK {
            // Whatever is sent now might come after the HAL's last cycle.
            break;
        }
        let seq = round as u64 + 1;
        // Each service goes through the kinds at its own offset, so that
        // every kind is on every service in every five rounds.
        let kind = |offset: usize| KINDS[(round + offset) % KINDS.len()];
        steering.send(kind(0), now, seq);
        wheel.send(kind(1), now, seq);
        arm.send(kind(2), now, seq);
        velocity.send(kind(3), now, seq);
        wrench.send(kind(4), now, seq);
        steering_ref.send(kind(0), now, seq);
        arm_ref.send(kind(1), now, seq);
        arm_mode.send(kind(2), now, seq);
        lbmpc_mode.send(kind(3), now, seq);
        release += ROGUE_PERIOD;
        std::thread::sleep(release.saturating_duration_since(Instant::now()));
    }
    let sent: Sent = [
        (SteeringCmd::SERVICE, steering.sent),
        (WheelCmd::SERVICE, wheel.sent),
        (ArmCmd::SERVICE, arm.sent),
        (VelocityCmd::SERVICE, velocity.sent),
        (PlatformWrench::SERVICE, wrench.sent),
        (SteeringRef::SERVICE, steering_ref.sent),
        (ArmReference::SERVICE, arm_ref.sent),
        (ArmModeCmd::SERVICE, arm_mode.sent),
        (LbmpcModeCmd::SERVICE, lbmpc_mode.sent),
    ]
    .into_iter()
    .collect();
    sent
}

/// `foreign_samples`, `faults` and the named counters of the last
/// `etna/diag/<process>` sample recorded.
fn last_diag(recording: &Path, process: &str) -> (u64, u64, BTreeMap<String, u64>) {
    let topic = format!("etna/diag/{process}");
    let rec = etna_telemetry::read_recording(recording).unwrap();
    let last = rec
        .messages
        .iter()
        .rfind(|m| m.topic == topic)
        .unwrap_or_else(|| panic!("{topic} not recorded"));
    let d: serde_json::Value = serde_json::from_slice(&last.payload).unwrap();
    let counters = d["counter_names"]
        .as_array()
        .unwrap()
        .iter()
        .zip(d["counters"].as_array().unwrap())
        .filter(|(n, _)| !n.as_str().unwrap().is_empty())
        .map(|(n, v)| (n.as_str().unwrap().to_string(), v.as_u64().unwrap()))
        .collect();
    (
        d["foreign_samples"].as_u64().expect("foreign_samples"),
        d["faults"].as_u64().expect("faults"),
        counters,
    )
}

fn total(sent: &Sent, services: &[&str]) -> u64 {
    services.iter().map(|s| sent[s].values().sum::<u64>()).sum()
}

/// `consumer` dropped as foreign at most what was sent to it, and all but
/// what its depth-1 queues may have lost to a stall ([`RECEIVED_AT_LEAST`]).
fn assert_dropped(consumer: &str, dropped: u64, sent: u64) {
    assert!(
        dropped <= sent && dropped as f64 >= RECEIVED_AT_LEAST * sent as f64,
        "{consumer}: {dropped} rogue samples dropped as foreign of {sent} sent"
    );
    if dropped < sent {
        eprintln!(
            "rogue: {consumer} received {dropped} of {sent}: the rest were overwritten unread \
             in its depth-1 queues while it was off the CPU"
        );
    }
}

#[test]
fn rogue_samples_on_every_command_service_never_reach_an_actuator_and_are_counted() {
    let _realtime = etna_tests::realtime_slot();
    let dir = tempfile::tempdir().unwrap();
    let graph = default_graph_scored_after_3_s(dir.path());
    let out = dir.path().join("out");
    let log = dir.path().join("deploy.log");
    let prefix = unique_prefix("rogue");
    let cmd = deploy_run_command(&graph, DURATION_S, &out);
    let mut g = Guarded::spawn(cmd, &prefix, &log);

    let sent = rogue(&prefix, &log);
    let status = g
        .wait_timeout(Duration::from_secs(90))
        .expect("etna-deploy did not finish within 90 s");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        status.success(),
        "the graph failed under the rogue:\n{text}"
    );

    for service in COMMAND_SERVICES {
        let kinds = &sent[service];
        assert!(
            KINDS
                .iter()
                .all(|k| kinds.get(k).copied().unwrap_or(0) >= 30),
            "{service}: {kinds:?}"
        );
    }
    let recording = out.join("recording.mcap");
    let hal_services = [
        "etna/hal/steering_cmd",
        "etna/hal/wheel_cmd",
        "etna/hal/arm_cmd",
    ];
    let (foreign, _, hal) = last_diag(&recording, "hal_sim");
    // The rogue samples sent to the HAL were received and dropped as
    // foreign, and none got as far as the HAL's rules: a NaN would have
    // been refused, an out-of-range value clipped (the figure-of-eight
    // itself stays within the limits).
    assert_dropped("hal_sim", foreign, total(&sent, &hal_services));
    assert_eq!(
        (hal["refused_non_finite"], hal["clipped"]),
        (0, 0),
        "{hal:?}"
    );
    // The RTC loops drop theirs alike (the figure-of-eight's arm loop
    // reads no arm reference or mode, and nothing reads the LB-MPC mode).
    let (steering, ..) = last_diag(&recording, "steering_position_loop");
    assert_dropped(
        "steering_position_loop",
        steering,
        total(&sent, &["etna/obc/velocity_cmd", "etna/rtc/steering_ref"]),
    );
    let (wheel, ..) = last_diag(&recording, "wheel_torque_interface");
    assert_dropped(
        "wheel_torque_interface",
        wheel,
        total(
            &sent,
            &[
                "etna/obc/velocity_cmd",
                "etna/rtc/platform_wrench",
                "etna/rtc/steering_ref",
            ],
        ),
    );
    let m = read_metrics(&out);
    let rmse = m["rmse_translation_m"].as_f64().unwrap();
    assert!(
        m["samples"].as_u64().unwrap() > 100 && rmse <= RMSE_AT_MOST_M,
        "tracking under the rogue: RMSE {rmse} m over {} samples",
        m["samples"]
    );
    eprintln!(
        "rogue: sent {} on the HAL's services, {} in all; dropped as foreign: hal_sim {foreign}, \
         steering_position_loop {steering}, wheel_torque_interface {wheel}; RMSE {rmse:.4} m",
        total(&sent, &hal_services),
        total(&sent, &COMMAND_SERVICES),
    );
}
