//! Steering-offset compensation of the elastic spokes (§4.1.3, Fig. 4.5 b):
//! the torsional compliance between the steering actuator and the wheel
//! surface makes the wheel lag the measured steering angle by Δφ_i, a
//! saturated linear spring in the steering torque τ_i.

use crate::N_WHEELS;
use serde::{Deserialize, Serialize};

/// The spring characteristic Δφ(τ) = clamp(τ / k, −Δφ_max, Δφ_max).
///
/// The thesis shows the measured curve (Fig. 4.5 b) but not its numbers; the
/// defaults are placeholders (reference/robot-parameters.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteeringOffsetConfig {
    /// Torsional stiffness k of the spokes, N m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Saturation Δφ_max of the offset, rad.
    pub max_offset_rad: f64,
}

impl Default for SteeringOffsetConfig {
    fn default() -> Self {
        Self {
            stiffness_nm_per_rad: 200.0,
            max_offset_rad: 3f64.to_radians(),
        }
    }
}

impl SteeringOffsetConfig {
    /// Refuses a stiffness or saturation that is not finite and positive.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.stiffness_nm_per_rad.is_finite() && self.stiffness_nm_per_rad > 0.0) {
            return Err(format!(
                "steering offset: stiffness_nm_per_rad must be finite and > 0, got {}",
                self.stiffness_nm_per_rad
            ));
        }
        if !(self.max_offset_rad.is_finite() && self.max_offset_rad >= 0.0) {
            return Err(format!(
                "steering offset: max_offset_rad must be finite and >= 0, got {}",
                self.max_offset_rad
            ));
        }
        Ok(())
    }

    /// Δφ(τ) of Fig. 4.5 b for the steering torque `torque` (N m): the
    /// offset the wheel lags behind the actuator, in the torque's direction.
    pub fn offset(&self, torque: f64) -> f64 {
        (torque / self.stiffness_nm_per_rad).clamp(-self.max_offset_rad, self.max_offset_rad)
    }

    /// The wheels' effective steering angles φ_i − Δφ(τ_i) from the measured
    /// actuator angles and steering torques, for the wheel odometry (2.9).
    pub fn compensate(
        &self,
        measured: &[f64; N_WHEELS],
        torque: &[f64; N_WHEELS],
    ) -> [f64; N_WHEELS] {
        std::array::from_fn(|i| measured[i] - self.offset(torque[i]))
    }
}
