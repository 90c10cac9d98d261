//! Cartesian impedance of the platform on the torque interface, the
//! high-level law of Exp. 3.1 and 3.2 (§3.1.2): Eq. (3.15) for x = ξ
//! without the velocity and acceleration feed-forward terms, as in those
//! experiments (footnote 2 of §3.1.2).

use crate::parameter::{non_negative, positive, InvalidParameter};
use crate::trajectory::Reference;
use serde::Deserialize;

/// `[controller.impedance]`: stiffness and damping of the platform
/// impedance. The thesis does not give the gains of Exp. 3.1/3.2; the
/// defaults are placeholders with a damping ratio of 0.7 for the 42 kg LRU.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlatformImpedanceConfig {
    /// K = diag(K_x, K_y, K_θ) on the rover-frame errors, N/m, N/m, N m/rad.
    /// Default (400, 400, 40) (placeholder).
    pub stiffness: [f64; 3],
    /// D = diag(D_x, D_y, D_θ) on the body velocity, N s/m, N s/m, N m s/rad.
    /// Default 2·0.7·√(K m) with m = 42 kg, I_z = 3.24 kg m² (placeholder).
    pub damping: [f64; 3],
    /// Steering configuration (β, κ) held while the impedance acts, rad,
    /// 1/m. Default (0, 0): all wheels straight, so only F_x is acting.
    pub steering: [f64; 2],
}

impl Default for PlatformImpedanceConfig {
    fn default() -> Self {
        let k = [400.0, 400.0, 40.0];
        let d = |k: f64, m: f64| 2.0 * 0.7 * (k * m).sqrt();
        Self {
            stiffness: k,
            damping: [d(k[0], 42.0), d(k[1], 42.0), d(k[2], 3.24)],
            steering: [0.0, 0.0],
        }
    }
}

impl PlatformImpedanceConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        for k in self.stiffness {
            positive("stiffness", k)?;
        }
        for d in self.damping {
            non_negative("damping", d)?;
        }
        if !self.steering.iter().all(|s| s.is_finite()) {
            return Err(InvalidParameter::new("steering", "must be finite"));
        }
        Ok(())
    }
}

/// The impedance law ᵇτ_plf,des = −K ᵇξ̃ − D ᵇv_plf, body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformImpedance {
    config: PlatformImpedanceConfig,
}

impl PlatformImpedance {
    /// From validated gains.
    pub fn new(config: &PlatformImpedanceConfig) -> Result<Self, InvalidParameter> {
        config.validate()?;
        Ok(Self { config: *config })
    }

    /// The gains.
    pub fn config(&self) -> &PlatformImpedanceConfig {
        &self.config
    }

    /// Body wrench (F_x, F_y, M_z) at pose ξ with body velocity ᵇv for the
    /// desired pose of `reference` (its velocities are not fed forward).
    pub fn wrench(
        &self,
        pose: &[f64; 3],
        body_velocity: &[f64; 3],
        reference: &Reference,
    ) -> [f64; 3] {
        let e = crate::nlc::body_frame_error(pose, reference);
        let k = self.config.stiffness;
        let d = self.config.damping;
        [
            -k[0] * e[0] - d[0] * body_velocity[0],
            -k[1] * e[1] - d[1] * body_velocity[1],
            -k[2] * e[2] - d[2] * body_velocity[2],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spring_and_damper_in_the_body_frame() {
        let imp = PlatformImpedance::new(&PlatformImpedanceConfig {
            stiffness: [100.0, 200.0, 10.0],
            damping: [50.0, 60.0, 5.0],
            steering: [0.0, 0.0],
        })
        .unwrap();
        let reference = Reference {
            t: 0.0,
            x: 1.0,
            y: 0.0,
            theta: 0.0,
            v: 0.3,
            omega: 0.0,
        };
        // Rover at (0.9, 0.1) facing +y: world error (−0.1, 0.1) is body (0.1, 0.1).
        let pose = [0.9, 0.1, std::f64::consts::FRAC_PI_2];
        let w = imp.wrench(&pose, &[0.2, 0.0, 0.1], &reference);
        let theta_error = std::f64::consts::FRAC_PI_2;
        assert!((w[0] - (-100.0 * 0.1 - 50.0 * 0.2)).abs() < 1e-12);
        assert!((w[1] - (-200.0 * 0.1)).abs() < 1e-12);
        assert!((w[2] - (-10.0 * theta_error - 5.0 * 0.1)).abs() < 1e-12);
        // At rest on the reference pose: no force, whatever the reference speed.
        let w = imp.wrench(&[1.0, 0.0, 0.0], &[0.0; 3], &reference);
        assert!(w.iter().all(|f| f.abs() < 1e-15));
    }

    #[test]
    fn default_damping_is_0_7_of_critical() {
        let c = PlatformImpedanceConfig::default();
        assert!((c.damping[0] - 1.4 * (400.0f64 * 42.0).sqrt()).abs() < 1e-12);
        assert!(PlatformImpedance::new(&PlatformImpedanceConfig {
            stiffness: [0.0, 1.0, 1.0],
            ..c
        })
        .is_err());
    }
}
