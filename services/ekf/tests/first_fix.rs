//! The estimator starts from its first absolute pose fix: nothing is
//! published before it, and the first estimate is the fix.

use etna_contracts::{flags, GroundTruth, PlatformState, Sample};
use etna_ekf::EkfNode;
use etna_runtime::{Bus, ClockMode, Node, Outbox, StepContext, Topic};
use etna_scenario::Scenario;
use std::path::Path;

/// No `[simulator]` section: the estimator must not need one.
const SCENARIO: &str = r#"
[scenario]
name = "estimator"
duration_s = 1.0
[trajectory]
kind = "figure_eight"
[estimator]
rate_hz = 100
"#;

fn ctx(tick: u64) -> StepContext {
    StepContext {
        tick,
        now_ns: tick * 1_000_000,
        clock: ClockMode::Lockstep,
    }
}

fn valid<T: Sample>(mut s: T, tick: u64) -> T {
    s.header_mut().flags = flags::VALID;
    s.header_mut().tick = tick;
    s
}

/// Standing still: steering straight, wheels at rest.
fn standing(tick: u64) -> PlatformState {
    valid(PlatformState::zeroed(), tick)
}

fn fix(pose: [f64; 3], tick: u64) -> GroundTruth {
    let mut g = GroundTruth::zeroed();
    g.position = [pose[0], pose[1], 0.0];
    g.orientation_rpy = [0.0, 0.0, pose[2]];
    valid(g, tick)
}

#[test]
fn publishes_nothing_before_the_first_fix_then_starts_at_it() {
    let s = Scenario::parse(Path::new("estimator.toml"), SCENARIO).unwrap();
    let mut node = EkfNode::from_scenario(&s).unwrap();
    assert!(node.inputs().contains(Topic::ground_truth));
    let mut bus = Bus::default();
    // 100 Hz: ticks 0, 10, 20 are publication ticks. Without a fix (and with
    // an invalid one at tick 10) nothing comes out.
    for tick in 0..=20 {
        bus.platform_state = Some(standing(tick));
        bus.ground_truth = (tick == 10).then(|| {
            let mut g = fix([1.0, 2.0, 0.5], tick);
            g.header.flags = 0;
            g
        });
        let mut out = Outbox::default();
        node.step(&ctx(tick), &bus, &mut out);
        assert!(
            out.pose.is_none(),
            "pose published at tick {tick} before any fix"
        );
    }
    // The first valid fix arrives at tick 25; the estimate starts there and,
    // standing still, stays there. Later fixes do not reset it.
    let mut published = Vec::new();
    for tick in 21..=40 {
        bus.platform_state = Some(standing(tick));
        bus.ground_truth = match tick {
            25 => Some(fix([1.0, 2.0, 0.5], tick)),
            35 => Some(fix([9.0, 9.0, 0.0], tick)),
            _ => None,
        };
        let mut out = Outbox::default();
        node.step(&ctx(tick), &bus, &mut out);
        if let Some(p) = out.pose {
            published.push((tick, p.pose));
        }
    }
    let ticks: Vec<u64> = published.iter().map(|(t, _)| *t).collect();
    assert_eq!(ticks, [30, 40], "expected publications at ticks 30 and 40");
    for (tick, pose) in &published {
        for (a, b) in pose.iter().zip([1.0, 2.0, 0.5]) {
            assert!((a - b).abs() < 1e-12, "tick {tick}: {pose:?}, not the fix");
        }
    }
}

#[test]
fn a_bad_estimator_section_is_refused_with_its_line() {
    let text = SCENARIO.replace("rate_hz = 100", "rate_hz = 300");
    let s = Scenario::parse(Path::new("estimator.toml"), &text).unwrap();
    let e = EkfNode::from_scenario(&s).err().expect("refused");
    assert!(e.starts_with("estimator.toml:8:"), "{e}");
    assert!(
        e.contains("`rate_hz` = 300 must divide the tick rate, 1000 Hz"),
        "{e}"
    );
    // A mask naming a component the input does not measure, in its sub-table.
    let text = format!("{SCENARIO}two_d_mode = false\n[estimator.vo]\ngate_probability = 0.99\nmask = [\"vx\", \"yaw\"]\n");
    let s = Scenario::parse(Path::new("estimator.toml"), &text).unwrap();
    let e = EkfNode::from_scenario(&s).err().expect("refused");
    assert!(e.starts_with("estimator.toml:12:"), "{e}");
    assert!(e.contains("`vo.mask`: Yaw is not measured"), "{e}");
    // A noise that is not positive, at its line.
    let text = format!("{SCENARIO}[estimator.wheel_odometry]\nvelocity_std = -1.0\n");
    let s = Scenario::parse(Path::new("estimator.toml"), &text).unwrap();
    let e = EkfNode::from_scenario(&s).err().expect("refused");
    assert!(e.starts_with("estimator.toml:10:"), "{e}");
    assert!(
        e.contains("`wheel_odometry.velocity_std`: must be finite and > 0"),
        "{e}"
    );
    // Non-finite slip parameters.
    let text = SCENARIO.replace(
        "rate_hz = 100",
        "rate_hz = 100\nslip_params = [0.1, nan, 0, 0, 0, 0]",
    );
    let s = Scenario::parse(Path::new("estimator.toml"), &text).unwrap();
    let e = EkfNode::from_scenario(&s).err().expect("refused");
    assert!(e.starts_with("estimator.toml:9:"), "{e}");
}
