//! The whole-body impedance controller (§3.2) in closed loop with the
//! reduced LRU2 model (2.32)–(2.33) at φ_i = 0 ("perfect model"): the
//! plant M v̇ + C v + g = τ_v − D_int η̇ with a small intrinsic joint damping
//! D_int of the arm (the thesis relies on the Jaco2's "large intrinsic joint
//! damping" instead of null-space damping, Exp. 3.3), integrated with
//! 0.25 ms semi-implicit Euler steps under a 1 kHz zero-order hold.
//! Scenario metrics of Exp. 3.3 (regulation of the end-effector x) and
//! Exp. 3.5 (joint 2 limited to 5 N m).

#![allow(clippy::needless_range_loop)]

mod whole_body_common;

use etna_control::whole_body::{
    StaticSteering, TorqueLimitOverride, WholeBodyDesired, WholeBodyImpedance,
    WholeBodyImpedanceConfig, WholeBodyInput, WholeBodyOutcome, WholeBodyState, WholeBodyWorkspace,
};
use etna_model::arm::{ArmData, Pose};
use etna_model::wmm::{reduced_dynamics, SteeringConfiguration, WmmData};
use nalgebra::{DMatrix, DVector, Vector6};
use whole_body_common::{ee_coordinates, lru2, HOME};

const DT: f64 = 1e-3;
const SUBSTEPS: usize = 4;
/// Intrinsic arm joint damping of the plant, N m s/rad.
const D_INT: f64 = 0.5;
/// Viscous drive and rolling resistance of the platform along ν, N s/m
/// (30 N at 0.1 m/s; on the LRU2 a commanded 10 N does not even move the
/// platform, Exp. 3.3). With little platform damping (≲ 100 N s/m) the
/// projected posture stiffness N τ_N,des (not passive: its range-space part
/// is dropped) keeps a limit cycle of the mostly-platform null-space motion
/// in this plant, and with Q_u = 0 it even grows; without the null-space
/// task the loop converges to 10⁻⁸ m for any damping.
const D_PLATFORM: f64 = 300.0;

struct Run {
    /// |x − x_des| of the end-effector x over time (every 1 ms).
    x_error: Vec<f64>,
    /// max over time of |τ_joint2|.
    max_joint2: f64,
    limited_steps: usize,
    final_pose_error: Vector6<f64>,
}

/// Regulates the end effector from Home to `dx` m along world x for `t_end` s.
fn regulate(config: &WholeBodyImpedanceConfig, dx: f64, t_end: f64) -> Run {
    let model = lru2();
    let wbc = WholeBodyImpedance::new(model.clone(), config).unwrap();
    let mut ws = WholeBodyWorkspace::new(&wbc);
    let mut plant = WmmData::new(&model);
    let mut q = [0.0; 9];
    q[3..].copy_from_slice(&HOME);
    let mut v = [0.0; 7];
    let mut arm = ArmData::new(&model.tree);
    let x0 = ee_coordinates(&model, &mut arm, &q);
    let desired = Pose::from_xyz_rpy([x0[0] + dx, x0[1], x0[2]], [x0[5], x0[4], x0[3]]);
    let phi = SteeringConfiguration::default();
    let mut run = Run {
        x_error: Vec::new(),
        max_joint2: 0.0,
        limited_steps: 0,
        final_pose_error: Vector6::zeros(),
    };
    let steps = (t_end / DT) as usize;
    for _ in 0..steps {
        let s = wbc.step(
            &mut ws,
            &WholeBodyInput {
                state: WholeBodyState {
                    q: &q,
                    v: &v,
                    wheel_speeds: &[v[0]; 4],
                },
                steering: StaticSteering::default(),
                desired: WholeBodyDesired {
                    pose: desired,
                    velocity: Vector6::zeros(),
                    acceleration: Vector6::zeros(),
                    posture: None,
                },
            },
        );
        assert_eq!(s.outcome, WholeBodyOutcome::Controlled);
        run.limited_steps += usize::from(s.limit_active);
        // Joint 2 (index 2 of v = (ν, η̇)): the limited torque, with or
        // without the gravity compensation.
        let joint2 = if config.limits_include_gravity {
            ws.generalized_force[2]
        } else {
            ws.control_torque[2]
        };
        run.max_joint2 = run.max_joint2.max(joint2.abs());
        assert!((ws.range_torque[2] + ws.null_space_torque[2] - ws.control_torque[2]).abs() < 1e-9);
        run.x_error.push(ws.pose_error[0].abs());
        run.final_pose_error = ws.pose_error;
        let tau = DVector::from_column_slice(ws.generalized_force.as_slice());
        let h = DT / SUBSTEPS as f64;
        for _ in 0..SUBSTEPS {
            reduced_dynamics(&model, &mut plant, &q, &v, &phi, &[0.0; 4]);
            let vv = DVector::from_column_slice(&v);
            let mut rhs = &tau - &plant.coriolis_matrix * &vv - &plant.gravity;
            rhs[0] -= D_PLATFORM * v[0];
            for i in 1..7 {
                rhs[i] -= D_INT * v[i];
            }
            let m: DMatrix<f64> = plant.mass_matrix.clone();
            let vdot = m.cholesky().expect("M s.p.d.").solve(&rhs);
            for i in 0..7 {
                v[i] += h * vdot[i];
            }
            // q̇ = S v (S at the current θ; θ̇ = κ ν = 0).
            let th = q[2];
            q[0] += h * th.cos() * v[0];
            q[1] += h * th.sin() * v[0];
            for i in 0..6 {
                q[3 + i] += h * v[1 + i];
            }
        }
    }
    run
}

#[test]
fn exp_3_3_regulates_the_end_effector_x() {
    let run = regulate(&WholeBodyImpedanceConfig::default(), 0.1, 8.0);
    let err = |t: f64| run.x_error[(t / DT) as usize - 1];
    assert!((run.x_error[0] - 0.1).abs() < 1e-9);
    // 450 N/m on the ~50 kg the end effector drags converges within seconds
    // (no friction in this plant: no steady-state error, unlike Fig. 3.3 a).
    // (Measured: 1.9e-4 m after 1 s, 1.6e-3 m after 4 s while the
    // null-space motion settles, 3e-5 m after 8 s.)
    assert!(err(1.0) < 1e-2, "x error after 1 s: {}", err(1.0));
    assert!(err(4.0) < 1e-2, "x error after 4 s: {}", err(4.0));
    assert!(err(8.0) < 2e-4, "x error after 8 s: {}", err(8.0));
    assert!(
        run.final_pose_error.amax() < 1e-3,
        "{:?}",
        run.final_pose_error
    );
    // No limit met (Exp. 3.3).
    assert_eq!(run.limited_steps, 0);
}

#[test]
fn exp_3_5_respects_the_5_nm_limit_of_joint_2_and_converges() {
    // Fig. 3.5 b) bounds τ_R + τ_N (gravity on top); bounding the whole
    // actuator command is the stricter case. The setpoint jumps 0.3 m
    // (F_imp = 135 N) in place of the operator's push.
    for limits_include_gravity in [false, true] {
        let config = WholeBodyImpedanceConfig {
            null_space_weight: [0.1; 7],
            torque_limit_override: vec![TorqueLimitOverride {
                joint: 2,
                limit: 5.0,
            }],
            limits_include_gravity,
            ..WholeBodyImpedanceConfig::default()
        };
        let run = regulate(&config, 0.3, 10.0);
        assert!(
            run.max_joint2 <= 5.0 * (1.0 + 1e-12),
            "joint 2: {}",
            run.max_joint2
        );
        assert!(
            run.limited_steps > 1000,
            "the limit bound {} times",
            run.limited_steps
        );
        let last = run.x_error[run.x_error.len() - 1];
        // Measured: 1.0e-3 m (τ_R + τ_N bounded), 2.4e-2 m and still
        // converging (g + τ bounded: joint 2 is at its limit 94 % of the time).
        let bound = if limits_include_gravity { 0.05 } else { 5e-3 };
        assert!(
            last < bound,
            "x error after 10 s: {last} (gravity in limits: {limits_include_gravity})"
        );
    }
}
