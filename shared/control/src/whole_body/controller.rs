//! One step of the whole-body Cartesian impedance controller, §3.2: the
//! reduced WMM dynamics (2.32)–(2.33) at a static steering configuration,
//! the impedance wrench (3.15)–(3.19), the null-space reference (3.30)
//! projected with (3.31), and the QP (3.24)–(3.30) solved exactly by the
//! Goldfarb–Idnani dual active-set method, plus gravity (3.20).
//!
//! Coordinates: q = (x, y, θ, η) ∈ R^{3+6}, v = (ν, η̇) ∈ R^7 with
//! q̇ = S(q, φ) v; the task is x = (p, ψ, θ, ϕ) of the end-effector frame
//! in the world frame, with the analytical Jacobian J = J_a(q) S (2.38).
//! The generalized force on v is τ_v = (τ_ν, τ_m): τ_ν is the platform force
//! along ν (the reduced wrench, `wrench_kind::REDUCED`), τ_m the arm torques.

use super::config::{WholeBodyImpedanceConfig, N_ARM, N_TASK, N_V};
use super::impedance::{
    analytical_jacobian_rate, double_diagonalization_damping, impedance_wrench, pose_error,
    task_coriolis, JointMatrix, TaskJacobian,
};
use super::null_space::{posture_torque, NullSpaceProjection};
use super::outcome::{WholeBodyFault, WholeBodyOutcome};
use super::qp::{costs, formulate, QpCosts, QpTerms, WholeBodyQp};
use crate::mpc::{GoldfarbIdnani, QpOutcome, QpSettings, QpStatus};
use crate::parameter::InvalidParameter;
use etna_model::arm::{self, FrameId, Pose};
use etna_model::platform::constraints::velocity_basis;
use etna_model::task::{analytical_jacobian, pose_coordinates, TaskError};
use etna_model::wmm::{reduced_dynamics, SteeringConfiguration, WmmData, WmmModel, N_PLATFORM};
use etna_model::N_WHEELS;
use nalgebra::{DMatrix, Matrix6, SMatrix, SVector, Vector3, Vector6};

/// The static steering configuration of §3.2 (e.g. φ_i = 0: β = κ = 0, the
/// platform moves along its body x). Its rates should be zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StaticSteering {
    /// (β, κ) of Eq. (2.14).
    pub configuration: SteeringConfiguration,
    /// Wheel steering angles φ_i consistent with (β, κ), rad.
    pub wheel_angles: [f64; N_WHEELS],
}

/// Measured state.
#[derive(Debug, Clone, Copy)]
pub struct WholeBodyState<'a> {
    /// q = (x, y, θ, η), 3 + 6 entries.
    pub q: &'a [f64],
    /// v = (ν, η̇), 7 entries.
    pub v: &'a [f64],
    /// Wheel contact speeds v_w,i, m/s, for the power weight of Q_u (3.28).
    pub wheel_speeds: &'a [f64; N_WHEELS],
}

/// Desired end-effector motion.
#[derive(Debug, Clone, Copy)]
pub struct WholeBodyDesired<'a> {
    /// Desired pose x_des of the end-effector frame in the world frame.
    pub pose: Pose,
    /// ẋ_des = (ṗ, ψ̇, θ̇, ϕ̇) (yaw-pitch-roll rates, not ω).
    pub velocity: Vector6<f64>,
    /// ẍ_des; only used with `feed_forward`.
    pub acceleration: Vector6<f64>,
    /// Null-space posture η_des overriding the configured one.
    pub posture: Option<&'a [f64; N_ARM]>,
}

/// Everything one step needs.
#[derive(Debug, Clone, Copy)]
pub struct WholeBodyInput<'a> {
    pub state: WholeBodyState<'a>,
    pub steering: StaticSteering,
    pub desired: WholeBodyDesired<'a>,
}

/// Result of one step; the vectors are in the workspace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WholeBodyStep {
    pub outcome: WholeBodyOutcome,
    /// The Goldfarb–Idnani result (`None` when no QP was solved).
    pub qp: Option<QpOutcome>,
    /// Some torque or wheel-force limit (3.27) is active at τ*.
    pub limit_active: bool,
    /// √J_R (3.29) and √J_N (3.30) at the commanded τ (Fig. 3.3 d).
    pub sqrt_range_cost: f64,
    pub sqrt_null_space_cost: f64,
}

/// The controller's immutable model: the WMM, the end-effector frame, the
/// gains, weights and limits.
#[derive(Debug, Clone)]
pub struct WholeBodyImpedance {
    model: WmmModel,
    ee: FrameId,
    stiffness: Matrix6<f64>,
    config: WholeBodyImpedanceConfig,
    arm_torque_limit: [f64; N_ARM],
    wheel_force_limit: f64,
    qp_settings: QpSettings,
}

/// Preallocated workspace of [`WholeBodyImpedance::step`] and its outputs.
#[derive(Debug, Clone)]
pub struct WholeBodyWorkspace {
    data: WmmData,
    j_a: DMatrix<f64>,
    j_v: TaskJacobian,
    j_v_dot: TaskJacobian,
    projection: NullSpaceProjection,
    qp: WholeBodyQp,
    solver: GoldfarbIdnani<N_V, N_V>,
    m: JointMatrix,
    lower: [f64; N_V],
    upper: [f64; N_V],
    q_u: SVector<f64, N_V>,
    /// x of the end effector.
    pub pose: Vector6<f64>,
    /// x̃ = x − x_des.
    pub pose_error: Vector6<f64>,
    /// ẋ = J v.
    pub task_velocity: Vector6<f64>,
    /// D of Eq. (3.16).
    pub damping: Matrix6<f64>,
    /// F_imp, Eq. (3.15).
    pub impedance_wrench: Vector6<f64>,
    /// Achieved F = (J^{M+})ᵀ τ, Eq. (3.25).
    pub wrench: Vector6<f64>,
    /// g of the reduced model (3.20), on v.
    pub gravity: SVector<f64, N_V>,
    /// τ of the QP (without gravity), on v.
    pub control_torque: SVector<f64, N_V>,
    /// The commanded generalized force g + τ on v = (ν, η̇).
    pub generalized_force: SVector<f64, N_V>,
    /// τ_R = (I − N) τ, range-space torque.
    pub range_torque: SVector<f64, N_V>,
    /// τ_N = N τ, null-space torque (3.26).
    pub null_space_torque: SVector<f64, N_V>,
    /// τ_N,des of (3.30) (before projection).
    pub null_space_reference: SVector<f64, N_V>,
    /// Which entries of v = (ν, η̇) sit at a limit.
    pub limit_active: [bool; N_V],
    /// Minimum-norm wheel forces f_w = b τ_ν / ‖b‖², N.
    pub wheel_forces: [f64; N_WHEELS],
    /// Body wrench (F_x, F_y, M_z) = Σ τ_ν / ‖Σ‖² realising τ_ν
    /// (`wrench_kind::BODY`; Σ of Eq. 2.14).
    pub body_wrench: Vector3<f64>,
    /// J_u, J_R, J_N at the commanded τ.
    pub costs: QpCosts,
}

impl WholeBodyWorkspace {
    /// Allocates every buffer for `wbc`'s model.
    pub fn new(wbc: &WholeBodyImpedance) -> Self {
        let n = wbc.model.nq();
        Self {
            data: WmmData::new(&wbc.model),
            j_a: DMatrix::zeros(N_TASK, n),
            j_v: TaskJacobian::zeros(),
            j_v_dot: TaskJacobian::zeros(),
            projection: NullSpaceProjection::new(),
            qp: WholeBodyQp::default(),
            solver: GoldfarbIdnani::new(wbc.qp_settings),
            m: JointMatrix::zeros(),
            lower: [0.0; N_V],
            upper: [0.0; N_V],
            q_u: SVector::zeros(),
            pose: Vector6::zeros(),
            pose_error: Vector6::zeros(),
            task_velocity: Vector6::zeros(),
            damping: Matrix6::zeros(),
            impedance_wrench: Vector6::zeros(),
            wrench: Vector6::zeros(),
            gravity: SVector::zeros(),
            control_torque: SVector::zeros(),
            generalized_force: SVector::zeros(),
            range_torque: SVector::zeros(),
            null_space_torque: SVector::zeros(),
            null_space_reference: SVector::zeros(),
            limit_active: [false; N_V],
            wheel_forces: [0.0; N_WHEELS],
            body_wrench: Vector3::zeros(),
            costs: QpCosts::default(),
        }
    }

    /// Commanded arm joint torques τ_m, N m (within the limits).
    pub fn arm_torques(&self) -> [f64; N_ARM] {
        std::array::from_fn(|i| self.generalized_force[1 + i])
    }

    /// Commanded platform force along ν, N (the reduced wrench (τ_ν, 0, 0)).
    pub fn platform_force(&self) -> f64 {
        self.generalized_force[0]
    }

    /// Task Jacobian J = J_a S in v of the last step.
    pub fn jacobian(&self) -> &TaskJacobian {
        &self.j_v
    }

    /// J̇ of the last step (with `feed_forward` only; zero otherwise).
    pub fn jacobian_rate(&self) -> &TaskJacobian {
        &self.j_v_dot
    }

    /// Reduced inertia M(q, φ) of the last step, Eq. (2.33).
    pub fn mass_matrix(&self) -> &JointMatrix {
        &self.m
    }

    /// J^{M+}, Λ and N of the last step.
    pub fn projection(&self) -> &NullSpaceProjection {
        &self.projection
    }

    /// The QP of the last step (3.24)–(3.30).
    pub fn qp(&self) -> &WholeBodyQp {
        &self.qp
    }

    /// The reduced dynamics of the last step.
    pub fn wmm_data(&self) -> &WmmData {
        &self.data
    }
}

impl WholeBodyImpedance {
    /// Builds the controller for `model` (its tree's tip is the end
    /// effector) after validating `config`.
    pub fn new(
        model: WmmModel,
        config: &WholeBodyImpedanceConfig,
    ) -> Result<Self, InvalidParameter> {
        config.validate()?;
        if model.n_arm() != N_ARM {
            return Err(InvalidParameter::new(
                "urdf",
                format!(
                    "the whole-body controller is built for a {N_ARM}-joint arm, the model has {}",
                    model.n_arm()
                ),
            ));
        }
        let efforts: [f64; N_ARM] = std::array::from_fn(|i| model.arm.joints[i].limits.effort);
        let arm_torque_limit = config.arm_torque_limits(&efforts);
        if let Some(i) = arm_torque_limit
            .iter()
            .position(|l| !(l.is_finite() && *l > 0.0))
        {
            return Err(InvalidParameter::new(
                "torque_limit",
                format!(
                    "joint {} has no finite effort limit in the model: give `torque_limit`",
                    i + 1
                ),
            ));
        }
        let p = &model.platform;
        let wheel_force_limit = config
            .wheel_force_limit
            .unwrap_or(p.limits.wheel_torque / p.wheel_radius);
        if !(wheel_force_limit.is_finite() && wheel_force_limit > 0.0) {
            return Err(InvalidParameter::new(
                "wheel_force_limit",
                format!("the platform gives no finite wheel force limit ({wheel_force_limit})"),
            ));
        }
        let ee = model.tree.tip;
        Ok(Self {
            ee,
            stiffness: Matrix6::from_diagonal(&Vector6::from(config.stiffness)),
            config: config.clone(),
            arm_torque_limit,
            wheel_force_limit,
            qp_settings: QpSettings::default(),
            model,
        })
    }

    /// The WMM model.
    pub fn model(&self) -> &WmmModel {
        &self.model
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &WholeBodyImpedanceConfig {
        &self.config
    }

    /// |τ_m,i| limits in use, N m.
    pub fn arm_torque_limits(&self) -> &[f64; N_ARM] {
        &self.arm_torque_limit
    }

    /// |f_w,i| limit in use, N.
    pub fn wheel_force_limit(&self) -> f64 {
        self.wheel_force_limit
    }

    /// One control step; the commands are in `ws` ([`WholeBodyWorkspace::arm_torques`],
    /// [`WholeBodyWorkspace::platform_force`], …). Never allocates; never
    /// outputs NaN.
    pub fn step(&self, ws: &mut WholeBodyWorkspace, input: &WholeBodyInput<'_>) -> WholeBodyStep {
        let (q, v) = (input.state.q, input.state.v);
        assert_eq!(
            q.len(),
            self.model.nq(),
            "q needs {} entries",
            self.model.nq()
        );
        assert_eq!(v.len(), N_V, "v needs {N_V} entries");
        let st = &input.steering;
        let state_finite = q.iter().chain(v).all(|x| x.is_finite())
            && input.state.wheel_speeds.iter().all(|x| x.is_finite())
            && st.wheel_angles.iter().all(|x| x.is_finite())
            && [
                st.configuration.beta,
                st.configuration.kappa,
                st.configuration.beta_dot,
                st.configuration.kappa_dot,
            ]
            .iter()
            .all(|x| x.is_finite());
        if !state_finite {
            return self.zero_torque(ws, WholeBodyFault::NonFiniteState);
        }
        let sigma = velocity_basis(st.configuration.beta, st.configuration.kappa);
        // Reduced dynamics (2.33) and the bounds (3.27) on τ = command − g.
        reduced_dynamics(
            &self.model,
            &mut ws.data,
            q,
            v,
            &st.configuration,
            &st.wheel_angles,
        );
        for r in 0..N_V {
            ws.gravity[r] = ws.data.gravity[r];
            for c in 0..N_V {
                ws.m[(r, c)] = ws.data.mass_matrix[(r, c)];
            }
        }
        let (b_sq, b_max) = (0..N_WHEELS).fold((0.0, 0.0_f64), |(s, m), i| {
            let b = ws.data.input_matrix[(0, i)];
            (s + b * b, m.max(b.abs()))
        });
        let platform_limit = if b_max > 0.0 {
            self.wheel_force_limit * b_sq / b_max
        } else {
            0.0
        };
        for r in 0..N_V {
            let lim = if r == 0 {
                platform_limit
            } else {
                self.arm_torque_limit[r - 1]
            };
            let g = if self.config.limits_include_gravity {
                ws.gravity[r]
            } else {
                0.0
            };
            ws.lower[r] = -lim - g;
            ws.upper[r] = lim - g;
        }
        let d = &input.desired;
        let posture = d.posture.unwrap_or(&self.config.posture);
        let desired_finite = d
            .pose
            .translation
            .iter()
            .chain(d.pose.rotation.iter())
            .chain(d.velocity.iter())
            .chain(d.acceleration.iter())
            .chain(posture.iter())
            .all(|x| x.is_finite());
        if !desired_finite {
            return self.hold(ws, sigma, WholeBodyFault::NonFiniteDesired);
        }
        // Task kinematics: x, J = J_a S, ẋ = J v (and J̇ for the feed-forward).
        let tree = &self.model.tree;
        if self.config.feed_forward {
            arm::frame_jacobian_time_variation(
                tree,
                &mut ws.data.tree,
                q,
                ws.data.qd.as_slice(),
                self.ee,
            );
        } else {
            arm::frame_jacobian(tree, &mut ws.data.tree, q, self.ee);
        }
        ws.pose = pose_coordinates(&arm::frame_placement(tree, &ws.data.tree, self.ee));
        if let Err(e) = analytical_jacobian(&ws.data.tree.jacobian, &ws.pose, &mut ws.j_a) {
            debug_assert_eq!(e, TaskError::EulerSingularity);
            return self.hold(ws, sigma, WholeBodyFault::EulerSingularity);
        }
        let n = self.model.nq();
        for r in 0..N_TASK {
            for c in 0..N_V {
                ws.j_v[(r, c)] = (0..n).map(|k| ws.j_a[(r, k)] * ws.data.s[(k, c)]).sum();
            }
        }
        let v_s = SVector::<f64, N_V>::from_column_slice(v);
        ws.task_velocity = ws.j_v * v_s;
        if ws.projection.compute(&ws.j_v, &ws.m).is_err() {
            return self.hold(ws, sigma, WholeBodyFault::SingularTask);
        }
        // Impedance wrench (3.15) with the damping (3.16).
        let x_des = pose_coordinates(&d.pose);
        ws.pose_error = pose_error(&ws.pose, &x_des);
        let Some(damping) = double_diagonalization_damping(
            &ws.projection.task_inertia,
            &self.stiffness,
            &self.config.damping_ratio,
        ) else {
            return self.hold(ws, sigma, WholeBodyFault::Damping);
        };
        ws.damping = damping;
        let velocity_error = ws.task_velocity - d.velocity;
        ws.impedance_wrench = impedance_wrench(
            &self.stiffness,
            &ws.damping,
            &ws.pose_error,
            &velocity_error,
        );
        if self.config.feed_forward && !self.feed_forward(ws, d) {
            return self.hold(ws, sigma, WholeBodyFault::EulerSingularity);
        }
        // Null-space reference (3.30) and Q_u (3.28).
        ws.null_space_reference = posture_torque(
            &self.config.null_space_stiffness,
            &self.config.null_space_damping,
            &q[N_PLATFORM..],
            &v[1..],
            posture,
        );
        let mut power = 0.0;
        if b_sq > 0.0 {
            for (i, s) in input.state.wheel_speeds.iter().enumerate() {
                let share = ws.data.input_matrix[(0, i)] / b_sq;
                power += s * s * share * share;
            }
        }
        ws.q_u[0] = self.config.wheel_power_weight * power;
        for i in 0..N_ARM {
            ws.q_u[1 + i] = self.config.arm_torque_weight[i];
        }
        let terms = QpTerms {
            pseudo_inverse: &ws.projection.pseudo_inverse,
            projector: &ws.projection.projector,
            wrench: &ws.impedance_wrench,
            null_space_reference: &ws.null_space_reference,
            q_u: &ws.q_u,
            q_r: &self.config.range_weight,
            q_n: &self.config.null_space_weight,
            lower: &ws.lower,
            upper: &ws.upper,
            regularization: self.config.regularization,
        };
        formulate(&terms, &mut ws.qp);
        let outcome = ws.solver.solve(&ws.qp);
        let (result, tau) = if outcome.status == QpStatus::Optimal
            && ws.solver.solution().iter().all(|x| x.is_finite())
        {
            for (a, y) in ws.limit_active.iter_mut().zip(ws.solver.multipliers()) {
                *a = *y != 0.0;
            }
            (
                WholeBodyOutcome::Controlled,
                SVector::<f64, N_V>::from_column_slice(ws.solver.solution()),
            )
        } else {
            // Closed form of the unconstrained optimum, clipped.
            let mut tau = ws.j_v.transpose() * ws.impedance_wrench
                + ws.projection.projector * ws.null_space_reference;
            for r in 0..N_V {
                let c = tau[r].clamp(ws.lower[r], ws.upper[r]);
                ws.limit_active[r] = c != tau[r];
                tau[r] = c;
            }
            (
                WholeBodyOutcome::Clipped(WholeBodyFault::Qp(outcome.status)),
                tau,
            )
        };
        ws.costs = costs(&terms, &tau);
        self.finish(ws, tau, sigma, true);
        WholeBodyStep {
            outcome: result,
            qp: Some(outcome),
            limit_active: ws.limit_active.iter().any(|a| *a),
            sqrt_range_cost: ws.costs.range.sqrt(),
            sqrt_null_space_cost: ws.costs.null_space.sqrt(),
        }
    }

    /// Adds M_c ẍ_des + C_c ẋ_des (3.17)–(3.18) to F_imp; `false` at the
    /// Euler singularity.
    fn feed_forward(&self, ws: &mut WholeBodyWorkspace, d: &WholeBodyDesired<'_>) -> bool {
        const NQ: usize = N_PLATFORM + N_ARM;
        let mut j_a = SMatrix::<f64, N_TASK, NQ>::zeros();
        let mut j_a_dot = SMatrix::<f64, N_TASK, NQ>::zeros();
        for r in 0..N_TASK {
            for c in 0..NQ {
                j_a[(r, c)] = ws.j_a[(r, c)];
                j_a_dot[(r, c)] = ws.data.tree.jacobian_dot[(r, c)];
            }
        }
        // Geometric J̇ has the linear rows of J̇_a already; convert the angular ones.
        if !analytical_jacobian_rate(&j_a, &mut j_a_dot, &ws.pose, &ws.task_velocity) {
            return false;
        }
        // J̇ = J̇_a S + J_a Ṡ.
        for r in 0..N_TASK {
            for c in 0..N_V {
                ws.j_v_dot[(r, c)] = (0..NQ)
                    .map(|k| {
                        j_a_dot[(r, k)] * ws.data.s[(k, c)] + j_a[(r, k)] * ws.data.s_dot[(k, c)]
                    })
                    .sum();
            }
        }
        let mut cor = JointMatrix::zeros();
        for r in 0..N_V {
            for c in 0..N_V {
                cor[(r, c)] = ws.data.coriolis_matrix[(r, c)];
            }
        }
        let p = &ws.projection;
        let c_c = task_coriolis(&p.pseudo_inverse, &cor, &p.task_inertia, &ws.j_v_dot);
        ws.impedance_wrench += p.task_inertia * d.acceleration + c_c * d.velocity;
        true
    }

    /// Gravity compensation only (3.20 with F_imp = 0, τ_N = 0), clipped
    /// (with `limits_include_gravity`; otherwise g itself).
    fn hold(
        &self,
        ws: &mut WholeBodyWorkspace,
        sigma: Vector3<f64>,
        fault: WholeBodyFault,
    ) -> WholeBodyStep {
        let mut tau = SVector::<f64, N_V>::zeros();
        for r in 0..N_V {
            tau[r] = 0.0_f64.clamp(ws.lower[r], ws.upper[r]);
            ws.limit_active[r] = tau[r] != 0.0;
        }
        ws.impedance_wrench = Vector6::zeros();
        ws.null_space_reference = SVector::zeros();
        ws.costs = QpCosts::default();
        self.finish(ws, tau, sigma, false);
        WholeBodyStep {
            outcome: WholeBodyOutcome::Hold(fault),
            qp: None,
            limit_active: ws.limit_active.iter().any(|a| *a),
            sqrt_range_cost: 0.0,
            sqrt_null_space_cost: 0.0,
        }
    }

    fn zero_torque(&self, ws: &mut WholeBodyWorkspace, fault: WholeBodyFault) -> WholeBodyStep {
        ws.gravity = SVector::zeros();
        ws.impedance_wrench = Vector6::zeros();
        ws.null_space_reference = SVector::zeros();
        ws.limit_active = [false; N_V];
        ws.costs = QpCosts::default();
        ws.control_torque = SVector::zeros();
        ws.generalized_force = SVector::zeros();
        ws.range_torque = SVector::zeros();
        ws.null_space_torque = SVector::zeros();
        ws.wrench = Vector6::zeros();
        ws.wheel_forces = [0.0; N_WHEELS];
        ws.body_wrench = Vector3::zeros();
        WholeBodyStep {
            outcome: WholeBodyOutcome::ZeroTorque(fault),
            qp: None,
            limit_active: false,
            sqrt_range_cost: 0.0,
            sqrt_null_space_cost: 0.0,
        }
    }

    /// Commands and, with `split` (the projections of this step exist), the
    /// range/null-space split of the control torque `tau`; without, all of
    /// `tau` counts as range torque and F = 0.
    fn finish(
        &self,
        ws: &mut WholeBodyWorkspace,
        tau: SVector<f64, N_V>,
        sigma: Vector3<f64>,
        split: bool,
    ) {
        ws.control_torque = tau;
        ws.generalized_force = ws.gravity + tau;
        if split {
            ws.null_space_torque = ws.projection.projector * tau;
            ws.range_torque = tau - ws.null_space_torque;
            ws.wrench = ws.projection.pseudo_inverse.transpose() * tau;
        } else {
            ws.null_space_torque = SVector::zeros();
            ws.range_torque = tau;
            ws.wrench = Vector6::zeros();
        }
        let tau_nu = ws.generalized_force[0];
        let b_sq: f64 = (0..N_WHEELS)
            .map(|i| ws.data.input_matrix[(0, i)].powi(2))
            .sum();
        for i in 0..N_WHEELS {
            ws.wheel_forces[i] = if b_sq > 0.0 {
                ws.data.input_matrix[(0, i)] * tau_nu / b_sq
            } else {
                0.0
            };
        }
        // Any body wrench with Σᵀ ᵇτ = τ_ν moves the platform alike (2.33);
        // this is the one of least norm.
        ws.body_wrench = sigma * (tau_nu / sigma.norm_squared());
    }
}
