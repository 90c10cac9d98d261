//! Gains of the platform passivity-based tracking controller.

use crate::parameter::{non_negative, positive, InvalidParameter};
use serde::Deserialize;

/// `[controller.passivity]`: gains and limits of (3.35)/(3.83)–(3.85).
/// Defaults are those of Exp. 3.6.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PassivityTrackingConfig {
    /// Ω = diag(Ω_x, Ω_y, Ω_θ) of (3.36), 1/s, applied to the rover-frame
    /// errors (ᵇx̃, ᵇỹ, θ̃) as in (3.83)–(3.85). Default (0.1, 0.1, 0.1).
    pub omega: [f64; 3],
    /// K = diag(K_x, K_y, K_θ) of (3.35), N/m, N/m, N m/rad, acting on the
    /// rover-frame errors. Default (1500, 1500, 150).
    pub stiffness: [f64; 3],
    /// Damping ratio ζ of H = 2ζ √(SᵀKS m), Exp. 3.6. Default 0.5.
    pub damping_ratio: f64,
    /// System mass m used for H, kg. Default 42 (Exp. 3.6).
    pub system_mass: f64,
    /// Below this |ν_ref| the steering reference is held (β, κ undefined at
    /// ν_ref = 0, Eq. 3.84–3.85), m/s. Default 0.005.
    pub min_reference_speed: f64,
    /// |ν_ref| is limited to this, m/s. Default 0.5 (the safety limit of
    /// the LRU2 experiments, §3.3.4).
    pub max_reference_speed: f64,
    /// Nominal wheel–ground force model of τ_wgc (3.33): Coulomb rolling
    /// resistance F_rr along ν, N. Default 0: τ_wgc = 0 as in the thesis'
    /// experiments (§3.3.4).
    pub rolling_resistance: f64,
    /// Viscous part of τ_wgc, N s/m. Default 0.
    pub viscous_resistance: f64,
}

impl Default for PassivityTrackingConfig {
    fn default() -> Self {
        Self {
            omega: [0.1, 0.1, 0.1],
            stiffness: [1500.0, 1500.0, 150.0],
            damping_ratio: 0.5,
            system_mass: 42.0,
            min_reference_speed: 0.005,
            max_reference_speed: 0.5,
            rolling_resistance: 0.0,
            viscous_resistance: 0.0,
        }
    }
}

impl PassivityTrackingConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        for w in self.omega {
            positive("omega", w)?;
        }
        for k in self.stiffness {
            positive("stiffness", k)?;
        }
        positive("damping_ratio", self.damping_ratio)?;
        positive("system_mass", self.system_mass)?;
        positive("min_reference_speed", self.min_reference_speed)?;
        positive("max_reference_speed", self.max_reference_speed)?;
        if self.max_reference_speed <= self.min_reference_speed {
            return Err(InvalidParameter::new(
                "max_reference_speed",
                format!(
                    "must exceed min_reference_speed = {}, got {}",
                    self.min_reference_speed, self.max_reference_speed
                ),
            ));
        }
        non_negative("rolling_resistance", self.rolling_resistance)?;
        non_negative("viscous_resistance", self.viscous_resistance)?;
        Ok(())
    }

    /// Whether the gains are isotropic in the plane (Ω_x = Ω_y, K_x = K_y):
    /// then the rover-frame and world-frame forms of (3.36) and (3.40)
    /// coincide and the Lyapunov argument of Proposition 1 holds exactly.
    pub fn is_isotropic(&self) -> bool {
        self.omega[0] == self.omega[1] && self.stiffness[0] == self.stiffness[1]
    }
}
