//! Configuration of the wheel-force allocation (§3.1.1), thesis values as
//! defaults. Read from the `[wheels.allocation]` table of a scenario.

use crate::parameter::{non_negative, positive, InvalidParameter};
use serde::Deserialize;

/// Choice of the input weighting Q_f of (3.4), (3.8) and (3.12), Exp. 3.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ForceWeighting {
    /// Q_f^f = I: minimise the wheel forces.
    Force,
    /// Q_f^v = diag(v_w,i²) + ε I from the measured wheel speeds: minimise
    /// the power-based norm ½ f_wᵀ Q_f^v f_w (Exp. 3.1). Default: it is the
    /// weighting the thesis' Exp. 3.2 and its conclusion (§3.1.2) use.
    #[default]
    Power,
}

/// Which optimisation problem allocates a body wrench (F_x, F_y, M_z).
/// A reduced wrench τ^r always uses the reduced form (3.12)–(3.14).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum BodyForm {
    /// Acting and passive wrench weighted separately, Eq. (3.4)–(3.7).
    Full,
    /// One weight on the total wrench error, Eq. (3.8)–(3.10) (Remark 3).
    /// Default: the form used in the thesis' experiments 3.1 and 3.2.
    #[default]
    Simplified,
}

/// Desired passive wrench τ⊥_plf,des of the full form (3.6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PassiveTarget {
    /// τ⊥_des = 0: internal tension is minimised (§3.1.1). Default.
    #[default]
    Zero,
    /// τ⊥_des = (I − N_A) τ_des: the passive part of the command is realised too.
    Projected,
}

/// Settings of the active-set box-QP solver ([`super::BoxQp`]).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSettings {
    /// Working-set changes (a bound added or released) allowed per solve;
    /// beyond it the fallback is used. Default 81 = 3⁴, the number of
    /// working sets of four bounded wheels (the method reaches the
    /// minimiser of each at most once). Random, unrelated problems need at
    /// most 11 (perf `allocation_bench`); from the previous 1 kHz cycle's
    /// set almost always 0.
    pub max_iter: u32,
    /// Relative round-off margin of the multiplier sign test: an active
    /// bound is kept while its multiplier λ_i ≥ −tolerance · (|q_i| +
    /// Σ_j |P_ij f_j|). Default 1e-9: far above the 1e-16 of one gradient
    /// component, so a degenerate bound (λ_i = 0) is not released on
    /// noise, and far below any multiplier that moves a wheel.
    pub tolerance: f64,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            max_iter: 81,
            tolerance: 1e-9,
        }
    }
}

/// `[wheels.allocation]`: weights, limits and solver of the allocation QP.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AllocationConfig {
    /// Problem for body wrenches (default `simplified`, as in Exp. 3.1–3.2).
    pub body_form: BodyForm,
    /// Q_f: `force` (I) or `power` (diag(v_w,i²) + ε I). Default `power`.
    pub weighting: ForceWeighting,
    /// ε of the power weighting, m²/s²: keeps Q_f^v positive definite when
    /// wheels stand still. Default 1e-4 m²/s² = (1 cm/s)², small against the
    /// 0.05–0.3 m/s wheel speeds of the thesis experiments.
    pub power_regularizer: f64,
    /// diag(Q_e) of the simplified form (3.8), for (F_x, F_y, M_z). Default
    /// 1 (m²/s² with power weighting): the value Exp. 3.2 recommends
    /// (small force error, markedly lower power than Q_e = 1000).
    pub q_e: [f64; 3],
    /// diag(Q_∥) of the full form (3.4). Default 1, as Q_e.
    pub q_parallel: [f64; 3],
    /// diag(Q_⊥) of the full form (3.4). Default 1, as Q_e.
    pub q_perp: [f64; 3],
    /// τ⊥_des of the full form (3.6). Default `zero`.
    pub passive_target: PassiveTarget,
    /// Q_e^r of the reduced form (3.12), scalar since r = 2. Default 1.
    pub q_e_reduced: f64,
    /// Wheel torque limit used for the force bounds (3.7), N m; the force
    /// bound is this over the wheel radius. `None` (default): the
    /// platform's peak torque, ±25 N m (Table 2.2). May only be lower.
    pub torque_limit_nm: Option<f64>,
    /// Solver settings.
    pub solver: SolverSettings,
}

impl Default for AllocationConfig {
    fn default() -> Self {
        Self {
            body_form: BodyForm::default(),
            weighting: ForceWeighting::default(),
            power_regularizer: 1e-4,
            q_e: [1.0; 3],
            q_parallel: [1.0; 3],
            q_perp: [1.0; 3],
            passive_target: PassiveTarget::default(),
            q_e_reduced: 1.0,
            torque_limit_nm: None,
            solver: SolverSettings::default(),
        }
    }
}

impl AllocationConfig {
    /// Checks every value (`platform_torque_limit`: the platform's peak
    /// wheel torque, N m); the error names the key.
    pub fn validate(&self, platform_torque_limit: f64) -> Result<(), InvalidParameter> {
        non_negative("power_regularizer", self.power_regularizer)?;
        if self.weighting == ForceWeighting::Power && self.power_regularizer == 0.0 {
            // Wheels at rest would make Q_f^v = 0 and the problem only
            // semidefinite: the allocation would be undetermined.
            return Err(InvalidParameter::new(
                "power_regularizer",
                "must be > 0 with `weighting = \"power\"` (Q_f^v is singular for wheels at rest)",
            ));
        }
        for (key, diag) in [
            ("q_e", &self.q_e),
            ("q_parallel", &self.q_parallel),
            ("q_perp", &self.q_perp),
        ] {
            for &v in diag {
                non_negative(key, v)?;
            }
        }
        non_negative("q_e_reduced", self.q_e_reduced)?;
        if let Some(t) = self.torque_limit_nm {
            positive("torque_limit_nm", t)?;
            if t > platform_torque_limit {
                return Err(InvalidParameter::new(
                    "torque_limit_nm",
                    format!("{t} N m exceeds the platform's peak wheel torque {platform_torque_limit} N m (Table 2.2)"),
                ));
            }
        }
        if self.solver.max_iter == 0 {
            return Err(InvalidParameter::new("max_iter", "must be ≥ 1"));
        }
        positive("tolerance", self.solver.tolerance)?;
        Ok(())
    }
}
