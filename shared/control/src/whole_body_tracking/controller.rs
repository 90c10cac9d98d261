//! One step of the whole-body passivity-based tracking controller with
//! implicit steering, §3.3.2–3.3.3: the kinematic stability condition
//! (3.79)–(3.80) gives (φ_ref, v_ref) and its rates, and the torque law
//!
//! ```text
//! τ = M v̇_ref + C v_ref + g − τ_wgc − H s − Sᵀ Jᵀ K_x x̃ − τ_y      (3.74)
//! τ_y = (0, G q̃_y)                                                (3.75)
//! ```
//!
//! acts on v = (ν, η̇) ∈ R^7 with the reduced dynamics (2.33) at φ_ref. The
//! storage function V_{x,y} (3.76) is reported in its three parts.
//!
//! **Damping.** H is configuration dependent, by the double diagonalisation
//! [Alb+03] of an extended task that is square in its coordinates:
//! - while tracking, x_e = (x, η_4..6) over the nine q: Λ_e = (J_e M̄⁻¹
//!   J_eᵀ)⁻¹, K_e = diag(K_x, G), D_e from ζ, H̄ = J_eᵀ D_e J_e and
//!   H = Sᵀ H̄ S, as in (3.50);
//! - with the steering locked (end of trajectory, or held at a standstill),
//!   x_e = (x, η_6) over the seven v: H = J_eᵀ D_e J_e with J_e = (J S, e_η6).
//!
//! (η_4..6 and η_6 stand for the configured null-space joints, default 1, 4,
//! 6, and the last of them.)
//!
//! Both are positive definite wherever the kinematic stability condition
//! is solvable, which is what makes (3.81) negative definite.
//!
//! **Velocity interface** (3.52)–(3.58): the platform follows (ν_ref, β_ref,
//! κ_ref) on its velocity interface and the arm takes the arm rows of the
//! same law. They contain the inertia-coupling compensation M_pmᵀ ν̇_ref +
//! C_mp ν_ref of (3.58) because M v̇_ref + C v_ref is the full reduced
//! model.
//!
//! τ_wgc = 0, as in the experiments of §3.3.4.

use super::config::{EndOfTrajectory, WholeBodyTrackingConfig};
use super::kinematic_stability::{
    TaskKinematicInput, TaskKinematicMotion, TaskKinematicRates, TaskKinematicReference,
    TaskKinematicStability, M, NQ, N_Y,
};
use crate::parameter::InvalidParameter;
use crate::platform_tracking::ReducedPlatformDynamics;
use crate::whole_body::impedance::{
    analytical_jacobian_rate, double_diagonalization_damping_7, double_diagonalization_damping_9,
    pose_error,
};
use crate::whole_body::{WholeBodyFault, N_ARM, N_V};
use etna_model::arm::{self, FrameId, Pose};
use etna_model::platform::constraints::steering_from_icr;
use etna_model::task::{analytical_jacobian, pose_coordinates};
use etna_model::wmm::{reduced_dynamics, SteeringConfiguration, WmmData, WmmModel, N_PLATFORM};
use nalgebra::{Cholesky, DMatrix, SMatrix, SVector, Vector6};

/// n × n matrices on v.
type VMatrix = SMatrix<f64, N_V, N_V>;
/// Tracking extended task (x, η_4..6) over q: 9 × 9.
type QMatrix = SMatrix<f64, NQ, NQ>;

/// Measured state.
#[derive(Debug, Clone, Copy)]
pub struct TrackingState<'a> {
    /// q = (x, y, θ, η): platform pose in the world frame and the arm joints.
    pub q: &'a [f64; NQ],
    /// Measured platform body twist (v_x, v_y, ω).
    pub body_velocity: &'a [f64; 3],
    /// Measured η̇, rad/s.
    pub joint_velocity: &'a [f64; N_ARM],
}

/// Desired end-effector and null-space motion at this instant.
#[derive(Debug, Clone, Copy)]
pub struct TrackingDesired {
    /// x_des: the end-effector pose in the world frame.
    pub pose: Pose,
    /// ẋ_des (ṗ and yaw-pitch-roll rates).
    pub velocity: Vector6<f64>,
    /// ẍ_des.
    pub acceleration: Vector6<f64>,
    /// η_des of the null-space joints (entries 4–6; the others are unused).
    pub posture: [f64; N_ARM],
    /// η̇_des.
    pub posture_velocity: [f64; N_ARM],
    /// η̈_des.
    pub posture_acceleration: [f64; N_ARM],
    /// The trajectory has stopped (ẋ_des ≡ 0 from now on): switch to the
    /// regulation of §3.3.3. Clearing it resumes tracking.
    pub end_of_trajectory: bool,
    /// |ν_ref| in the law is limited to this, m/s (`f64::INFINITY`: no
    /// limit). The LRU2 limits it to 0.5 m/s while the steering is not
    /// consistent (Exp. 3.7); a limited ν_ref has ν̇_ref = 0.
    pub nu_limit: f64,
    /// `None`: τ_y of (3.75) over the null-space joints of the form solved
    /// (all three while tracking, the last with the steering locked), as
    /// in the thesis. `Some(w)`: τ_y = Σ w_k G_k q̃_k over all three, so a
    /// caller can fade the dropped coordinates out instead of dropping
    /// their torque at once (the jump of Fig. 3.23).
    pub null_space_weight: Option<[f64; N_Y]>,
}

/// Which law produced the command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrackingOutcome {
    /// (3.74) with the steering from (3.79).
    Tracking,
    /// (3.74) with the steering held at a standstill of the platform
    /// reference (locked form, joint 6 alone in the null space).
    SteeringHeld,
    /// End of trajectory: locked steering, one of the two variants.
    Regulating(EndOfTrajectory),
    /// Bad desired sample or a singular task: gravity compensation only,
    /// no platform force.
    Hold(WholeBodyFault),
    /// Bad measurement: zero torque and zero platform force.
    ZeroTorque(WholeBodyFault),
}

impl TrackingOutcome {
    /// The fault, if the controller did not run.
    pub fn fault(&self) -> Option<WholeBodyFault> {
        match *self {
            TrackingOutcome::Hold(f) | TrackingOutcome::ZeroTorque(f) => Some(f),
            _ => None,
        }
    }
}

/// V_{x,y} of (3.76) in its three parts (Fig. 3.23).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingStorage {
    /// ½ sᵀ M s, J.
    pub kinetic: f64,
    /// ½ x̃ᵀ K_x x̃, J.
    pub task: f64,
    /// ½ q̃_yᵀ G q̃_y over the active null-space coordinates, J.
    pub null_space: f64,
}

impl TrackingStorage {
    /// V_{x,y}.
    pub fn total(&self) -> f64 {
        self.kinetic + self.task + self.null_space
    }
}

/// Immutable part: the WMM model, the end-effector frame and the gains.
#[derive(Debug, Clone)]
pub struct WholeBodyTracking {
    model: WmmModel,
    ee: FrameId,
    config: WholeBodyTrackingConfig,
    stiffness: [f64; M],
    platform: ReducedPlatformDynamics,
}

/// Preallocated workspace of [`WholeBodyTracking::step`], its state (held
/// and locked steering) and its outputs.
#[derive(Debug, Clone)]
pub struct WholeBodyTrackingWorkspace {
    data: WmmData,
    j_a_dyn: DMatrix<f64>,
    kinematics: TaskKinematicStability,
    locked: Option<(f64, f64)>,
    /// J_a = ∂x/∂q, 6 × 9.
    pub jacobian: SMatrix<f64, M, NQ>,
    /// J̇_a along the measured motion.
    pub jacobian_rate: SMatrix<f64, M, NQ>,
    /// J S(φ_ref), 6 × 7.
    pub jacobian_v: SMatrix<f64, M, N_V>,
    /// x of the end effector.
    pub pose: Vector6<f64>,
    /// x_des.
    pub pose_des: Vector6<f64>,
    /// x̃ = x − x_des (angles wrapped).
    pub pose_error: Vector6<f64>,
    /// Measured ẋ.
    pub task_velocity: Vector6<f64>,
    /// η − η_des of all six joints (the null-space ones are used).
    pub joint_error: [f64; N_ARM],
    /// (φ_ref, v_ref) of this step.
    pub reference: TaskKinematicReference,
    /// Their rates.
    pub rates: TaskKinematicRates,
    /// v = (ν, η̇), ν projected on Σ(φ_ref).
    pub velocity: SVector<f64, N_V>,
    /// s = v − v_ref.
    pub sliding: SVector<f64, N_V>,
    /// H on v.
    pub damping: VMatrix,
    /// The reduced M(q, φ_ref).
    pub mass_matrix: VMatrix,
    /// g on v.
    pub gravity: SVector<f64, N_V>,
    /// The command τ = (τ_ν, τ_m) on v, (3.74).
    pub torque: SVector<f64, N_V>,
    /// V_{x,y} parts.
    pub storage: TrackingStorage,
}

impl WholeBodyTrackingWorkspace {
    /// Allocates every buffer for `wbt`'s model.
    pub fn new(wbt: &WholeBodyTracking) -> Self {
        Self {
            data: WmmData::new(&wbt.model),
            j_a_dyn: DMatrix::zeros(M, wbt.model.nq()),
            kinematics: TaskKinematicStability::new(&wbt.config.kinematic_gains())
                .expect("gains validated by WholeBodyTracking::new"),
            locked: None,
            jacobian: SMatrix::zeros(),
            jacobian_rate: SMatrix::zeros(),
            jacobian_v: SMatrix::zeros(),
            pose: Vector6::zeros(),
            pose_des: Vector6::zeros(),
            pose_error: Vector6::zeros(),
            task_velocity: Vector6::zeros(),
            joint_error: [0.0; N_ARM],
            reference: TaskKinematicReference::default(),
            rates: TaskKinematicRates::default(),
            velocity: SVector::zeros(),
            sliding: SVector::zeros(),
            damping: VMatrix::zeros(),
            mass_matrix: VMatrix::zeros(),
            gravity: SVector::zeros(),
            torque: SVector::zeros(),
            storage: TrackingStorage::default(),
        }
    }

    /// The steering held when the platform reference stands still, e.g. the
    /// measured (β, κ) at the switch into this controller.
    pub fn hold_steering(&mut self, beta: f64, kappa: f64) {
        self.kinematics.hold(beta, kappa);
    }

    /// The locked (β̄, κ̄) of the regulation phase, if it runs.
    pub fn locked_steering(&self) -> Option<(f64, f64)> {
        self.locked
    }

    /// τ_ν, the platform force along ν (reduced wrench) of this step, N.
    pub fn platform_force(&self) -> f64 {
        self.torque[0]
    }

    /// The arm torques of this step, N m.
    pub fn arm_torques(&self) -> [f64; N_ARM] {
        std::array::from_fn(|i| self.torque[1 + i])
    }

    /// The reduced-model quantities of the last step.
    pub fn wmm_data(&self) -> &WmmData {
        &self.data
    }
}

impl WholeBodyTracking {
    /// Builds the controller for `model` (its tree's tip is the end
    /// effector) after validating `config`.
    pub fn new(
        model: WmmModel,
        config: &WholeBodyTrackingConfig,
    ) -> Result<Self, InvalidParameter> {
        config.validate()?;
        if model.n_arm() != N_ARM {
            return Err(InvalidParameter::new(
                "urdf",
                format!(
                    "the whole-body tracking controller is built for a {N_ARM}-joint arm, the model has {}",
                    model.n_arm()
                ),
            ));
        }
        Ok(Self {
            ee: model.tree.tip,
            stiffness: config.stiffness(),
            platform: ReducedPlatformDynamics::new(&model.platform),
            config: *config,
            model,
        })
    }

    /// The WMM model.
    pub fn model(&self) -> &WmmModel {
        &self.model
    }

    /// The gains.
    pub fn config(&self) -> &WholeBodyTrackingConfig {
        &self.config
    }

    /// One control step; the command is in `ws.torque`. Never allocates;
    /// never outputs NaN.
    pub fn step(
        &self,
        ws: &mut WholeBodyTrackingWorkspace,
        state: &TrackingState<'_>,
        desired: &TrackingDesired,
    ) -> TrackingOutcome {
        let finite = state
            .q
            .iter()
            .chain(state.body_velocity)
            .chain(state.joint_velocity)
            .all(|x| x.is_finite());
        if !finite {
            ws.torque = SVector::zeros();
            ws.storage = TrackingStorage::default();
            return TrackingOutcome::ZeroTorque(WholeBodyFault::NonFiniteState);
        }
        let desired_finite = desired
            .pose
            .translation
            .iter()
            .chain(desired.pose.rotation.iter())
            .chain(desired.velocity.iter())
            .chain(desired.acceleration.iter())
            .chain(&desired.posture)
            .chain(&desired.posture_velocity)
            .chain(&desired.posture_acceleration)
            .all(|x| x.is_finite())
            && !desired.nu_limit.is_nan()
            && desired.nu_limit >= 0.0
            && desired
                .null_space_weight
                .is_none_or(|w| w.iter().all(|x| (0.0..=1.0).contains(x)));
        if !desired_finite {
            return self.hold(ws, state, WholeBodyFault::NonFiniteDesired);
        }
        let q = state.q;
        let w = state.body_velocity;
        let (st, ct) = q[2].sin_cos();
        // Measured q̇ = (R_z ᵇw, η̇).
        let mut qd = [0.0; NQ];
        qd[0] = ct * w[0] - st * w[1];
        qd[1] = st * w[0] + ct * w[1];
        qd[2] = w[2];
        qd[N_PLATFORM..].copy_from_slice(state.joint_velocity);

        // Task kinematics x, J_a, ẋ, J̇_a along the measured motion.
        let tree = &self.model.tree;
        arm::frame_jacobian_time_variation(tree, &mut ws.data.tree, q, &qd, self.ee);
        ws.pose = pose_coordinates(&arm::frame_placement(tree, &ws.data.tree, self.ee));
        if analytical_jacobian(&ws.data.tree.jacobian, &ws.pose, &mut ws.j_a_dyn).is_err() {
            return self.hold(ws, state, WholeBodyFault::EulerSingularity);
        }
        for r in 0..M {
            for c in 0..NQ {
                ws.jacobian[(r, c)] = ws.j_a_dyn[(r, c)];
                ws.jacobian_rate[(r, c)] = ws.data.tree.jacobian_dot[(r, c)];
            }
        }
        ws.task_velocity = ws.jacobian * SVector::<f64, NQ>::from_column_slice(&qd);
        if !analytical_jacobian_rate(
            &ws.jacobian,
            &mut ws.jacobian_rate,
            &ws.pose,
            &ws.task_velocity,
        ) {
            return self.hold(ws, state, WholeBodyFault::EulerSingularity);
        }
        ws.pose_des = pose_coordinates(&desired.pose);
        ws.pose_error = pose_error(&ws.pose, &ws.pose_des);
        ws.joint_error = std::array::from_fn(|k| q[N_PLATFORM + k] - desired.posture[k]);
        let joint_error = ws.joint_error;

        // The phase: the end of the trajectory locks the last steering.
        if desired.end_of_trajectory {
            if ws.locked.is_none() {
                ws.locked = Some((ws.reference.beta, ws.reference.kappa));
            }
        } else if let Some((beta, kappa)) = ws.locked.take() {
            ws.kinematics.hold(beta, kappa);
        }

        // (φ_ref, v_ref) and their rates, (3.79)–(3.80).
        let input = TaskKinematicInput {
            jacobian: &ws.jacobian,
            heading: q[2],
            task_error: &ws.pose_error,
            task_velocity_des: &desired.velocity,
            joint_error: &joint_error,
            joint_velocity_des: &desired.posture_velocity,
        };
        let motion = TaskKinematicMotion {
            jacobian_rate: &ws.jacobian_rate,
            heading_rate: w[2],
            task_velocity: &ws.task_velocity,
            task_acceleration_des: &desired.acceleration,
            joint_velocity: state.joint_velocity,
            joint_acceleration_des: &desired.posture_acceleration,
        };
        let (solved, outcome) = match ws.locked {
            None => (ws.kinematics.solve(&input), None),
            Some((beta, kappa)) => match self.config.end_of_trajectory {
                EndOfTrajectory::KinematicCondition => (
                    ws.kinematics.solve_locked(&input, beta, kappa),
                    Some(TrackingOutcome::Regulating(
                        EndOfTrajectory::KinematicCondition,
                    )),
                ),
                EndOfTrajectory::ZeroReference => (
                    Ok(TaskKinematicReference {
                        beta,
                        kappa,
                        holding: true,
                        ..TaskKinematicReference::default()
                    }),
                    Some(TrackingOutcome::Regulating(EndOfTrajectory::ZeroReference)),
                ),
            },
        };
        let Ok(reference) = solved else {
            return self.hold(ws, state, WholeBodyFault::SingularTask);
        };
        let rates = if outcome == Some(TrackingOutcome::Regulating(EndOfTrajectory::ZeroReference))
        {
            Ok(TaskKinematicRates::default())
        } else {
            ws.kinematics.rates(&input, &motion, &reference)
        };
        let Ok(rates) = rates else {
            return self.hold(ws, state, WholeBodyFault::SingularTask);
        };
        let outcome = outcome.unwrap_or(if reference.holding {
            TrackingOutcome::SteeringHeld
        } else {
            TrackingOutcome::Tracking
        });
        ws.reference = reference;
        ws.rates = rates;

        // Reduced dynamics at φ_ref with v = (ν, η̇).
        let phi = SteeringConfiguration {
            beta: reference.beta,
            kappa: reference.kappa,
            beta_dot: rates.beta_dot,
            kappa_dot: rates.kappa_dot,
        };
        ws.velocity[0] = self
            .platform
            .project_velocity(reference.beta, reference.kappa, w);
        for k in 0..N_ARM {
            ws.velocity[1 + k] = state.joint_velocity[k];
        }
        let wheel_angles = steering_from_icr(&self.model.platform, phi.beta, phi.kappa);
        reduced_dynamics(
            &self.model,
            &mut ws.data,
            q,
            ws.velocity.as_slice(),
            &phi,
            &wheel_angles,
        );
        let mut coriolis = VMatrix::zeros();
        for r in 0..N_V {
            ws.gravity[r] = ws.data.gravity[r];
            for c in 0..N_V {
                ws.mass_matrix[(r, c)] = ws.data.mass_matrix[(r, c)];
                coriolis[(r, c)] = ws.data.coriolis_matrix[(r, c)];
            }
        }
        for r in 0..M {
            for c in 0..N_V {
                ws.jacobian_v[(r, c)] = (0..NQ)
                    .map(|k| ws.jacobian[(r, k)] * ws.data.s[(k, c)])
                    .sum();
            }
        }

        // H, by the double diagonalisation of the extended task.
        let locked_form = reference.holding;
        let damping = if locked_form {
            self.locked_damping(ws)
        } else {
            self.tracking_damping(ws)
        };
        let Some(damping) = damping else {
            return self.hold(ws, state, WholeBodyFault::Damping);
        };
        ws.damping = damping;

        // (3.74)–(3.75).
        let mut v_ref = SVector::<f64, N_V>::zeros();
        let mut v_ref_dot = SVector::<f64, N_V>::zeros();
        v_ref[0] = reference.nu.clamp(-desired.nu_limit, desired.nu_limit);
        v_ref_dot[0] = if v_ref[0] == reference.nu {
            rates.nu_dot
        } else {
            0.0
        };
        for k in 0..N_ARM {
            v_ref[1 + k] = reference.joint_rates[k];
            v_ref_dot[1 + k] = rates.joint_accelerations[k];
        }
        ws.sliding = ws.velocity - v_ref;
        let k_x = Vector6::from(self.stiffness);
        let task_force = k_x.component_mul(&ws.pose_error);
        let mut tau_y = SVector::<f64, N_V>::zeros();
        let mut null_energy = 0.0;
        let all = self.null_space_joints(false).zip(0..N_Y);
        for ((k, g), i) in all {
            let w = match desired.null_space_weight {
                Some(w) => w[i],
                None if locked_form && i + 1 < N_Y => 0.0,
                None => 1.0,
            };
            tau_y[1 + k] = w * g * joint_error[k];
            null_energy += 0.5 * w * g * joint_error[k] * joint_error[k];
        }
        ws.torque = ws.mass_matrix * v_ref_dot + coriolis * v_ref + ws.gravity
            - ws.damping * ws.sliding
            - ws.jacobian_v.transpose() * task_force
            - tau_y;
        ws.storage = TrackingStorage {
            kinetic: 0.5 * ws.sliding.dot(&(ws.mass_matrix * ws.sliding)),
            task: 0.5 * ws.pose_error.dot(&task_force),
            null_space: null_energy,
        };
        if ws.torque.iter().any(|x| !x.is_finite()) {
            return self.hold(ws, state, WholeBodyFault::SingularTask);
        }
        outcome
    }

    /// Tracking: H = Sᵀ J_eᵀ D_e J_e S over the nine q, x_e = (x, η_4..6).
    fn tracking_damping(&self, ws: &WholeBodyTrackingWorkspace) -> Option<VMatrix> {
        let mut j_e = QMatrix::zeros();
        j_e.fixed_view_mut::<M, NQ>(0, 0).copy_from(&ws.jacobian);
        for (i, (k, _)) in self.null_space_joints(false).enumerate() {
            j_e[(M + i, N_PLATFORM + k)] = 1.0;
        }
        let m_bar = QMatrix::from_fn(|r, c| ws.data.tree.mass_matrix[(r, c)]);
        let m_inv = Cholesky::new(m_bar)?.inverse();
        let lambda = Cholesky::new(j_e * m_inv * j_e.transpose())?.inverse();
        let mut k_e = QMatrix::zeros();
        let mut zeta = [0.0; NQ];
        for i in 0..M {
            k_e[(i, i)] = self.stiffness[i];
            zeta[i] = self.config.damping_ratio[i];
        }
        for k in 0..N_Y {
            k_e[(M + k, M + k)] = self.config.null_space_stiffness[k];
            zeta[M + k] = self.config.null_space_damping_ratio[k];
        }
        let d_e = double_diagonalization_damping_9(&lambda, &k_e, &zeta)?;
        let h_bar = j_e.transpose() * d_e * j_e;
        let s = SMatrix::<f64, NQ, N_V>::from_fn(|r, c| ws.data.s[(r, c)]);
        Some(s.transpose() * h_bar * s)
    }

    /// Locked steering: H = J_eᵀ D_e J_e over the seven v, x_e = (x, η_6).
    fn locked_damping(&self, ws: &WholeBodyTrackingWorkspace) -> Option<VMatrix> {
        let mut j_e = VMatrix::zeros();
        j_e.fixed_view_mut::<M, N_V>(0, 0).copy_from(&ws.jacobian_v);
        j_e[(M, 1 + self.kept_null_joint())] = 1.0;
        let m_inv = Cholesky::new(ws.mass_matrix)?.inverse();
        let lambda = Cholesky::new(j_e * m_inv * j_e.transpose())?.inverse();
        let mut k_e = VMatrix::zeros();
        let mut zeta = [0.0; N_V];
        for i in 0..M {
            k_e[(i, i)] = self.stiffness[i];
            zeta[i] = self.config.damping_ratio[i];
        }
        k_e[(M, M)] = self.config.null_space_stiffness[N_Y - 1];
        zeta[M] = self.config.null_space_damping_ratio[N_Y - 1];
        let d_e = double_diagonalization_damping_7(&lambda, &k_e, &zeta)?;
        Some(j_e.transpose() * d_e * j_e)
    }

    /// The null-space joints (0-based) with their G, of the tracking or the
    /// locked form.
    pub fn null_space_joints(&self, locked: bool) -> impl Iterator<Item = (usize, f64)> + '_ {
        let first = if locked { N_Y - 1 } else { 0 };
        (first..N_Y).map(|i| {
            (
                self.config.null_space_joints[i] - 1,
                self.config.null_space_stiffness[i],
            )
        })
    }

    /// The null-space joint (0-based) kept with the steering locked.
    fn kept_null_joint(&self) -> usize {
        self.config.null_space_joints[N_Y - 1] - 1
    }

    /// Gravity compensation of the arm at the measured configuration, no
    /// platform force.
    fn hold(
        &self,
        ws: &mut WholeBodyTrackingWorkspace,
        state: &TrackingState<'_>,
        fault: WholeBodyFault,
    ) -> TrackingOutcome {
        arm::gravity(&self.model.tree, &mut ws.data.tree, state.q);
        ws.torque = SVector::zeros();
        for k in 0..N_ARM {
            ws.torque[1 + k] = ws.data.tree.gravity[N_PLATFORM + k];
        }
        ws.storage = TrackingStorage::default();
        TrackingOutcome::Hold(fault)
    }
}
