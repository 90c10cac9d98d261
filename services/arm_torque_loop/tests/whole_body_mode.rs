//! The whole-body impedance mode of the arm loop: refused without its
//! section or without a fresh platform pose, a bumpless switch from hold
//! (arm torques and platform force blended), the setpoint latched at the
//! switch, and the fall-back to hold when the platform pose goes stale.

#![allow(clippy::needless_range_loop)] // several arrays indexed alike

mod arm_common;

use arm_common::{request, state};
use etna_arm_torque_loop::arm_control::ArmController;
use etna_arm_torque_loop::whole_body_mode::PlatformFeedback;
use etna_contracts::{
    arm_control_mode, arm_refusal, tracking_outcome, tracking_steering, whole_body_outcome,
    wrench_kind,
};
use etna_control::arm_section::ArmSection;
use etna_control::whole_body::{SetpointOffset, WholeBodySection};
use etna_model::PlatformModel;
use etna_runtime::{Node, Topic};

const AT_REST: PlatformFeedback = PlatformFeedback {
    pose: [1.0, -2.0, 0.3],
    body_velocity: [0.0; 3],
    wheel_speeds: [0.0; 4],
    steering_consistent: true,
};

/// `[arm.whole_body]` with the setpoint 5 cm ahead in x from `step_s` on.
fn section(step_s: f64) -> ArmSection {
    ArmSection {
        whole_body: Some(WholeBodySection {
            setpoint: vec![SetpointOffset {
                at_s: step_s,
                offset: [0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
            }],
            ..WholeBodySection::default()
        }),
        ..ArmSection::default()
    }
}

fn controller(section: &ArmSection) -> ArmController {
    ArmController::new(section, &PlatformModel::lru()).unwrap()
}

#[test]
fn whole_body_is_refused_without_its_section_or_a_fresh_platform_pose() {
    let req = request(arm_control_mode::WHOLE_BODY, 1);
    let mut arm = controller(&ArmSection::default());
    let c = arm.step(0, Some(&state(0)), None, Some(&req), Some(&AT_REST));
    assert_eq!(c.status.refusal, arm_refusal::UNAVAILABLE);
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    assert!(
        c.whole_body.is_none(),
        "no whole-body status without the section"
    );

    let mut arm = controller(&section(0.0));
    let c = arm.step(0, Some(&state(0)), None, Some(&req), None);
    assert_eq!(c.status.refusal, arm_refusal::STALE_STATE);
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    assert_eq!(c.status.refused_switches, 1);
    let wb = c.whole_body.expect("status with the section");
    assert_eq!(wb.outcome, whole_body_outcome::INACTIVE);
    assert_eq!(c.platform_force, 0.0);
    // A new request once the pose is there is applied.
    let c = arm.step(
        1,
        Some(&state(1)),
        None,
        Some(&request(arm_control_mode::WHOLE_BODY, 2)),
        Some(&AT_REST),
    );
    assert_eq!(c.status.refusal, arm_refusal::NONE);
    assert_eq!(c.status.mode, arm_control_mode::WHOLE_BODY);
}

#[test]
fn the_switch_latches_the_end_effector_pose_and_blends_arm_and_platform_commands() {
    // Setpoint 5 cm ahead from the start: the whole-body torques differ from
    // the hold's, so the blend has something to do.
    let mut arm = controller(&section(0.0));
    let hold = arm.step(0, Some(&state(0)), None, None, Some(&AT_REST));
    let req = request(arm_control_mode::WHOLE_BODY, 1);
    let mut last_tau = hold.cmd.tau;
    let mut last_force = 0.0;
    let mut first = None;
    let mut max_jump: f64 = 0.0;
    let mut max_force_jump: f64 = 0.0;
    for tick in 1..=400 {
        let c = arm.step(tick, Some(&state(tick)), None, Some(&req), Some(&AT_REST));
        assert_eq!(c.status.mode, arm_control_mode::WHOLE_BODY);
        let wb = c.whole_body.unwrap();
        assert_eq!(wb.outcome, whole_body_outcome::CONTROLLED, "tick {tick}");
        let f = first.get_or_insert(wb);
        // The latched setpoint: the pose at the switch plus the offset.
        for i in 0..6 {
            assert!((wb.ee_pose_des[i] - f.ee_pose_des[i]).abs() < 1e-12);
        }
        assert!(
            (wb.pose_error[0] + 0.05).abs() < 1e-9,
            "{:?}",
            wb.pose_error
        );
        assert_eq!(wb.platform_pose, AT_REST.pose);
        for j in 0..6 {
            max_jump = max_jump.max((c.cmd.tau[j] - last_tau[j]).abs());
        }
        max_force_jump = max_force_jump.max((c.platform_force - last_force).abs());
        last_tau = c.cmd.tau;
        last_force = c.platform_force;
        if tick == 100 {
            assert!(
                c.status.blend > 0.4 && c.status.blend < 0.6,
                "{}",
                c.status.blend
            );
        }
        if tick >= 201 {
            assert_eq!(c.status.blend, 1.0);
            // After the blend the command is the controller's own.
            for j in 0..6 {
                assert!((c.cmd.tau[j] - wb.command[1 + j]).abs() < 1e-9);
            }
            assert!((c.platform_force - wb.command[0]).abs() < 1e-9);
        }
    }
    // F_imp = K x̃ = 450 N/m · 5 cm = 22.5 N pulls the platform forward …
    assert!(last_force > 5.0, "platform force {last_force}");
    // … and neither it nor any joint torque jumps: the C¹ blend over 200
    // ticks changes the command by at most 1.5/200 of the difference a tick.
    assert!(
        max_force_jump < 1.5 / 200.0 * last_force * 1.05,
        "{max_force_jump}"
    );
    let full: f64 = (0..6)
        .map(|j| (last_tau[j] - hold.cmd.tau[j]).abs())
        .fold(0.0, f64::max);
    assert!(full > 0.1, "hold and whole body command the same: {full}");
    assert!(
        max_jump < 1.5 / 200.0 * full * 1.05 + 1e-9,
        "{max_jump} vs {full}"
    );
}

#[test]
fn a_stale_platform_pose_falls_back_to_hold_and_is_counted() {
    let mut arm = controller(&section(0.0));
    let req = request(arm_control_mode::WHOLE_BODY, 1);
    for tick in 0..300 {
        arm.step(tick, Some(&state(tick)), None, Some(&req), Some(&AT_REST));
    }
    assert_eq!(arm.mode(), arm_control_mode::WHOLE_BODY);
    let c = arm.step(300, Some(&state(300)), None, Some(&req), None);
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    assert_eq!(c.platform_force, 0.0, "no platform force without a pose");
    assert_eq!(arm.counters().stale_platform, 1);
    // The repeated old request does not switch back.
    let c = arm.step(301, Some(&state(301)), None, Some(&req), Some(&AT_REST));
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
}

#[test]
fn the_node_commands_the_platform_only_with_the_whole_body_section() {
    let load = |name: &str| {
        etna_scenario::Scenario::load(
            &std::path::Path::new(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../deploy/scenarios"
            ))
            .join(name),
        )
        .unwrap()
    };
    let node =
        etna_arm_torque_loop::ArmNode::from_scenario(&load("exp3_3_wbc_regulation.toml")).unwrap();
    for t in [
        Topic::platform_wrench,
        Topic::steering_ref,
        Topic::whole_body_status,
    ] {
        assert!(node.outputs().contains(t), "{t:?}");
    }
    assert!(node.inputs().contains(Topic::ground_truth));
    assert!(node.inputs().contains(Topic::arm_mode));
    let node =
        etna_arm_torque_loop::ArmNode::from_scenario(&load("exp3_11_gtc_contact_stiff.toml"))
            .unwrap();
    assert!(!node.outputs().contains(Topic::platform_wrench));
    assert!(!node.outputs().contains(Topic::whole_body_status));
    // Both the whole-body mode and a platform tracking controller would
    // command the wrench: refused, naming both.
    let mut s = load("exp3_3_wbc_regulation.toml");
    let text =
        std::fs::read_to_string(&s.file).unwrap() + "\n[controller]\nkind = \"passivity_torque\"\n";
    s = etna_scenario::Scenario::parse(&s.file, &text).unwrap();
    let err = etna_arm_torque_loop::ArmNode::from_scenario(&s)
        .err()
        .expect("refused");
    assert!(
        err.contains("[arm.whole_body]") && err.contains("PassivityTorque"),
        "{err}"
    );
}

/// `[arm.whole_body_tracking]` with a 5 cm/s line along world x.
fn tracking_section() -> ArmSection {
    use etna_control::whole_body_tracking::{TaskTrajectoryConfig, WholeBodyTrackingSection};
    ArmSection {
        whole_body_tracking: Some(WholeBodyTrackingSection {
            trajectory: TaskTrajectoryConfig {
                // x = 0.5 m (1 − cos(2π t / 62.8 s)): 5 cm/s after 15 s;
                // here only the first second runs.
                amplitude: [0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
                period_s: [62.83; 6],
                ..TaskTrajectoryConfig::default()
            },
            ..WholeBodyTrackingSection::default()
        }),
        ..ArmSection::default()
    }
}

#[test]
fn whole_body_tracking_commands_the_reduced_wrench_and_a_rate_limited_steering() {
    let req = request(arm_control_mode::WHOLE_BODY_TRACKING, 1);
    let mut arm = controller(&section(0.0));
    let c = arm.step(0, Some(&state(0)), None, Some(&req), Some(&AT_REST));
    assert_eq!(c.status.refusal, arm_refusal::UNAVAILABLE);
    assert!(c.whole_body_tracking.is_none());

    let mut arm = controller(&tracking_section());
    let c = arm.step(0, Some(&state(0)), None, Some(&req), None);
    assert_eq!(c.status.refusal, arm_refusal::STALE_STATE);
    assert_eq!(
        c.whole_body_tracking.unwrap().outcome,
        tracking_outcome::INACTIVE
    );
    // Holding, the loop leaves the platform to the OBC's velocity command.
    assert!(!c.commands_platform);
    let req = request(arm_control_mode::WHOLE_BODY_TRACKING, 2);
    let mut last = c.cmd.tau;
    let mut max_jump: f64 = 0.0;
    let mut beta_sent: f64 = 0.0;
    for tick in 1..=1000 {
        // The steering loop reports consistency from tick 300 on.
        let platform = PlatformFeedback {
            steering_consistent: tick >= 300,
            ..AT_REST
        };
        let c = arm.step(tick, Some(&state(tick)), None, Some(&req), Some(&platform));
        assert_eq!(c.status.mode, arm_control_mode::WHOLE_BODY_TRACKING);
        let s = c.whole_body_tracking.unwrap();
        assert!(
            s.outcome == tracking_outcome::TRACKING || s.outcome == tracking_outcome::STEERING_HELD,
            "tick {tick}: outcome {}",
            s.outcome
        );
        assert_eq!(c.platform_wrench_kind, wrench_kind::REDUCED);
        assert!(c.commands_platform);
        let steering = c.steering.expect("a steering reference");
        // No wheel turns faster than 80 °/s: β (the dominant change here)
        // moves at most 80 °/s · 1 ms per tick.
        assert!((steering.beta - beta_sent).abs() <= 80f64.to_radians() * 1e-3 + 1e-12);
        beta_sent = steering.beta;
        if tick < 300 {
            assert!(s.steering_flags & tracking_steering::CONSISTENT == 0);
            assert!(steering.nu.abs() <= 0.5);
        }
        if tick == 1 {
            // The trajectory starts at the pose of the switch.
            assert!(
                s.pose_error.iter().all(|e| e.abs() < 1e-9),
                "{:?}",
                s.pose_error
            );
        }
        for j in 0..6 {
            max_jump = max_jump.max((c.cmd.tau[j] - last[j]).abs());
        }
        last = c.cmd.tau;
    }
    let s = arm.step(1001, Some(&state(1001)), None, Some(&req), Some(&AT_REST));
    let st = s.whole_body_tracking.unwrap();
    assert!(st.steering_flags & tracking_steering::CONSISTENT != 0);
    assert!(st.trajectory_time > 0.99 && st.trajectory_time < 1.01);
    assert!(st.storage.iter().all(|v| v.is_finite() && *v >= 0.0));
    assert!(max_jump < 0.5, "a torque step of {max_jump} N m");
}

#[test]
fn the_node_publishes_tracking_status_and_reads_the_steering_status() {
    let mut s = etna_scenario::Scenario::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../deploy/scenarios/exp3_3_wbc_regulation.toml"
    )))
    .unwrap();
    let text = std::fs::read_to_string(&s.file).unwrap()
        + "\n[arm.whole_body_tracking]\npose_source = \"estimator\"\n";
    s = etna_scenario::Scenario::parse(&s.file, &text).unwrap();
    let err = etna_arm_torque_loop::ArmNode::from_scenario(&s)
        .err()
        .expect("different pose sources are refused");
    assert!(err.contains("pose_source"), "{err}");
    let text = std::fs::read_to_string(&s.file).unwrap() + "\n[arm.whole_body_tracking]\n";
    s = etna_scenario::Scenario::parse(&s.file, &text).unwrap();
    let node = etna_arm_torque_loop::ArmNode::from_scenario(&s).unwrap();
    for t in [
        Topic::platform_wrench,
        Topic::steering_ref,
        Topic::whole_body_status,
        Topic::whole_body_tracking_status,
    ] {
        assert!(node.outputs().contains(t), "{t:?}");
    }
    assert!(node.inputs().contains(Topic::steering_status));
}

/// `trajectory_source = "obc"`: the streamed end-effector trajectory is
/// checked every tick. A non-finite, jumping, too fast or missing sample
/// holds the last accepted desired pose at rest and counts a reference
/// fault; good samples resume tracking.
#[test]
fn a_bad_streamed_trajectory_sample_holds_the_desired_pose_and_counts_a_fault() {
    use etna_contracts::{arm_outcome, ee_reference, flags, ArmReference, Sample};
    use etna_control::whole_body_tracking::{TaskTrajectory, TrajectorySource};
    let mut section = tracking_section();
    let w = section.whole_body_tracking.as_mut().unwrap();
    w.trajectory_source = TrajectorySource::Obc;
    let trajectory = TaskTrajectory::new(&w.trajectory).unwrap();
    let mut arm = controller(&section);
    let streamed = |tick: u64, t: f64| {
        let d = trajectory.at(t);
        let mut r = ArmReference::zeroed();
        r.header.flags = flags::VALID;
        r.header.tick = tick.saturating_sub(1);
        r.ee_pose_valid = ee_reference::TASK_OFFSET;
        r.t = t;
        r.ee_pose = d.offset.into();
        r.ee_velocity = d.velocity.into();
        r.ee_acceleration = d.acceleration.into();
        r
    };
    let req = request(arm_control_mode::WHOLE_BODY_TRACKING, 1);
    // Before the first sample the anchor is held without a fault.
    let c = arm.step(0, Some(&state(0)), None, Some(&req), Some(&AT_REST));
    assert_eq!(c.status.mode, arm_control_mode::WHOLE_BODY_TRACKING);
    assert_eq!(c.status.outcome, arm_outcome::CONTROLLING);
    let mut held = None;
    for tick in 1..=600u64 {
        let t = tick as f64 * 1e-3;
        let mut r = streamed(tick, t + 12.0);
        let bad = match tick {
            200..=209 => {
                r.ee_acceleration[1] = f64::NAN;
                true
            }
            300..=309 => {
                r.ee_pose[0] += 0.05; // 5 cm in a tick
                true
            }
            400..=409 => {
                r.ee_velocity[0] = 0.8; // beyond max_speed 0.5 m/s
                true
            }
            _ => false,
        };
        // 500–519: nothing arrives.
        let missing = (500..520).contains(&tick);
        let reference = (!missing).then_some(&r);
        let c = arm.step(
            tick,
            Some(&state(tick)),
            reference,
            Some(&req),
            Some(&AT_REST),
        );
        let s = c.whole_body_tracking.unwrap();
        if bad || missing {
            assert_eq!(c.status.outcome, arm_outcome::HOLD_FAULT, "tick {tick}");
            let pose = s.ee_pose_des;
            let h = *held.get_or_insert(pose);
            assert_eq!(pose, h, "tick {tick}: the desired pose is held");
        } else {
            held = None;
            assert_eq!(c.status.outcome, arm_outcome::CONTROLLING, "tick {tick}");
        }
        assert!(c.cmd.tau.iter().all(|x| x.is_finite()));
    }
    // A sample older than `reference_timeout_s` (20 ms) is a fault too.
    let old = streamed(580, 12.58);
    let c = arm.step(
        601,
        Some(&state(601)),
        Some(&old),
        Some(&req),
        Some(&AT_REST),
    );
    assert_eq!(c.status.outcome, arm_outcome::HOLD_FAULT);
    // 10 non-finite, 10 jumps, 10 too fast, 20 missing, 1 stale.
    assert_eq!(c.status.reference_faults, 51);
}
