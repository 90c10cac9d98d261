//! Wheel-force allocation of the platform torque interface (§3.1.1): the
//! wheel propulsion forces f_w that realise a commanded body wrench or
//! reduced wrench within the wheel-force limits.
//!
//! Three forms, all condensed to one box-constrained QP in f_w
//! ([`box_qp`]) and solved exactly by an active-set method warm-started
//! from the previous cycle's saturated wheels:
//! - full, Eq. (3.4)–(3.7) ([`qp`]): acting and passive wrench weighted apart;
//! - simplified, Eq. (3.8)–(3.10) ([`simplified`]): one error weight Q_e;
//! - reduced, Eq. (3.12)–(3.14) ([`reduced`]): the scalar τ^r = Σᵀ B f_w.
//!
//! Q_f is force or power weighting ([`weights`], Exp. 3.1). When the solver
//! fails, the clipped weighted pseudo-inverse solution is used and counted
//! ([`fallback`]); the output is always finite and within the limits.
//!
//! Model/Data split: [`AllocationModel`] is immutable (geometry, limits,
//! weights); [`WheelForceAllocator`] adds the solver's warm-start state.
//! [`WheelForceAllocator::solve`] never allocates (`tests/allocation_heap.rs`).

pub mod box_qp;
pub mod config;
pub mod cost;
pub mod fallback;
pub mod full;
pub mod mode_switch;
pub mod reduced;
pub mod simplified;
pub mod weights;

pub use box_qp::{ActiveBound, BoxQp, BoxQpSolution, BoxQpStatus};
pub use config::{AllocationConfig, BodyForm, ForceWeighting, PassiveTarget, SolverSettings};
pub use cost::QuadraticCost;
pub use mode_switch::{select_mode, BumplessTransfer, DriveMode, ModeSwitching};

use crate::parameter::InvalidParameter;
use etna_model::platform::constraints::{constraint_matrix, velocity_basis};
use etna_model::platform::wrench::wheel_force_matrix;
use etna_model::platform::{PlatformModel, N_WHEELS};
use nalgebra::{Vector3, Vector4};

/// What the wheels should realise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WrenchDemand {
    /// Body wrench ᵇτ_plf,des = (F_x, F_y, M_z), N, N, N m (2.18); allocated
    /// with the configured [`BodyForm`].
    Body([f64; 3]),
    /// Reduced wrench τ^r_des (N) for the steering configuration (β, κ) of
    /// (2.14), rad and 1/m; allocated with the reduced form (3.12)–(3.14).
    Reduced {
        /// τ^r_des, N.
        tau: f64,
        /// Lateral driving angle β, rad.
        beta: f64,
        /// Curvature κ, 1/m.
        kappa: f64,
    },
}

/// Which problem produced an [`AllocationOutput`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AllocationForm {
    /// Eq. (3.4)–(3.7).
    Full,
    /// Eq. (3.8)–(3.10).
    Simplified,
    /// Eq. (3.12)–(3.14).
    Reduced,
}

/// How the forces of an [`AllocationOutput`] were obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AllocationStatus {
    /// The QP solution.
    Optimal,
    /// The solver failed (iteration limit, P not positive definite) or
    /// returned non-finite values: clipped weighted
    /// pseudo-inverse solution (counted in [`WheelForceAllocator::fallback_count`]).
    Fallback,
    /// Non-finite demand, steering or (power weighting) wheel speed: zero
    /// force (counted in [`WheelForceAllocator::invalid_input_count`]).
    InvalidInput,
}

/// One allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllocationOutput {
    /// Wheel forces f_w along each wheel's rolling direction, N; always
    /// finite and within the limits.
    pub force: [f64; N_WHEELS],
    /// Wheel torques τ_w,i = r_w f_w,i, N m (positive drives the wheel
    /// forward along its heading φ_i).
    pub torque: [f64; N_WHEELS],
    /// Realised body wrench B(φ) f_w, (F_x, F_y, M_z).
    pub wrench: [f64; 3],
    /// Error of the form: e = B f_w − τ_des (3.9); for the full form
    /// ẽ∥ + ẽ⊥ of (3.5)–(3.6); for the reduced form (e_r, 0, 0) of (3.13).
    pub error: [f64; 3],
    /// Value of the form's cost (3.4), (3.8) or (3.12) at `force`
    /// (e.g. J_p of Fig. 3.2 d with power weighting).
    pub objective: f64,
    /// Wheel i sits at a force limit (within 1e-6 of the bound).
    pub at_limit: [bool; N_WHEELS],
    /// Form that was solved.
    pub form: AllocationForm,
    /// How the forces were obtained.
    pub status: AllocationStatus,
    /// Working-set changes of the box-QP solve (0 when the previous
    /// cycle's set of saturated wheels was still optimal, and for invalid
    /// input).
    pub iterations: u32,
}

/// Immutable part of the allocation: geometry, force limits and weights.
#[derive(Debug, Clone, PartialEq)]
pub struct AllocationModel {
    platform: PlatformModel,
    config: AllocationConfig,
    force_limit: f64,
}

impl AllocationModel {
    /// Validates `config` against the platform and derives the force limit
    /// f_max = τ_max / r_w (Table 2.2: 25 N m).
    pub fn new(
        platform: &PlatformModel,
        config: &AllocationConfig,
    ) -> Result<Self, InvalidParameter> {
        config.validate(platform.limits.wheel_torque)?;
        let torque = config
            .torque_limit_nm
            .unwrap_or(platform.limits.wheel_torque);
        Ok(Self {
            platform: platform.clone(),
            config: *config,
            force_limit: torque / platform.wheel_radius,
        })
    }

    /// |f_w,i| ≤ this, N.
    pub fn force_limit(&self) -> f64 {
        self.force_limit
    }

    /// The configuration.
    pub fn config(&self) -> &AllocationConfig {
        &self.config
    }

    /// The platform.
    pub fn platform(&self) -> &PlatformModel {
        &self.platform
    }

    /// The condensed cost of the form `demand` selects, for measured steering
    /// `steering` and wheel speeds `wheel_speed`, with the target wrench the
    /// error is measured against (τ_des; τ∥_des + τ⊥_des; or (τ^r, 0, 0)).
    pub fn cost(
        &self,
        demand: &WrenchDemand,
        steering: &[f64; N_WHEELS],
        wheel_speed: &[f64; N_WHEELS],
    ) -> (AllocationForm, QuadraticCost) {
        let c = &self.config;
        let q_f = weights::input_weight(
            c.weighting,
            wheel_speed,
            self.platform.wheel_radius,
            c.power_regularizer,
        );
        let b = wheel_force_matrix(&self.platform, steering);
        match *demand {
            WrenchDemand::Body(tau) => {
                let tau = Vector3::from(tau);
                match c.body_form {
                    BodyForm::Simplified => (
                        AllocationForm::Simplified,
                        simplified::simplified_cost(&b, &tau, &q_f, &Vector3::from(c.q_e)),
                    ),
                    BodyForm::Full => {
                        let n_a =
                            full::acting_projector(&constraint_matrix(&self.platform, steering));
                        let (acting, passive) = full::wrench_targets(&n_a, &tau, c.passive_target);
                        let w = full::FullWeights {
                            q_f,
                            q_parallel: Vector3::from(c.q_parallel),
                            q_perp: Vector3::from(c.q_perp),
                        };
                        (
                            AllocationForm::Full,
                            full::full_cost(&b, &n_a, &acting, &passive, &w),
                        )
                    }
                }
            }
            WrenchDemand::Reduced { tau, beta, kappa } => {
                let g = reduced::reduced_map(&b, beta, kappa);
                (
                    AllocationForm::Reduced,
                    reduced::reduced_cost(&g, tau, &q_f, c.q_e_reduced),
                )
            }
        }
    }

    fn error(
        &self,
        demand: &WrenchDemand,
        steering: &[f64; N_WHEELS],
        wrench: &Vector3<f64>,
    ) -> [f64; 3] {
        match *demand {
            WrenchDemand::Body(tau) => {
                let tau = Vector3::from(tau);
                let target = match self.config.body_form {
                    BodyForm::Simplified => tau,
                    BodyForm::Full => {
                        let n_a =
                            full::acting_projector(&constraint_matrix(&self.platform, steering));
                        let (a, p) = full::wrench_targets(&n_a, &tau, self.config.passive_target);
                        a + p
                    }
                };
                (wrench - target).into()
            }
            WrenchDemand::Reduced { tau, beta, kappa } => {
                [velocity_basis(beta, kappa).dot(wrench) - tau, 0.0, 0.0]
            }
        }
    }
}

/// Wheel-force allocator: the model, the box-QP solver and counters.
#[derive(Debug)]
pub struct WheelForceAllocator {
    model: AllocationModel,
    qp: BoxQp,
    fallbacks: u64,
    invalid_inputs: u64,
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl WheelForceAllocator {
    /// Builds the model and the solver (the only place that allocates).
    pub fn new(
        platform: &PlatformModel,
        config: &AllocationConfig,
    ) -> Result<Self, InvalidParameter> {
        let model = AllocationModel::new(platform, config)?;
        let f = model.force_limit;
        let qp = BoxQp::new([-f; N_WHEELS], [f; N_WHEELS], &config.solver)
            .map_err(|reason| InvalidParameter::new("allocation", reason))?;
        Ok(Self {
            model,
            qp,
            fallbacks: 0,
            invalid_inputs: 0,
        })
    }

    /// The immutable model.
    pub fn model(&self) -> &AllocationModel {
        &self.model
    }

    /// Solves so far that used the fallback.
    pub fn fallback_count(&self) -> u64 {
        self.fallbacks
    }

    /// Solves so far refused for non-finite input.
    pub fn invalid_input_count(&self) -> u64 {
        self.invalid_inputs
    }

    /// Allocates the wheel forces for `demand` at the measured steering
    /// angles `steering` (rad) and wheel speeds `wheel_speed` (ω_w, rad/s;
    /// only read by power weighting). No heap allocation on our side.
    pub fn solve(
        &mut self,
        demand: &WrenchDemand,
        steering: &[f64; N_WHEELS],
        wheel_speed: &[f64; N_WHEELS],
    ) -> AllocationOutput {
        let r = self.model.platform.wheel_radius;
        let demand_finite = match *demand {
            WrenchDemand::Body(t) => all_finite(&t),
            WrenchDemand::Reduced { tau, beta, kappa } => all_finite(&[tau, beta, kappa]),
        };
        let speeds_needed = self.model.config.weighting == ForceWeighting::Power;
        let mut out = AllocationOutput {
            force: [0.0; N_WHEELS],
            torque: [0.0; N_WHEELS],
            wrench: [0.0; 3],
            error: [0.0; 3],
            objective: 0.0,
            at_limit: [false; N_WHEELS],
            form: match (demand, self.model.config.body_form) {
                (WrenchDemand::Reduced { .. }, _) => AllocationForm::Reduced,
                (_, BodyForm::Full) => AllocationForm::Full,
                (_, BodyForm::Simplified) => AllocationForm::Simplified,
            },
            status: AllocationStatus::InvalidInput,
            iterations: 0,
        };
        if !demand_finite || !all_finite(steering) || (speeds_needed && !all_finite(wheel_speed)) {
            self.invalid_inputs += 1;
            return out;
        }
        let (form, cost) = self.model.cost(demand, steering, wheel_speed);
        out.form = form;
        let sol = self.qp.solve(&cost.p, &cost.q);
        out.iterations = sol.iterations;
        let (lower, upper) = (*self.qp.lower(), *self.qp.upper());
        if sol.usable() {
            out.status = AllocationStatus::Optimal;
            out.force = sol.force;
        } else {
            self.fallbacks += 1;
            out.status = AllocationStatus::Fallback;
            out.force = fallback::clipped_minimiser(&cost, &lower, &upper);
        }
        let f = Vector4::from(out.force);
        let b = wheel_force_matrix(&self.model.platform, steering);
        let wrench = b * f;
        out.wrench = wrench.into();
        out.error = self.model.error(demand, steering, &wrench);
        out.objective = cost.value(&f);
        let tol = 1e-6 * self.model.force_limit;
        for i in 0..N_WHEELS {
            out.torque[i] = out.force[i] * r;
            out.at_limit[i] = out.force[i] >= upper[i] - tol || out.force[i] <= lower[i] + tol;
        }
        out
    }
}

#[cfg(test)]
mod tests;
