//! Compensation of the nominal drive-train friction of the wheel drives in
//! torque mode: the torque interface commands the torque the wheel should
//! exert on the ground plus what the gear loses on the way, so that the
//! residual errors of the platform controllers come from wheel–ground
//! interaction (as in Exp. 3.6, §3.3.4) and not from the drives.

use crate::parameter::{non_negative, positive, InvalidParameter};
use serde::Deserialize;

/// `[wheels.drive_friction]`: nominal friction of a propulsion drive at the
/// wheel. Default: no compensation.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveFrictionConfig {
    /// Coulomb friction τ_c, N m. Default 0 (off).
    pub coulomb_nm: f64,
    /// Viscous friction b, N m s/rad. Default 0.
    pub viscous_nm_s: f64,
    /// Speed of the tanh smoothing of the Coulomb part through standstill,
    /// rad/s. Default 0.05: a noisy speed near zero does not chatter.
    pub smoothing_rad_s: f64,
}

impl Default for DriveFrictionConfig {
    fn default() -> Self {
        Self {
            coulomb_nm: 0.0,
            viscous_nm_s: 0.0,
            smoothing_rad_s: 0.05,
        }
    }
}

impl DriveFrictionConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        non_negative("coulomb_nm", self.coulomb_nm)?;
        non_negative("viscous_nm_s", self.viscous_nm_s)?;
        positive("smoothing_rad_s", self.smoothing_rad_s)?;
        Ok(())
    }

    /// Friction torque to add to a wheel torque at measured wheel speed ω:
    /// τ_c tanh(ω/ω_ε) + b ω, N m (along the motion). Zero for a non-finite ω.
    pub fn compensation(&self, wheel_speed: f64) -> f64 {
        if !wheel_speed.is_finite() {
            return 0.0;
        }
        self.coulomb_nm * (wheel_speed / self.smoothing_rad_s).tanh()
            + self.viscous_nm_s * wheel_speed
    }

    /// Adds the compensation to `torque` per wheel and clips to ±`limit`.
    pub fn apply(&self, torque: &mut [f64; 4], wheel_speed: &[f64; 4], limit: f64) {
        for (t, w) in torque.iter_mut().zip(wheel_speed) {
            *t = (*t + self.compensation(*w)).clamp(-limit, limit);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compensates_along_the_motion_and_respects_the_limit() {
        let c = DriveFrictionConfig {
            coulomb_nm: 0.4,
            viscous_nm_s: 0.05,
            smoothing_rad_s: 0.05,
        };
        assert!((c.compensation(2.0) - (0.4 * 40f64.tanh() + 0.1)).abs() < 1e-12);
        assert!((c.compensation(-2.0) + c.compensation(2.0)).abs() < 1e-12);
        assert_eq!(c.compensation(0.0), 0.0);
        assert_eq!(c.compensation(f64::NAN), 0.0);
        let mut t = [1.0, 24.9, -1.0, 0.0];
        c.apply(&mut t, &[1.0, 1.0, -1.0, 0.0], 25.0);
        assert!(t[0] > 1.4 && t[1] == 25.0 && t[2] < -1.4 && t[3] == 0.0);
        assert_eq!(DriveFrictionConfig::default().compensation(3.0), 0.0);
        assert!(DriveFrictionConfig {
            smoothing_rad_s: 0.0,
            ..c
        }
        .validate()
        .is_err());
    }
}
