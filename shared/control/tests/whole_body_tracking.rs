//! The whole-body tracking controller (§3.3.2–3.3.3) in closed loop with a
//! perfect model: the reduced LRU2 dynamics (2.32)–(2.33), ideal ground
//! (no slip, τ_wgc = 0), free motion and an ideal steering that follows
//! φ_ref, integrated with 0.25 ms semi-implicit Euler steps under a 1 kHz
//! zero-order hold.
//!
//! - Lyapunov: V_{x,y} (3.76) never increases while tracking (3.81);
//! - end of trajectory: both regulation variants converge, and V's null-space
//!   part jumps at the switch (joints 4 and 5 leave the null space, Fig. 3.23);
//! - velocity interface (Assumption 7): the platform is at ν_ref exactly and
//!   the arm rows of the law track the task;
//! - bad samples fall back to gravity compensation or zero torque.

#![allow(clippy::needless_range_loop)]

mod whole_body_common;

use etna_control::whole_body::WholeBodyFault;
use etna_control::whole_body_tracking::{
    EndOfTrajectory, TrackingDesired, TrackingOutcome, TrackingState, WholeBodyTracking,
    WholeBodyTrackingConfig, WholeBodyTrackingWorkspace,
};
use etna_model::arm::{ArmData, Pose};
use etna_model::platform::constraints::steering_from_icr;
use etna_model::wmm::{reduced_dynamics, SteeringConfiguration, WmmData, WmmModel};
use nalgebra::{DMatrix, DVector, Vector6};
use whole_body_common::{ee_coordinates, lru2};

const DT: f64 = 1e-3;
/// Plant substeps per control period. The Lyapunov test takes 16: with 4,
/// the first period (s far from 0, fast arm modes) shows a semi-implicit
/// Euler error of 1.4 mJ that shrinks as h² (0.3 mJ with 8, none with 16).
const SUBSTEPS: usize = 4;
const FINE_SUBSTEPS: usize = 16;
/// A manipulation pose away from the singularities (Exp. 3.4).
const POSE: [f64; 6] = [0.549, 1.201, 1.328, 5.772, 3.923, 1.323];

/// The desired end-effector coordinates x_des(t) = x_0 + (a t, b sin(w t),
/// c (1 − cos(w t)), d sin(w t), 0, 0) with the first two derivatives.
struct Trajectory {
    x0: Vector6<f64>,
    line: f64,
    lateral: f64,
    lift: f64,
    yaw: f64,
    w: f64,
}

impl Trajectory {
    fn at(&self, t: f64) -> (Vector6<f64>, Vector6<f64>, Vector6<f64>) {
        let (s, c) = (self.w * t).sin_cos();
        let w = self.w;
        let x = self.x0
            + Vector6::new(
                self.line * t,
                self.lateral * s,
                self.lift * (1.0 - c),
                self.yaw * s,
                0.0,
                0.0,
            );
        let v = Vector6::new(
            self.line,
            self.lateral * w * c,
            self.lift * w * s,
            self.yaw * w * c,
            0.0,
            0.0,
        );
        let a = Vector6::new(
            0.0,
            -self.lateral * w * w * s,
            self.lift * w * w * c,
            -self.yaw * w * w * s,
            0.0,
            0.0,
        );
        (x, v, a)
    }
}

fn pose_from(x: &Vector6<f64>) -> Pose {
    Pose::from_xyz_rpy([x[0], x[1], x[2]], [x[5], x[4], x[3]])
}

/// Plant state: q, v = (ν, η̇) and the steering φ.
struct Plant {
    model: WmmModel,
    data: WmmData,
    q: [f64; 9],
    v: [f64; 7],
    beta: f64,
    kappa: f64,
}

impl Plant {
    fn new(model: WmmModel) -> Self {
        let mut q = [0.0; 9];
        q[3..].copy_from_slice(&POSE);
        Self {
            data: WmmData::new(&model),
            model,
            q,
            v: [0.0; 7],
            beta: 0.0,
            kappa: 0.0,
        }
    }

    fn body_velocity(&self) -> [f64; 3] {
        let (s, c) = self.beta.sin_cos();
        [c * self.v[0], s * self.v[0], self.kappa * self.v[0]]
    }

    /// One control period under the torque `tau` on v with the steering
    /// following (β, κ) at the rates (β̇, κ̇). With `velocity_interface` the
    /// platform's ν is held at `nu_ref` (Assumption 7) and only the arm
    /// rows of the dynamics are integrated.
    fn advance(
        &mut self,
        substeps: usize,
        tau: &[f64; 7],
        phi: SteeringConfiguration,
        velocity_interface: Option<(f64, f64)>,
    ) {
        self.beta = phi.beta;
        self.kappa = phi.kappa;
        let h = DT / substeps as f64;
        for sub in 0..substeps {
            let t = sub as f64 * h;
            let phi_t = SteeringConfiguration {
                beta: self.beta + phi.beta_dot * t,
                kappa: self.kappa + phi.kappa_dot * t,
                ..phi
            };
            if let Some((nu, nu_dot)) = velocity_interface {
                self.v[0] = nu + nu_dot * t;
            }
            let wheels = steering_from_icr(&self.model.platform, phi_t.beta, phi_t.kappa);
            reduced_dynamics(
                &self.model,
                &mut self.data,
                &self.q,
                &self.v,
                &phi_t,
                &wheels,
            );
            let vv = DVector::from_column_slice(&self.v);
            let tau = DVector::from_column_slice(tau);
            let rhs = &tau - &self.data.coriolis_matrix * &vv - &self.data.gravity;
            let m: DMatrix<f64> = self.data.mass_matrix.clone();
            let vdot = if let Some((_, nu_dot)) = velocity_interface {
                // Arm rows: M_m η̈ = τ_m − M_pmᵀ ν̇ − C_m,· v − g_m.
                let mm = m.view((1, 1), (6, 6)).into_owned();
                let r = DVector::from_fn(6, |i, _| rhs[1 + i] - m[(1 + i, 0)] * nu_dot);
                let eta_ddot = mm.cholesky().expect("M_m s.p.d.").solve(&r);
                let mut vd = DVector::zeros(7);
                vd[0] = nu_dot;
                vd.rows_mut(1, 6).copy_from(&eta_ddot);
                vd
            } else {
                m.cholesky().expect("M s.p.d.").solve(&rhs)
            };
            // q̇ = S(q, φ) v with the velocities at the start of the substep.
            let (s, c) = self.q[2].sin_cos();
            let (sb, cb) = phi_t.beta.sin_cos();
            let nu = self.v[0];
            self.q[0] += h * nu * (c * cb - s * sb);
            self.q[1] += h * nu * (s * cb + c * sb);
            self.q[2] += h * nu * phi_t.kappa;
            for i in 0..6 {
                self.q[3 + i] += h * self.v[1 + i];
            }
            for i in 0..7 {
                self.v[i] += h * vdot[i];
            }
        }
        self.beta += phi.beta_dot * DT;
        self.kappa += phi.kappa_dot * DT;
    }
}

/// One closed-loop sample.
struct Sample {
    outcome: TrackingOutcome,
    storage: f64,
    null_space: f64,
    error_translation: f64,
    error_rotation: f64,
    nu_ref: f64,
}

/// Runs the loop for `t_end` s; the trajectory stops at `t_stop` (if any).
fn run(
    config: &WholeBodyTrackingConfig,
    trajectory: impl Fn(&Vector6<f64>) -> Trajectory,
    initial_offset: Vector6<f64>,
    t_end: f64,
    t_stop: Option<f64>,
    velocity_interface: bool,
    substeps: usize,
) -> Vec<Sample> {
    let model = lru2();
    let wbt = WholeBodyTracking::new(model.clone(), config).unwrap();
    let mut ws = WholeBodyTrackingWorkspace::new(&wbt);
    let mut plant = Plant::new(model.clone());
    let mut arm = ArmData::new(&model.tree);
    let x0 = ee_coordinates(&model, &mut arm, &plant.q) - initial_offset;
    let traj = trajectory(&x0);
    let mut out = Vec::new();
    let steps = (t_end / DT).round() as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let stopped = t_stop.is_some_and(|ts| t >= ts);
        let (x, v, a) = traj.at(t_stop.map_or(t, |ts| t.min(ts)));
        let (v, a) = if stopped {
            (Vector6::zeros(), Vector6::zeros())
        } else {
            (v, a)
        };
        let desired = TrackingDesired {
            pose: pose_from(&x),
            velocity: v,
            acceleration: a,
            posture: POSE,
            posture_velocity: [0.0; 6],
            posture_acceleration: [0.0; 6],
            end_of_trajectory: stopped,
            nu_limit: f64::INFINITY,
            null_space_weight: None,
        };
        let eta_dot: [f64; 6] = std::array::from_fn(|i| plant.v[1 + i]);
        let q = plant.q;
        let w = plant.body_velocity();
        let outcome = wbt.step(
            &mut ws,
            &TrackingState {
                q: &q,
                body_velocity: &w,
                joint_velocity: &eta_dot,
            },
            &desired,
        );
        assert!(outcome.fault().is_none(), "t = {t}: {outcome:?}");
        let e = ws.pose_error;
        out.push(Sample {
            outcome,
            storage: ws.storage.total(),
            null_space: ws.storage.null_space,
            error_translation: (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt(),
            error_rotation: (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]).sqrt(),
            nu_ref: ws.reference.nu,
        });
        let r = ws.reference;
        let phi = SteeringConfiguration {
            beta: r.beta,
            kappa: r.kappa,
            beta_dot: ws.rates.beta_dot,
            kappa_dot: ws.rates.kappa_dot,
        };
        let tau: [f64; 7] = std::array::from_fn(|i| ws.torque[i]);
        let vi = velocity_interface.then_some((r.nu, ws.rates.nu_dot));
        plant.advance(substeps, &tau, phi, vi);
    }
    out
}

fn curve(x0: &Vector6<f64>) -> Trajectory {
    Trajectory {
        x0: *x0,
        line: 0.06,
        lateral: 0.08,
        lift: 0.03,
        yaw: 0.15,
        w: 0.4,
    }
}

fn offset() -> Vector6<f64> {
    Vector6::new(0.03, -0.02, 0.02, 0.05, -0.03, 0.04)
}

#[test]
fn storage_never_increases_while_tracking_with_a_perfect_model() {
    let samples = run(
        &WholeBodyTrackingConfig::default(),
        curve,
        offset(),
        6.0,
        None,
        false,
        FINE_SUBSTEPS,
    );
    let v0 = samples[0].storage;
    assert!(v0 > 0.1, "V(0) = {v0}");
    // Each 1 ms step may add at most the integration error of the ZOH.
    let mut worst = 0.0_f64;
    for pair in samples.windows(2) {
        worst = worst.max(pair[1].storage - pair[0].storage);
    }
    assert!(worst <= 1e-6 * v0, "V increased by {worst} (V0 = {v0})");
    let tracking = samples
        .iter()
        .filter(|s| s.outcome == TrackingOutcome::Tracking)
        .count();
    assert!(
        tracking > samples.len() * 9 / 10,
        "{tracking} tracking steps"
    );
    let last = samples.last().unwrap();
    assert!(last.storage < 0.2 * v0, "V {} of {v0}", last.storage);
    eprintln!(
        "V(0) {v0:.4} J, V(6 s) {:.5} J, largest step increase {worst:.2e} J, final error {:.2} mm / {:.2}°",
        last.storage,
        1e3 * last.error_translation,
        last.error_rotation.to_degrees()
    );
}

#[test]
fn end_of_trajectory_regulation_converges_in_both_variants() {
    for variant in [
        EndOfTrajectory::KinematicCondition,
        EndOfTrajectory::ZeroReference,
    ] {
        let config = WholeBodyTrackingConfig {
            end_of_trajectory: variant,
            ..WholeBodyTrackingConfig::default()
        };
        let t_stop = 3.0;
        let samples = run(
            &config,
            curve,
            offset(),
            12.0,
            Some(t_stop),
            false,
            SUBSTEPS,
        );
        let k_stop = (t_stop / DT).round() as usize;
        assert_eq!(
            samples[k_stop].outcome,
            TrackingOutcome::Regulating(variant)
        );
        assert!(samples[k_stop - 1].outcome != TrackingOutcome::Regulating(variant));
        // The null-space part drops joints 4 and 5: a jump at the switch.
        let jump = samples[k_stop].null_space - samples[k_stop - 1].null_space;
        let step_before = (samples[k_stop - 1].null_space - samples[k_stop - 2].null_space).abs();
        assert!(
            jump.abs() > 10.0 * step_before,
            "{variant:?}: V_ns jump {jump} vs {step_before}"
        );
        let at_stop = samples[k_stop].error_translation;
        let last = samples.last().unwrap();
        assert!(
            last.error_translation < 0.3 * at_stop.max(0.005) && last.error_translation < 0.01,
            "{variant:?}: error {} m at the end, {at_stop} m at the stop",
            last.error_translation
        );
        // After the switch, V decays (here: no increase beyond the ZOH error).
        let v_stop = samples[k_stop].storage;
        let worst = samples[k_stop..]
            .windows(2)
            .map(|p| p[1].storage - p[0].storage)
            .fold(0.0_f64, f64::max);
        assert!(
            worst <= 1e-6 * v_stop.max(1e-3),
            "{variant:?}: V rose by {worst}"
        );
        assert!(last.storage < v_stop);
        eprintln!(
            "{variant:?}: error {:.2} mm at the stop, {:.2} mm / {:.2}° after 9 s; V_ns jump {jump:.4} J",
            1e3 * at_stop,
            1e3 * last.error_translation,
            last.error_rotation.to_degrees()
        );
    }
}

#[test]
fn velocity_interface_arm_rows_track_the_task() {
    let samples = run(
        &WholeBodyTrackingConfig::default(),
        curve,
        offset(),
        8.0,
        None,
        true,
        SUBSTEPS,
    );
    let tail = &samples[samples.len() - 2000..];
    let worst = tail
        .iter()
        .map(|s| s.error_translation)
        .fold(0.0_f64, f64::max);
    assert!(worst < 0.01, "translation error {worst} m in the last 2 s");
    assert!(tail.iter().all(|s| s.error_rotation < 0.05));
    assert!(samples.iter().any(|s| s.nu_ref > 0.05));
}

/// At the pose `x`, moving 5 cm/s along world x, the posture `posture`.
fn moving_from(x: &Vector6<f64>, posture: [f64; 6]) -> TrackingDesired {
    TrackingDesired {
        pose: pose_from(x),
        velocity: Vector6::new(0.05, 0.0, 0.0, 0.0, 0.0, 0.0),
        acceleration: Vector6::zeros(),
        posture,
        posture_velocity: [0.0; 6],
        posture_acceleration: [0.0; 6],
        end_of_trajectory: false,
        nu_limit: f64::INFINITY,
        null_space_weight: None,
    }
}

#[test]
fn bad_samples_hold_gravity_or_zero_torque() {
    let model = lru2();
    let wbt = WholeBodyTracking::new(model.clone(), &WholeBodyTrackingConfig::default()).unwrap();
    let mut ws = WholeBodyTrackingWorkspace::new(&wbt);
    let mut q = [0.0; 9];
    q[3..].copy_from_slice(&POSE);
    let mut arm = ArmData::new(&model.tree);
    let x = ee_coordinates(&model, &mut arm, &q);
    let good = moving_from(&x, POSE);
    let state = TrackingState {
        q: &q,
        body_velocity: &[0.0; 3],
        joint_velocity: &[0.0; 6],
    };
    assert_eq!(wbt.step(&mut ws, &state, &good), TrackingOutcome::Tracking);
    let mut bad = good;
    bad.velocity[2] = f64::NAN;
    assert_eq!(
        wbt.step(&mut ws, &state, &bad),
        TrackingOutcome::Hold(WholeBodyFault::NonFiniteDesired)
    );
    assert_eq!(ws.platform_force(), 0.0);
    // Hold = the arm's gravity torques at q.
    let mut data = WmmData::new(&model);
    reduced_dynamics(
        &model,
        &mut data,
        &q,
        &[0.0; 7],
        &SteeringConfiguration::default(),
        &[0.0; 4],
    );
    for i in 0..6 {
        assert!((ws.arm_torques()[i] - data.gravity[1 + i]).abs() < 1e-9);
    }
    let mut nan_q = q;
    nan_q[4] = f64::INFINITY;
    let state = TrackingState { q: &nan_q, ..state };
    assert_eq!(
        wbt.step(&mut ws, &state, &good),
        TrackingOutcome::ZeroTorque(WholeBodyFault::NonFiniteState)
    );
    assert!(ws.torque.iter().all(|t| *t == 0.0));
}

#[test]
fn the_thesis_null_space_joints_4_5_6_are_singular_for_the_upright_arm() {
    // Platform (x, y, θ) and joint 1 all move the arm in the plane; with the
    // wrist (4–6) fixed, joints 2 and 3 add z and one tilt: five task
    // coordinates, never the sixth.
    let model = lru2();
    let config = WholeBodyTrackingConfig {
        null_space_joints: [4, 5, 6],
        ..WholeBodyTrackingConfig::default()
    };
    let wbt = WholeBodyTracking::new(model.clone(), &config).unwrap();
    let mut ws = WholeBodyTrackingWorkspace::new(&wbt);
    let mut arm = ArmData::new(&model.tree);
    for pose in [POSE, whole_body_common::HOME] {
        let mut q = [0.0; 9];
        q[3..].copy_from_slice(&pose);
        let x = ee_coordinates(&model, &mut arm, &q);
        let desired = moving_from(&x, pose);
        let state = TrackingState {
            q: &q,
            body_velocity: &[0.0; 3],
            joint_velocity: &[0.0; 6],
        };
        assert_eq!(
            wbt.step(&mut ws, &state, &desired),
            TrackingOutcome::Hold(WholeBodyFault::SingularTask)
        );
        let default =
            WholeBodyTracking::new(model.clone(), &WholeBodyTrackingConfig::default()).unwrap();
        let mut dws = WholeBodyTrackingWorkspace::new(&default);
        assert_eq!(
            default.step(&mut dws, &state, &desired),
            TrackingOutcome::Tracking
        );
    }
}

/// The null-space weights: `None` is the thesis' τ_y of the form solved
/// (locked: only the last q_y), `Some(w)` weighs each of the three, so a
/// caller can fade a dropped coordinate: the arm torque differs by
/// exactly w G q̃ at that joint; a weight outside [0, 1] is refused.
#[test]
fn null_space_weights_scale_each_coordinates_stiffness_torque() {
    let model = lru2();
    let config = WholeBodyTrackingConfig::default();
    let wbt = WholeBodyTracking::new(model.clone(), &config).unwrap();
    let mut ws = WholeBodyTrackingWorkspace::new(&wbt);
    let mut q = [0.0; 9];
    q[3..].copy_from_slice(&POSE);
    let mut arm = ArmData::new(&model.tree);
    let x = ee_coordinates(&model, &mut arm, &q);
    // The posture 0.1 rad off at every joint, the trajectory stopped
    // (locked steering: only the last null-space joint kept).
    let mut desired = moving_from(&x, POSE.map(|p| p - 0.1));
    desired.end_of_trajectory = true;
    desired.velocity = Vector6::zeros();
    let state = TrackingState {
        q: &q,
        body_velocity: &[0.0; 3],
        joint_velocity: &[0.0; 6],
    };
    let torques = |ws: &mut WholeBodyTrackingWorkspace, w: Option<[f64; 3]>| {
        // (A struct update of `desired` in this closure crashed rustc 1.95 (broken MIR).)
        let mut d = desired;
        d.null_space_weight = w;
        assert!(wbt.step(ws, &state, &d).fault().is_none());
        (ws.arm_torques(), ws.storage.null_space)
    };
    let (thesis, e_thesis) = torques(&mut ws, None);
    let (same, e_same) = torques(&mut ws, Some([0.0, 0.0, 1.0]));
    assert_eq!(thesis, same);
    assert_eq!(e_thesis, e_same);
    let (faded, e_faded) = torques(&mut ws, Some([0.5, 0.25, 1.0]));
    let joints: Vec<(usize, f64)> = wbt.null_space_joints(false).collect();
    for (i, (k, g)) in joints.iter().enumerate() {
        let w = [0.5, 0.25, 0.0][i];
        // τ = … − τ_y, q̃ = +0.1 rad.
        let expected = thesis[*k] - w * g * 0.1;
        assert!(
            (faded[*k] - expected).abs() < 1e-9,
            "joint {}: {} vs {expected}",
            k + 1,
            faded[*k]
        );
    }
    let dropped: f64 = joints[..2]
        .iter()
        .zip([0.5, 0.25])
        .map(|((_, g), w)| 0.5 * w * g * 0.01)
        .sum();
    assert!((e_faded - e_thesis - dropped).abs() < 1e-12);
    let bad = TrackingDesired {
        null_space_weight: Some([1.5, 0.0, 1.0]),
        ..desired
    };
    assert_eq!(
        wbt.step(&mut ws, &state, &bad),
        TrackingOutcome::Hold(WholeBodyFault::NonFiniteDesired)
    );
}
