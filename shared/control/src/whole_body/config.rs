//! Configuration of the whole-body Cartesian impedance controller with QP
//! redundancy resolution, §3.2 (Eq. 3.15–3.31).
//!
//! Defaults are the gains of Experiments 3.3–3.5: Cartesian stiffness
//! 450 N/m (translation) and 12.5 N m/rad (rotation), all damping ratios 0.5,
//! no feed-forward (the footnote of §3.1.2: the experiments run (3.15)
//! without it), Q_u = diag(v_w,1², …, v_w,4², 0, …, 0) (wheel power, zero on
//! the arm), Q_R = I, Q_N = diag(0, 1, …, 1), a null-space joint impedance of
//! 20 N m/rad without damping. Torque limits default to the model's joint
//! efforts (the URDF carries Table 2.2's peak torques (29, 55, 29, 15.7,
//! 15.7, 15.7) N m) and the wheel force limit to the peak wheel torque over
//! the wheel radius; Exp. 3.5 lowers joint 2 with
//!
//! ```toml
//! [[torque_limit_override]]
//! joint = 2        # 1-based, as in the thesis
//! limit = 5.0      # N m
//! ```

use crate::parameter::{non_negative, positive, InvalidParameter};
use serde::Deserialize;

/// Number of arm joints the controller is built for (the Jaco2).
pub const N_ARM: usize = 6;
/// Dimension of v = (ν, η̇), Eq. (2.32).
pub const N_V: usize = 1 + N_ARM;
/// Dimension of the Cartesian task x = (p, ψ, θ, ϕ).
pub const N_TASK: usize = 6;

/// One joint's torque limit replacing the default (Exp. 3.5).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueLimitOverride {
    /// Arm joint, 1-based as in the thesis (Exp. 3.5 lowers joint 2, "the
    /// elbow joint").
    pub joint: usize,
    /// |τ| ≤ this, N m.
    pub limit: f64,
}

/// Gains, weights and limits of [`super::WholeBodyImpedance`].
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WholeBodyImpedanceConfig {
    /// Diagonal of K_x, Eq. (3.15): N/m for (x, y, z), N m/rad for
    /// (yaw, pitch, roll).
    pub stiffness: [f64; N_TASK],
    /// Damping ratios ζ of the double diagonalisation, Eq. (3.16).
    pub damping_ratio: [f64; N_TASK],
    /// Adds M_c ẍ_des + C_c ẋ_des of Eq. (3.15) with (3.17)–(3.18).
    pub feed_forward: bool,
    /// Scale of the wheel-power part of Q_u (3.28): the platform entry is
    /// this × Σ_i v_w,i² (b_i / ‖b‖²)², the power norm ½ Σ v_w,i² f_w,i²
    /// of the minimum-norm wheel forces f_w = b τ_ν / ‖b‖² (Exp. 3.1).
    pub wheel_power_weight: f64,
    /// Arm entries of Q_u (3.28), 1/(N m)²-consistent.
    pub arm_torque_weight: [f64; N_ARM],
    /// Diagonal of Q_R, Eq. (3.29).
    pub range_weight: [f64; N_TASK],
    /// Diagonal of Q_N over v = (ν, η̇), Eq. (3.30).
    pub null_space_weight: [f64; N_V],
    /// Null-space joint impedance stiffness, N m/rad (τ_N,des of 3.30).
    pub null_space_stiffness: [f64; N_ARM],
    /// Null-space joint damping, N m s/rad (0 in the experiments: the
    /// Jaco2's intrinsic joint damping is large).
    pub null_space_damping: [f64; N_ARM],
    /// Desired joint angles of the null-space task, rad (default: the Jaco2
    /// "Home" pose of config/sim/kinematic.toml). A step may override it.
    pub posture: [f64; N_ARM],
    /// |τ_i| ≤ this, N m, Eq. (3.27). `None`: the model's joint efforts.
    pub torque_limit: Option<[f64; N_ARM]>,
    /// Single joints with a lower (or higher) limit than `torque_limit`.
    pub torque_limit_override: Vec<TorqueLimitOverride>,
    /// `true`: the limits (3.27) bound the actuator command g + τ (they are
    /// the actuators' peak torques). `false`: they bound τ = τ_R + τ_N
    /// alone and the gravity compensation (3.20) comes on top, which is how
    /// Fig. 3.5 b) plots Exp. 3.5 (the Jaco2 holding its own weight would
    /// need more than 5 N m at joint 2 in many poses).
    pub limits_include_gravity: bool,
    /// |f_w,i| ≤ this, N, per wheel. `None`: the platform's peak wheel torque
    /// over its wheel radius.
    pub wheel_force_limit: Option<f64>,
    /// Relative Tikhonov term ε added to the QP Hessian (ε · max diag H · I):
    /// with Q_u = 0 on the arm and Q_N,νν = 0 the Hessian is only
    /// generically positive definite. On the LRU2 the null space of the
    /// task is mostly the platform direction ν, which Q_N,νν = 0 leaves
    /// unweighted: the Hessian's smallest eigenvalue is then ~10⁻⁷ of its
    /// largest, so ε must stay well below that (it biases τ* by ~ε/10⁻⁷).
    pub regularization: f64,
}

impl Default for WholeBodyImpedanceConfig {
    fn default() -> Self {
        Self {
            stiffness: [450.0, 450.0, 450.0, 12.5, 12.5, 12.5],
            damping_ratio: [0.5; N_TASK],
            feed_forward: false,
            wheel_power_weight: 1.0,
            arm_torque_weight: [0.0; N_ARM],
            range_weight: [1.0; N_TASK],
            null_space_weight: [0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
            null_space_stiffness: [20.0; N_ARM],
            null_space_damping: [0.0; N_ARM],
            posture: [4.8046852, 2.92482, 1.002, 4.2031852, 1.4458, 1.3233],
            torque_limit: None,
            torque_limit_override: Vec::new(),
            limits_include_gravity: true,
            wheel_force_limit: None,
            regularization: 1e-12,
        }
    }
}

fn each(
    key: &'static str,
    v: &[f64],
    check: fn(&'static str, f64) -> Result<(), InvalidParameter>,
) -> Result<(), InvalidParameter> {
    v.iter().try_for_each(|&x| check(key, x))
}

impl WholeBodyImpedanceConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        each("stiffness", &self.stiffness, positive)?;
        each("damping_ratio", &self.damping_ratio, non_negative)?;
        non_negative("wheel_power_weight", self.wheel_power_weight)?;
        each("arm_torque_weight", &self.arm_torque_weight, non_negative)?;
        each("range_weight", &self.range_weight, positive)?;
        each("null_space_weight", &self.null_space_weight, non_negative)?;
        each(
            "null_space_stiffness",
            &self.null_space_stiffness,
            non_negative,
        )?;
        each("null_space_damping", &self.null_space_damping, non_negative)?;
        if let Some(i) = self.posture.iter().position(|p| !p.is_finite()) {
            return Err(InvalidParameter::new(
                "posture",
                format!("joint {} is not finite: {}", i + 1, self.posture[i]),
            ));
        }
        if let Some(lim) = &self.torque_limit {
            each("torque_limit", lim, positive)?;
        }
        for o in &self.torque_limit_override {
            if !(1..=N_ARM).contains(&o.joint) {
                return Err(InvalidParameter::new(
                    "joint",
                    format!(
                        "torque_limit_override names joint {}, the arm has joints 1..={N_ARM}",
                        o.joint
                    ),
                ));
            }
            positive("limit", o.limit)?;
        }
        if let Some(f) = self.wheel_force_limit {
            positive("wheel_force_limit", f)?;
        }
        if !(self.regularization.is_finite() && (0.0..1e-3).contains(&self.regularization)) {
            return Err(InvalidParameter::new(
                "regularization",
                format!(
                    "must be finite and in [0, 1e-3), got {}",
                    self.regularization
                ),
            ));
        }
        Ok(())
    }

    /// The arm torque limits: `torque_limit` (or `efforts`, the model's)
    /// with the overrides applied.
    pub fn arm_torque_limits(&self, efforts: &[f64; N_ARM]) -> [f64; N_ARM] {
        let mut lim = self.torque_limit.unwrap_or(*efforts);
        for o in &self.torque_limit_override {
            lim[o.joint - 1] = o.limit;
        }
        lim
    }
}
