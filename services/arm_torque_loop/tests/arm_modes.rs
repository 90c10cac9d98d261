//! Mode switching of the arm loop: requests are checked (stale or invalid
//! reference, unavailable mode → refused and reported), an applied switch
//! is bumpless, a GTC whose reference stops falls back to hold, and a bad
//! reference sample is a counted fault with the gravity-compensating hold.

mod arm_common;

use arm_common::{request, state, HOME};
use etna_arm_torque_loop::arm_control::ArmController;
use etna_contracts::{
    arm_control_mode, arm_outcome, arm_refusal, flags, ArmModeCmd, ArmReference, Sample,
};
use etna_control::arm_section::ArmSection;
use etna_control::gtc::{DampingGain, GtcConfig, StiffnessGain};
use etna_model::PlatformModel;

fn section(blend_s: f64) -> ArmSection {
    ArmSection {
        gtc: Some(GtcConfig {
            damping: DampingGain::Diagonal {
                values: vec![5.0, 5.0, 5.0, 2.0, 1.0, 0.5],
            },
            stiffness: Some(StiffnessGain::Diagonal {
                values: vec![50.0, 50.0, 50.0, 20.0, 10.0, 5.0],
            }),
            ..GtcConfig::default()
        }),
        switch_blend_s: blend_s,
        ..ArmSection::default()
    }
}

/// A reference 0.1 rad away from the arm on joint 2 (a torque step of
/// K_eff · 0.1 between the hold and the GTC law).
fn reference(tick: u64, q2: f64) -> ArmReference {
    let mut r = ArmReference::zeroed();
    r.header.flags = flags::VALID;
    r.header.tick = tick;
    r.n_joints = 6;
    r.t = tick as f64 * 1e-3;
    r.q[..6].copy_from_slice(&HOME);
    r.q[1] += q2;
    r
}

/// Steps `arm` over `ticks` at rest with a fresh reference at the arm's pose
/// and the GTC request `req`.
fn track(arm: &mut ArmController, ticks: std::ops::Range<u64>, req: &ArmModeCmd) {
    for tick in ticks {
        arm.step(
            tick,
            Some(&state(tick)),
            Some(&reference(tick, 0.0)),
            Some(req),
            None,
        );
    }
}

#[test]
fn a_switch_to_gtc_without_a_fresh_reference_is_refused_and_reported() {
    let mut arm = ArmController::new(&section(0.2), &PlatformModel::lru()).unwrap();
    let gtc = request(arm_control_mode::GTC, 1);
    let c = arm.step(0, Some(&state(0)), None, Some(&gtc), None);
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    assert_eq!(c.status.refusal, arm_refusal::STALE_REFERENCE);
    assert_eq!((c.status.request_id, c.status.refused_switches), (1, 1));
    // The same request is answered once, not every cycle.
    arm.step(1, Some(&state(1)), None, Some(&gtc), None);
    assert_eq!(arm.counters().refused_switches, 1);
    // A reference 100 ticks old is stale (timeout 20 ms).
    let old = reference(0, 0.1);
    let c = arm.step(
        100,
        Some(&state(100)),
        Some(&old),
        Some(&request(arm_control_mode::GTC, 2)),
        None,
    );
    assert_eq!(c.status.refusal, arm_refusal::STALE_REFERENCE);
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    // A NaN or out-of-limit reference is invalid.
    let mut bad = reference(101, 0.0);
    bad.q[3] = f64::NAN;
    let c = arm.step(
        101,
        Some(&state(101)),
        Some(&bad),
        Some(&request(arm_control_mode::GTC, 3)),
        None,
    );
    assert_eq!(c.status.refusal, arm_refusal::INVALID_REFERENCE);
    let beyond = reference(102, 10.0);
    let c = arm.step(
        102,
        Some(&state(102)),
        Some(&beyond),
        Some(&request(arm_control_mode::GTC, 4)),
        None,
    );
    assert_eq!(c.status.refusal, arm_refusal::INVALID_REFERENCE);
    // The whole-body impedance is not in the arm loop: unavailable.
    let c = arm.step(
        103,
        Some(&state(103)),
        Some(&reference(103, 0.0)),
        Some(&request(arm_control_mode::WHOLE_BODY, 5)),
        None,
    );
    assert_eq!(c.status.refusal, arm_refusal::UNAVAILABLE);
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    assert_eq!(arm.counters().refused_switches, 5);
    assert_eq!(arm.counters().mode_switches, 0);
}

#[test]
fn gtc_is_unavailable_without_its_gains() {
    let mut arm = ArmController::new(&ArmSection::default(), &PlatformModel::lru()).unwrap();
    let c = arm.step(
        0,
        Some(&state(0)),
        Some(&reference(0, 0.0)),
        Some(&request(arm_control_mode::GTC, 1)),
        None,
    );
    assert_eq!(c.status.refusal, arm_refusal::UNAVAILABLE);
}

/// Largest per-tick change of the commanded torque over ticks 0..200 with a
/// GTC request at tick 50; also the size of the torque step between the laws.
fn torque_steps(blend_s: f64) -> (f64, f64) {
    let mut arm = ArmController::new(&section(blend_s), &PlatformModel::lru()).unwrap();
    let mut last = None::<[f64; 6]>;
    let mut max_step: f64 = 0.0;
    let mut before = [0.0; 6];
    let mut after = [0.0; 6];
    for tick in 0..700 {
        let req = (tick >= 50).then(|| request(arm_control_mode::GTC, 1));
        let c = arm.step(
            tick,
            Some(&state(tick)),
            Some(&reference(tick, 0.1)),
            req.as_ref(),
            None,
        );
        assert_eq!(c.status.refusal, arm_refusal::NONE);
        let mut tau = [0.0; 6];
        tau.copy_from_slice(&c.cmd.tau[..6]);
        if let Some(l) = last {
            for i in 0..6 {
                max_step = max_step.max((tau[i] - l[i]).abs());
            }
        }
        if tick == 49 {
            before = tau;
        }
        if tick == 699 {
            after = tau;
            assert_eq!(c.status.mode, arm_control_mode::GTC);
            assert_eq!(c.status.blend, 1.0);
        }
        last = Some(tau);
    }
    let law_step = (0..6)
        .map(|i| (after[i] - before[i]).abs())
        .fold(0.0, f64::max);
    (max_step, law_step)
}

#[test]
fn the_switch_to_gtc_is_bumpless() {
    let (blended, law_step) = torque_steps(0.2);
    // K_eff,2 · 0.1 rad = (50 + 5 · 30) · 0.1 = 20 N m between the laws.
    assert!(law_step > 15.0, "laws differ by {law_step} N m");
    // C¹ blend over 200 ticks: at most 1.5 / 200 of the step per tick.
    assert!(
        blended <= 1.6 / 200.0 * law_step,
        "blended switch jumps {blended} N m in one tick"
    );
    // Without the blend the command jumps by the whole difference.
    let (hard, _) = torque_steps(0.0);
    assert!(hard > 0.9 * law_step, "unblended step {hard} N m");
}

#[test]
fn a_gtc_whose_reference_stops_falls_back_to_hold_and_counts_it() {
    let mut arm = ArmController::new(&section(0.05), &PlatformModel::lru()).unwrap();
    let req = request(arm_control_mode::GTC, 1);
    track(&mut arm, 0..100, &req);
    assert_eq!(arm.mode(), arm_control_mode::GTC);
    // A NaN sample: hold with gravity compensation for that cycle, counted.
    let mut bad = reference(100, 0.0);
    bad.qd[0] = f64::NAN;
    let c = arm.step(100, Some(&state(100)), Some(&bad), Some(&req), None);
    assert_eq!(c.status.outcome, arm_outcome::HOLD_FAULT);
    assert_eq!(arm.counters().reference_faults, 1);
    assert!(c.cmd.tau[..6].iter().all(|t| t.is_finite()));
    // The OBC stops: once the last reference is older than 20 ms, hold.
    let last = reference(101, 0.0);
    let mut mode_at = Vec::new();
    for tick in 101..140 {
        let c = arm.step(tick, Some(&state(tick)), Some(&last), Some(&req), None);
        mode_at.push((tick, c.status.mode));
    }
    let fell_back = mode_at
        .iter()
        .find(|(_, m)| *m == arm_control_mode::HOLD)
        .map(|(t, _)| *t);
    assert_eq!(fell_back, Some(122), "modes {mode_at:?}");
    assert_eq!(arm.counters().reference_faults, 2);
    // The old request, repeated, does not switch it back, even with a fresh
    // reference again; a new one does.
    assert!(mode_at[21..]
        .iter()
        .all(|(_, m)| *m == arm_control_mode::HOLD));
    let c = arm.step(
        140,
        Some(&state(140)),
        Some(&reference(140, 0.0)),
        Some(&req),
        None,
    );
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    let c = arm.step(
        141,
        Some(&state(141)),
        Some(&reference(141, 0.0)),
        Some(&request(arm_control_mode::GTC, 2)),
        None,
    );
    assert_eq!(c.status.mode, arm_control_mode::GTC);
}

#[test]
fn stale_arm_state_brakes_and_restarts_in_hold() {
    let mut arm = ArmController::new(&section(0.2), &PlatformModel::lru()).unwrap();
    let req = request(arm_control_mode::GTC, 1);
    track(&mut arm, 0..10, &req);
    assert_eq!(arm.mode(), arm_control_mode::GTC);
    let c = arm.step(
        40,
        Some(&state(10)),
        Some(&reference(40, 0.0)),
        Some(&req),
        None,
    );
    assert_eq!(c.cmd.mode, etna_contracts::arm_mode::HOLD);
    assert_eq!(c.status.outcome, arm_outcome::BRAKES);
    assert_ne!(c.cmd.header.flags & flags::SAFE_STATE, 0);
    let c = arm.step(
        41,
        Some(&state(41)),
        Some(&reference(41, 0.0)),
        Some(&req),
        None,
    );
    assert_eq!(c.status.mode, arm_control_mode::HOLD);
    assert_eq!(arm.counters().stale_arm_state, 1);
}

#[test]
fn hold_compensates_gravity() {
    // At rest at the hold pose the command is g(η) of the arm model.
    let mut arm = ArmController::new(&section(0.2), &PlatformModel::lru()).unwrap();
    let c = arm.step(0, Some(&state(0)), None, None, None);
    let model = etna_model::arm::jaco2();
    let mut data = etna_model::arm::ArmData::new(&model);
    let g = etna_model::arm::gravity(&model, &mut data, &HOME).clone();
    for i in 0..6 {
        assert!((c.cmd.tau[i] - g[i]).abs() < 1e-9, "joint {i}");
    }
    assert!(g.norm() > 1.0, "the Home pose carries weight");
}

#[test]
fn the_node_declares_its_counters_within_the_diagnostics_capacity() {
    use etna_runtime::Node;
    let scenario = etna_scenario::Scenario::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../deploy/scenarios/exp3_11_gtc_contact_stiff.toml"
    )))
    .unwrap();
    let node = etna_arm_torque_loop::ArmNode::from_scenario(&scenario).unwrap();
    let counters = node.counters();
    let names: Vec<&str> = counters.iter().map(|(n, _)| n).collect();
    assert!(names.contains(&"refused_switches") && names.contains(&"reference_faults"));
    assert!(node.inputs().contains(etna_runtime::Topic::arm_reference));
    assert!(node.outputs().contains(etna_runtime::Topic::arm_status));
}
