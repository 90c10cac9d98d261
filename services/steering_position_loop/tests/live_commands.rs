//! What the steering status says about the commands it follows: the tick of
//! the command (`command_tick`) and since when the loop has followed live
//! commands without a gap (`live_since_tick`), which the controller's
//! pre-steering wait counts from. Safe-state holds and stale commands are
//! not live.

use etna_contracts::{flags, PlatformState, Sample, SteeringStatus, VelocityCmd};
use etna_runtime::{Bus, ClockMode, Node, Outbox, StepContext};
use etna_scenario::{Scenario, DEFAULT_SCENARIO};
use etna_steering_position_loop::SteeringNode;
use std::path::Path;

fn valid<T: Sample>(mut s: T, tick: u64) -> T {
    s.header_mut().flags = flags::VALID;
    s.header_mut().tick = tick;
    s
}

/// A velocity command computed at `tick`, moving forward unless `hold`
/// (then the safe-state zero command a controller sends without a reference).
fn command(tick: u64, hold: bool) -> VelocityCmd {
    let mut c = valid(VelocityCmd::zeroed(), tick);
    if hold {
        c.header.flags |= flags::SAFE_STATE;
    } else {
        c.velocity = [0.3, 0.0, 0.0];
    }
    c
}

/// The status of one step at `tick` with `cmd` the newest command on the bus.
fn step(n: &mut SteeringNode, tick: u64, cmd: Option<VelocityCmd>) -> SteeringStatus {
    let bus = Bus {
        platform_state: Some(valid(PlatformState::zeroed(), tick)),
        velocity_cmd: cmd,
        ..Bus::default()
    };
    let mut out = Outbox::default();
    let ctx = StepContext {
        tick,
        now_ns: tick * 1_000_000,
        clock: ClockMode::Lockstep,
    };
    n.step(&ctx, &bus, &mut out);
    let mut s = out.steering_status.expect("a status every tick");
    // The runtime stamps the header on publishing.
    s.header.tick = tick;
    s.validate().expect("a valid status");
    s
}

#[test]
fn the_status_says_since_when_live_commands_arrive_and_a_gap_or_a_hold_ends_the_run() {
    let scenario = Scenario::parse(Path::new("live_commands.toml"), DEFAULT_SCENARIO).unwrap();
    let mut n = SteeringNode::from_scenario(&scenario).unwrap();
    // No command yet, then safe-state holds every 20 ticks: no live run.
    for tick in 0..100 {
        let s = step(&mut n, tick, None);
        assert_eq!((s.command_tick, s.live_since_tick), (0, 0), "tick {tick}");
    }
    for tick in 100..160 {
        let s = step(&mut n, tick, Some(command(tick - tick % 20, true)));
        assert_eq!(s.command_tick, tick - tick % 20);
        assert_eq!(s.live_since_tick, 0, "a hold is not live (tick {tick})");
    }
    // The first live command, computed at 160, arrives 7 ticks late (as
    // over a link), the next ones every 20 ticks: the run counts from the
    // first arrival.
    let mut newest = command(140, true);
    for tick in 160..300 {
        if (tick - 160) % 20 == 7 {
            newest = command(tick - 7, false);
        }
        let s = step(&mut n, tick, Some(newest));
        assert_eq!(s.command_tick, newest.header.tick, "tick {tick}");
        let expected = if tick < 167 { 0 } else { 167 };
        assert_eq!(s.live_since_tick, expected, "tick {tick}");
    }
    // The commands stop: once the newest is older than the watchdog the
    // loop holds and the run is over; the next command starts a new one.
    let last = newest;
    let mut stale_from = None;
    for tick in 300..400 {
        let s = step(&mut n, tick, Some(last));
        if s.live_since_tick == 0 {
            stale_from.get_or_insert(tick);
            assert_eq!(s.command_tick, 0, "tick {tick}");
        } else {
            assert!(
                stale_from.is_none(),
                "a run resumed at {tick} without a command"
            );
            assert_eq!(s.live_since_tick, 167, "tick {tick}");
        }
    }
    let stale_from = stale_from.expect("a stale command ends the run");
    assert!(
        stale_from > last.header.tick + 20,
        "held at {stale_from}, command of {}",
        last.header.tick
    );
    let s = step(&mut n, 400, Some(command(400, false)));
    assert_eq!((s.command_tick, s.live_since_tick), (400, 400));
}
