//! The `hal_ethercat` process, the HAL over the EtherCAT adapter, against
//! a ring of emulated drives on a veth pair (`etna_hal_ethercat::veth_ring`:
//! `ethercat_emulator` in a network namespace of its own, the process on
//! the raw-socket path of the other end): a command published on
//! `etna/hal/wheel_cmd` and `etna/hal/steering_cmd`, as the RTC loops
//! publish it, passes the generic HAL's rules, goes out in EtherCAT
//! frames, moves the emulated drives, and comes back as the measured
//! `etna/hal/platform_state`, which is not flagged simulated (the
//! adapter does not know that its drives are emulated). A drive fault
//! injected into the emulator puts the HAL in its safe state (every state
//! flagged `FAULT | SAFE_STATE`); a reset sample of another source than
//! etna-deploy is ignored, and `etna-deploy set hal-reset` brings the
//! drives back to following the commands. Realtime, 6 s.
//!
//! It needs root and iproute2 (see `VethRing`); without them it says why
//! and passes without running.

use etna_contracts::services::HAL_RESET;
use etna_contracts::{flags, HalResetCmd, PlatformState, Sample, SourceId, SteeringCmd, WheelCmd};
use etna_hal_ethercat::veth_ring::VethRing;
use etna_runtime::ipc::{self, OutputPort};
use etna_runtime::monotonic_ns;
use etna_tests::{bin, unique_prefix, workspace, Guarded};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const WHEEL_SPEED: [f64; 4] = [1.0, 1.5, -1.0, 0.5];
const STEERING: [f64; 4] = [0.1, -0.2, 0.3, -0.4];
/// HAL tick at which the emulator's drive 2 (wheel_fr) faults.
const FAULT_AT: u64 = 1_000;
/// Ticks the HAL must hold its safe state after a reset of a foreign source.
const HELD_AFTER_FOREIGN_RESET: u64 = 300;
/// Commands stop at this tick, before the HAL's 6 s end.
const LAST_COMMAND: u64 = 5_500;

/// Where the fault-and-reset sequence of the test is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Following commands, fault not injected yet.
    Healthy,
    /// Fault injected; waiting for the safe state.
    Injected,
    /// In the safe state; a foreign reset sent at this tick.
    ForeignReset(u64),
    /// etna-deploy set hal-reset started at this tick.
    OperatorReset(u64),
}

#[test]
fn hal_ethercat_carries_the_hal_contract_through_ethercat_frames_to_the_drives() {
    let _realtime = etna_tests::realtime_slot();
    let bus = workspace().join("config/ethercat/lru2.toml");
    if let Some(why) = crate::hw_emulated_mission::cannot_make_netns_and_veth() {
        eprintln!("hal_ethercat veth test skipped: {why}");
        return;
    }
    let mut ring = VethRing::new(&bin("ethercat_emulator"), &bus)
        .unwrap_or_else(|e| panic!("the emulator on a veth pair: {e}"));
    let dir = tempfile::tempdir().unwrap();
    // The shipped bus with a frame timeout of 20 ms instead of 2: this
    // test is about the contract, not about how fast a pulled cable is
    // noticed (hal_ethercat/tests/veth.rs), and an emulator process on a
    // loaded 2-core machine is sometimes off the CPU for longer than the
    // two cycles real drives never need.
    let patient_bus = dir.path().join("lru2.toml");
    let text = std::fs::read_to_string(&bus).unwrap();
    assert!(text.contains("cycle_us = 1000"));
    std::fs::write(
        &patient_bus,
        text.replace(
            "cycle_us = 1000",
            "cycle_us = 1000\nframe_timeout_us = 20000",
        ),
    )
    .unwrap();
    let log = dir.path().join("hal_ethercat.log");
    let prefix = unique_prefix("ecat");
    let mut cmd = Command::new(bin("hal_ethercat"));
    cmd.arg("--interface")
        .arg(&ring.adapter_end)
        .arg("--bus")
        .arg(&patient_bus)
        // As the graph runs the HAL: SCHED_FIFO (below the emulator's 50
        // would starve it; the runtime falls back where it is refused).
        .args(["--duration", "6", "--no-mlock", "--priority", "40"])
        .current_dir(workspace());
    let mut hal = Guarded::spawn(cmd, &prefix, &log);

    let node = ipc::create_node_with_prefix("ecat_test", &prefix).unwrap();
    let state = ipc::subscriber::<PlatformState>(&node, "etna/hal/platform_state").unwrap();
    let wheel = OutputPort::<WheelCmd>::new(&node, "etna/hal/wheel_cmd").unwrap();
    let steering = OutputPort::<SteeringCmd>::new(&node, "etna/hal/steering_cmd").unwrap();
    let rogue_reset = OutputPort::<HalResetCmd>::new(&node, HAL_RESET).unwrap();
    let mut last: Option<PlatformState> = None;
    let mut states = 0u64;
    let mut seq = 0u64;
    let mut phase = Phase::Healthy;
    let mut safe_state_at = None;
    let mut recovered_at = None;
    let mut operator = None;
    let end = Instant::now() + Duration::from_secs(30);
    // Commands for 5.5 s of HAL ticks, one per tick seen, as the RTC loops send them.
    while Instant::now() < end && last.is_none_or(|s| s.header.tick < LAST_COMMAND) {
        let mut fresh = false;
        while let Ok(Some(s)) = state.receive() {
            let s = *s.payload();
            if s.header.flags & flags::SAFE_STATE != 0 {
                safe_state_at.get_or_insert(s.header.tick);
            } else if matches!(phase, Phase::OperatorReset(_)) {
                recovered_at.get_or_insert(s.header.tick);
            }
            last = Some(s);
            states += 1;
            fresh = true;
        }
        let Some(s) = last.filter(|_| fresh) else {
            std::thread::sleep(Duration::from_micros(200));
            continue;
        };
        let tick = s.header.tick;
        let safe = s.header.flags & flags::SAFE_STATE != 0;
        phase = match phase {
            Phase::Healthy if tick >= FAULT_AT => {
                ring.inject("fault 2 0x2310");
                Phase::Injected
            }
            Phase::Injected if safe => {
                let mut r = HalResetCmd::zeroed();
                r.header.flags = flags::VALID;
                r.header.seq = 1;
                r.header.source_id = SourceId::Lbmpc as u32;
                rogue_reset.publish(&r).unwrap();
                Phase::ForeignReset(tick)
            }
            Phase::ForeignReset(at) if tick >= at + HELD_AFTER_FOREIGN_RESET => {
                assert!(
                    safe,
                    "the safe state left at tick {tick} without the operator's reset"
                );
                let mut set = Command::new(bin("etna-deploy"));
                set.args(["set", "hal-reset"])
                    .env(ipc::PREFIX_ENV, &prefix)
                    .current_dir(workspace())
                    .stdout(Stdio::piped())
                    .stderr(Stdio::piped());
                operator = Some(set.spawn().expect("etna-deploy set hal-reset starts"));
                Phase::OperatorReset(tick)
            }
            p => p,
        };
        seq += 1;
        let mut w = WheelCmd::zeroed();
        w.speed = WHEEL_SPEED;
        let mut st = SteeringCmd::zeroed();
        st.angle = STEERING;
        for (h, source) in [
            (w.header_mut(), SourceId::WheelTorqueInterface),
            (st.header_mut(), SourceId::SteeringPositionLoop),
        ] {
            h.flags = flags::VALID;
            h.seq = seq;
            h.tick = tick;
            h.stamp_ns = monotonic_ns();
            h.input_stamp_ns = s.header.stamp_ns;
            h.source_id = source as u32;
        }
        wheel.publish(&w).unwrap();
        steering.publish(&st).unwrap();
        std::thread::sleep(Duration::from_micros(200));
    }
    let reset = operator
        .expect("the fault was never answered by the safe state")
        .wait_with_output()
        .unwrap();
    assert!(
        reset.status.success(),
        "etna-deploy set hal-reset failed: {}",
        String::from_utf8_lossy(&reset.stderr)
    );
    assert!(
        matches!(phase, Phase::OperatorReset(_)),
        "the test ended in {phase:?}"
    );
    let safe_at = safe_state_at.expect("a safe state");
    let (Phase::OperatorReset(reset_at), Some(back_at)) = (phase, recovered_at) else {
        panic!("no recovery after the operator's reset ({phase:?})");
    };
    assert!(
        (FAULT_AT..FAULT_AT + 10).contains(&safe_at),
        "fault injected at tick {FAULT_AT}, safe state from {safe_at}"
    );
    let last = last.expect("no platform state from hal_ethercat");
    let status = hal
        .wait_timeout(Duration::from_secs(30))
        .expect("hal_ethercat did not end");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "hal_ethercat failed:\n{text}");
    for said in [
        "faults reset, hardware active again",
        "reset samples ignored (invalid, or not from etna-deploy): 1",
        "operator resets that brought them back: 1",
    ] {
        assert!(text.contains(said), "the log lacks `{said}`:\n{text}");
    }
    assert!(
        last.header.tick >= LAST_COMMAND && states > 3_000,
        "{states} states, last tick {}",
        last.header.tick
    );
    assert_eq!(
        last.header.flags & (flags::SIMULATED | flags::SAFE_STATE),
        0,
        "flags {:#x} at tick {}:\n{text}",
        last.header.flags,
        last.header.tick
    );
    for i in 0..4 {
        assert!(
            (last.wheel_speed[i] - WHEEL_SPEED[i]).abs() < 1e-3,
            "wheel {i}: {} rad/s measured, {} commanded",
            last.wheel_speed[i],
            WHEEL_SPEED[i]
        );
        assert!(
            (last.steering_angle[i] - STEERING[i]).abs() < 1e-4,
            "steering {i}: {} rad",
            last.steering_angle[i]
        );
    }
    eprintln!(
        "hal_ethercat over veth: {states} platform states to tick {}, safe state from tick \
         {safe_at} (fault at {FAULT_AT}), etna-deploy set hal-reset started at tick {reset_at}, \
         commands followed again from tick {back_at}; at the end wheels \
         {:?} rad/s, steering {:?} rad",
        last.header.tick, last.wheel_speed, last.steering_angle
    );
}
