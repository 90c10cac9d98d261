//! Gains of the whole-body tracking controller, §3.3.2–3.3.3. The defaults
//! are the Exp. 3.7 column of Table 3.1; [`WholeBodyTrackingConfig::contact`]
//! is the Exp. 3.8 column.

use super::kinematic_stability::{TaskKinematicGains, DEFAULT_NULL_JOINTS, M, N_Y};
use crate::parameter::InvalidParameter;
use serde::Deserialize;

/// How the end of the trajectory is regulated (§3.3.3). Both lock the
/// steering at its last reference and keep only joint 6 as null-space
/// coordinate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndOfTrajectory {
    /// Keep the kinematic stability condition: J S(φ̄) v_ref = −Ω_x x̃ for
    /// v_ref alone, so V̇_x = −sᵀHs − x̃ᵀK_xΩ_x x̃.
    #[default]
    KinematicCondition,
    /// v_ref = 0: a classical impedance law; LaSalle gives convergence to
    /// {s = v = 0, x̃ = 0}.
    ZeroReference,
}

/// Gains and options of (3.74)–(3.80).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WholeBodyTrackingConfig {
    /// Ω_x of (3.79), 1/s, per task coordinate (x, y, z, ψ, θ, ϕ).
    pub omega_x: [f64; M],
    /// K_trans, N/m.
    pub stiffness_translation: [f64; 3],
    /// K_rot, N m/rad (on the yaw-pitch-roll angles).
    pub stiffness_rotation: [f64; 3],
    /// ζ of the double diagonalisation, per task coordinate.
    pub damping_ratio: [f64; M],
    /// The null-space coordinates q_y while tracking: three arm joints,
    /// 1-based. The last one alone stays in the null space at the end of
    /// the trajectory. Default 1, 4, 6; the thesis' 4, 5, 6 is singular for
    /// an upright arm (see [`DEFAULT_NULL_JOINTS`]).
    pub null_space_joints: [usize; N_Y],
    /// L of (3.80), 1/s, per null-space joint.
    pub null_space_rate: [f64; N_Y],
    /// G of (3.75), N m/rad, per null-space joint.
    pub null_space_stiffness: [f64; N_Y],
    /// ζ of the null-space coordinates in the double diagonalisation. Table
    /// 3.1 gives ζ for the task only; 0.7 like the task.
    pub null_space_damping_ratio: [f64; N_Y],
    /// Below this |ᵇw_xy| of the platform reference the steering is held, m/s.
    pub min_speed: f64,
    /// Regulation after the end of the trajectory.
    pub end_of_trajectory: EndOfTrajectory,
}

impl Default for WholeBodyTrackingConfig {
    fn default() -> Self {
        Self {
            omega_x: [0.7, 0.5, 0.5, 0.1, 0.1, 0.1],
            stiffness_translation: [750.0; 3],
            stiffness_rotation: [75.0; 3],
            damping_ratio: [0.7; M],
            null_space_joints: DEFAULT_NULL_JOINTS.map(|k| k + 1),
            null_space_rate: [0.1; N_Y],
            null_space_stiffness: [50.0; N_Y],
            null_space_damping_ratio: [0.7; N_Y],
            min_speed: 0.005,
            end_of_trajectory: EndOfTrajectory::KinematicCondition,
        }
    }
}

impl WholeBodyTrackingConfig {
    /// The contact gains of Exp. 3.8 (Table 3.1, right column).
    pub fn contact() -> Self {
        Self {
            omega_x: [0.7, 0.5, 0.5, 0.3, 0.1, 0.1],
            stiffness_translation: [525.0; 3],
            stiffness_rotation: [52.5, 17.5, 17.5],
            null_space_stiffness: [3.0; N_Y],
            ..Self::default()
        }
    }

    /// The gains of the kinematic stability condition.
    pub fn kinematic_gains(&self) -> TaskKinematicGains {
        TaskKinematicGains {
            omega_x: self.omega_x,
            null_space: self.null_space_rate,
            // 1-based → 0-based; 0 maps out of range and is refused.
            null_joints: self.null_space_joints.map(|k| k.wrapping_sub(1)),
            min_speed: self.min_speed,
        }
    }

    /// K_x = diag(K_trans, K_rot).
    pub fn stiffness(&self) -> [f64; M] {
        let (t, r) = (self.stiffness_translation, self.stiffness_rotation);
        [t[0], t[1], t[2], r[0], r[1], r[2]]
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        self.kinematic_gains().validate()?;
        let positive: [(&'static str, &[f64]); 5] = [
            ("stiffness_translation", &self.stiffness_translation),
            ("stiffness_rotation", &self.stiffness_rotation),
            ("damping_ratio", &self.damping_ratio),
            ("null_space_stiffness", &self.null_space_stiffness),
            ("null_space_damping_ratio", &self.null_space_damping_ratio),
        ];
        for (key, values) in positive {
            if let Some(x) = values.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
                return Err(InvalidParameter::new(
                    key,
                    format!("must be finite and > 0, got {x}"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_table_3_1_and_are_valid() {
        let c = WholeBodyTrackingConfig::default();
        assert_eq!(c.stiffness(), [750.0, 750.0, 750.0, 75.0, 75.0, 75.0]);
        assert_eq!(c.omega_x, [0.7, 0.5, 0.5, 0.1, 0.1, 0.1]);
        c.validate().unwrap();
        let k = WholeBodyTrackingConfig::contact();
        assert_eq!(k.stiffness(), [525.0, 525.0, 525.0, 52.5, 17.5, 17.5]);
        assert_eq!(k.omega_x[3], 0.3);
        assert_eq!(k.null_space_stiffness, [3.0; 3]);
        k.validate().unwrap();
    }

    #[test]
    fn a_bad_gain_is_named() {
        let mut c = WholeBodyTrackingConfig::default();
        c.null_space_stiffness[1] = -1.0;
        assert_eq!(c.validate().unwrap_err().key, "null_space_stiffness");
        let mut c = WholeBodyTrackingConfig::default();
        c.omega_x[0] = f64::NAN;
        assert_eq!(c.validate().unwrap_err().key, "omega_x");
        for joints in [[0, 4, 6], [1, 4, 7], [4, 4, 6]] {
            let c = WholeBodyTrackingConfig {
                null_space_joints: joints,
                ..WholeBodyTrackingConfig::default()
            };
            assert_eq!(c.validate().unwrap_err().key, "null_space_joints");
        }
    }
}
