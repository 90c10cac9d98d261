//! Settings of the IPEM calibration, defaults from §4.1.3.

use serde::{Deserialize, Serialize};

/// How the parameter Jacobian H of each drive is computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JacobianMethod {
    /// Eq. (4.30): one integration pass per drive.
    Analytic,
    /// Eq. (4.31): forward differences with the parameter change `epsilon`,
    /// n_p + 1 integrations per drive.
    Numeric {
        /// The change ε of each parameter.
        epsilon: f64,
    },
}

/// Default ε of the numeric Jacobian (4.31): large against the round-off of
/// poses of tens of metres (~1e-14 m / ε), small against the curvature of g
/// in p (the heading enters through p4…p6 only).
pub const DEFAULT_EPSILON: f64 = 1e-6;

/// Options of [`crate::ipem::calibrate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpemOptions {
    /// Update rate α of Eq. (4.16), in ]0, 1] (§4.1.3: 0.7).
    pub alpha: f64,
    /// Fixed integration step of Eq. (4.23), s (§4.1.3: 0.01 s); the
    /// odometry samples are resampled to it.
    pub step_s: f64,
    /// Iterations of Eq. (4.16) (§4.1.3: 5).
    pub iterations: usize,
    /// Analytic (4.30) or numeric (4.31) parameter Jacobian.
    pub jacobian: JacobianMethod,
    /// A drive whose measured start–end distance is below this fraction of
    /// its odometry path length closes a loop and is refused (footnote 3:
    /// with start = end the scaling of the trajectory is undefined).
    pub min_displacement_ratio: f64,
}

impl Default for IpemOptions {
    fn default() -> Self {
        Self {
            alpha: 0.7,
            step_s: 0.01,
            iterations: 5,
            jacobian: JacobianMethod::Analytic,
            min_displacement_ratio: 0.1,
        }
    }
}

impl IpemOptions {
    /// Refuses values outside their ranges.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(format!("alpha must be in ]0, 1], got {}", self.alpha));
        }
        if !(self.step_s.is_finite() && self.step_s > 0.0) {
            return Err(format!(
                "step_s must be finite and > 0, got {}",
                self.step_s
            ));
        }
        if self.iterations == 0 {
            return Err("iterations must be at least 1".into());
        }
        if let JacobianMethod::Numeric { epsilon } = self.jacobian {
            if !(epsilon.is_finite() && epsilon > 0.0) {
                return Err(format!(
                    "numeric Jacobian epsilon must be finite and > 0, got {epsilon}"
                ));
            }
        }
        if !(self.min_displacement_ratio.is_finite()
            && (0.0..1.0).contains(&self.min_displacement_ratio))
        {
            return Err(format!(
                "min_displacement_ratio must be in [0, 1), got {}",
                self.min_displacement_ratio
            ));
        }
        Ok(())
    }
}
