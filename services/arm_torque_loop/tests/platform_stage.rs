//! The whole-body controller node with the passivity-based platform
//! tracking (`controller.kind = "passivity_torque"`), fed a `Bus` directly:
//! reduced wrench and steering reference from (3.35)/(3.83)–(3.85), and a
//! zero wrench with a counted fault on stale pose feedback.

use etna_arm_torque_loop::ArmNode;
use etna_contracts::{flags, wrench_kind, GroundTruth, PlatformState, Sample, Trajectory};
use etna_control::trajectory::{fill_window, PlatformTrajectory, WindowFill, WindowMut};
use etna_runtime::{Bus, ClockMode, Node, Outbox, StepContext, Topic};
use etna_scenario::Scenario;
use std::path::Path;

const SCENARIO: &str = r#"
[scenario]
name = "wbc_platform"
duration_s = 20.0
settle_s = 0.0
[trajectory]
kind = "sinusoid"
[controller]
kind = "passivity_torque"
pose_source = "ground_truth"
[simulator]
kind = "kinematic"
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

fn window(s: &Scenario, t0: f64) -> Trajectory {
    let mut w = Trajectory::zeroed();
    let fill: WindowFill = fill_window(
        &s.trajectory,
        t0,
        0.05,
        64,
        &mut WindowMut {
            x: &mut w.x,
            y: &mut w.y,
            theta: &mut w.theta,
            v: &mut w.v,
            omega: &mut w.omega,
        },
    );
    w.n_points = fill.n_points as u32;
    w.dt = 0.05;
    w.t0 = t0;
    w
}

fn ground_truth(pose: [f64; 3], tick: u64) -> GroundTruth {
    let mut g = GroundTruth::zeroed();
    g.position = [pose[0], pose[1], 0.0];
    g.orientation_rpy = [0.0, 0.0, pose[2]];
    valid(g, tick)
}

#[test]
fn publishes_the_reduced_wrench_and_steering_reference_and_zero_on_stale_pose() {
    let s = Scenario::parse(Path::new("wbc_platform.toml"), SCENARIO).unwrap();
    let mut node = ArmNode::from_scenario(&s).unwrap();
    assert!(node.outputs().contains(Topic::platform_wrench));
    assert!(node.outputs().contains(Topic::steering_ref));
    assert!(node.inputs().contains(Topic::ground_truth));

    // 5 cm behind the reference at t = 1 s, at rest, straight steering.
    let tick = 1000;
    let r = s.trajectory.sample(1.0);
    let (sn, cs) = r.theta.sin_cos();
    let pose = [r.x - 0.05 * cs, r.y - 0.05 * sn, r.theta];
    let mut bus = Bus {
        platform_state: Some(valid(PlatformState::zeroed(), tick)),
        trajectory: Some(valid(window(&s, 0.5), tick - 1)),
        ground_truth: Some(ground_truth(pose, tick)),
        ..Bus::default()
    };
    let mut out = Outbox::default();
    node.step(&ctx(tick), &bus, &mut out);
    let wrench = out.platform_wrench.expect("a wrench");
    let steering = out.steering_ref.expect("a steering reference");
    assert_eq!(wrench.kind, wrench_kind::REDUCED);
    assert_eq!(wrench.header.flags & flags::SAFE_STATE, 0);
    // Behind and at rest: ν_ref = v_des + Ω·5 cm > 0, the wrench pushes forward:
    // τ = M ν̇_ref + C ν_ref − H s − Σᵀ K ξ̃ with s = −ν_ref and ᵇx̃ = −5 cm.
    assert!(steering.nu > r.v, "ν_ref {} vs v_des {}", steering.nu, r.v);
    assert!(
        wrench.wrench[0] > 0.5 * 1500.0 * 0.05,
        "τ = {}",
        wrench.wrench[0]
    );
    assert!(wrench.wrench[0].is_finite() && steering.beta.abs() < 0.1);
    let out_of_date = node.counter_values().stale_pose;
    assert_eq!(out_of_date, 0);

    // The ground truth stops: after the pose timeout the wrench is zero,
    // the steering holds, and the fault is counted.
    let mut last = None;
    for k in 1..=400 {
        bus.platform_state = Some(valid(PlatformState::zeroed(), tick + k));
        let mut out = Outbox::default();
        node.step(&ctx(tick + k), &bus, &mut out);
        last = out.platform_wrench;
    }
    let w = last.unwrap();
    assert_eq!(w.wrench, [0.0; 3]);
    assert_ne!(w.header.flags & flags::SAFE_STATE, 0);
    assert!(
        node.counter_values().stale_pose > 100,
        "stale pose counted: {:?}",
        node.counter_values()
    );
    assert!(node.faults() > 100);
}
