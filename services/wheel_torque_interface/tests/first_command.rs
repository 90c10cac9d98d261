//! Start-up of the wheel interface: before the first command of either mode
//! exists the wheels get zero, but no stale-command fault is counted; once a
//! command has been seen, its absence is stale again.

use etna_contracts::{
    flags, wrench_kind, PlatformState, PlatformWrench, Sample, SteeringStatus, VelocityCmd,
    WheelCmd,
};
use etna_runtime::{Bus, ClockMode, Node, Outbox, StepContext};
use etna_scenario::{Scenario, DEFAULT_SCENARIO};
use etna_wheel_torque_interface::WheelNode;
use std::path::Path;

fn node(extra: &str) -> WheelNode {
    let text = format!("{DEFAULT_SCENARIO}\n{extra}\n");
    WheelNode::from_scenario(&Scenario::parse(Path::new("first_command.toml"), &text).unwrap())
        .unwrap()
}

fn valid<T: Sample>(mut s: T, tick: u64) -> T {
    s.header_mut().flags = flags::VALID;
    s.header_mut().tick = tick;
    s
}

/// HAL state and a consistent, straight steering status, as at every start.
fn bus(tick: u64) -> Bus {
    let mut status = SteeringStatus::zeroed();
    status.direction = [1.0; 4];
    status.consistent = 1;
    Bus {
        platform_state: Some(valid(PlatformState::zeroed(), tick)),
        steering_status: Some(valid(status, tick.saturating_sub(1))),
        ..Bus::default()
    }
}

fn step(n: &mut WheelNode, tick: u64, bus: &Bus) -> WheelCmd {
    let mut out = Outbox::default();
    let ctx = StepContext {
        tick,
        now_ns: tick * 1_000_000,
        clock: ClockMode::Lockstep,
    };
    n.step(&ctx, bus, &mut out);
    out.wheel_cmd.expect("a wheel command every tick")
}

/// The node configured by `extra` waits for its first command, follows the
/// one `command` puts on the bus (`live` reads the output it drives), then
/// counts its absence as stale.
fn waits_without_faults_then_counts_stale(
    extra: &str,
    command: impl Fn(&mut Bus, u64),
    live: impl Fn(&WheelCmd) -> [f64; 4],
) {
    let mut n = node(extra);
    // 200 ticks before the OBC's first command: longer than the 118–154 a
    // process graph needs to start the tracking controller.
    for tick in 0..200 {
        let cmd = step(&mut n, tick, &bus(tick));
        assert_eq!((cmd.speed, cmd.torque), ([0.0; 4], [0.0; 4]), "tick {tick}");
        assert!(cmd.header.flags & flags::SAFE_STATE != 0, "tick {tick}");
        assert_eq!(cmd.header.flags & flags::STALE_INPUT, 0, "tick {tick}");
        assert_eq!(cmd.faults, 0, "tick {tick}");
    }
    assert_eq!(n.counter_values().stale_command, 0);
    assert_eq!(n.faults(), 0);

    // The first command arrives and is followed.
    let mut b = bus(200);
    command(&mut b, 199);
    let cmd = step(&mut n, 200, &b);
    assert!(live(&cmd).iter().all(|s| *s > 0.0), "{cmd:?}");
    assert_eq!(n.faults(), 0);

    // Then it goes missing: zero output and a stale fault per tick.
    for tick in 201..211 {
        let cmd = step(&mut n, tick, &bus(tick));
        assert_eq!(live(&cmd), [0.0; 4]);
        assert!(cmd.header.flags & flags::STALE_INPUT != 0);
    }
    assert_eq!(n.counter_values().stale_command, 10);
    assert_eq!(n.faults(), 10);
}

#[test]
fn velocity_mode_counts_no_stale_command_before_the_first_one() {
    waits_without_faults_then_counts_stale(
        "",
        |b, tick| {
            let mut v = VelocityCmd::zeroed();
            v.velocity = [0.3, 0.0, 0.0];
            b.velocity_cmd = Some(valid(v, tick));
        },
        |cmd| cmd.speed,
    );
}

#[test]
fn torque_mode_counts_no_stale_command_before_the_first_one() {
    waits_without_faults_then_counts_stale(
        "[wheels]\nmode = \"torque\"\nswitching = \"fixed\"",
        |b, tick| {
            let mut w = PlatformWrench::zeroed();
            w.kind = wrench_kind::BODY;
            w.wrench = [100.0, 0.0, 0.0];
            b.platform_wrench = Some(valid(w, tick));
        },
        |cmd| cmd.torque,
    );
}
