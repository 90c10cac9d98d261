//! A calibration drive: the odometry samples recorded during the drive and
//! the measured start and end poses (§4.1.2: only endpoints are measured).

use etna_model::slip::Attitude;
use serde::{Deserialize, Serialize};

/// One wheel-odometry sample of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct OdometrySample {
    /// Time, s (strictly increasing within a drive).
    pub t: f64,
    /// Measured body twist v̄_plf = (v_x, v_y, ω) of the wheel odometry (Eq. 2.9), m/s, m/s, rad/s.
    pub twist: [f64; 3],
    /// Body roll and pitch against gravity (IMU), for the forces of Eq. (4.2).
    pub attitude: Attitude,
    /// Bogie angle ρ̄ of Eq. (4.3), rad.
    pub rho_bar: f64,
}

impl OdometrySample {
    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.t.is_finite()
            && self.twist.iter().all(|x| x.is_finite())
            && self.attitude.roll.is_finite()
            && self.attitude.pitch.is_finite()
            && self.rho_bar.is_finite()
    }
}

/// One calibration trajectory of the campaign (Fig. 4.2 b–t).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationDrive {
    /// Name of the drive (e.g. "b"), for messages and tables.
    pub name: String,
    /// Where the drive comes from (e.g. "campaign/endpoints.csv:3" or a
    /// recording path), for messages; may be empty.
    pub source: String,
    /// The wheel-odometry samples, time-ordered.
    pub samples: Vec<OdometrySample>,
    /// Measured start pose ξ(t₀) = (x, y, θ) in the fixed 2D frame, m, m, rad.
    pub start: [f64; 3],
    /// Measured end pose ξ_msr (Eq. 4.11), m, m, rad.
    pub end: [f64; 3],
    /// Standard deviation of the endpoint measurement (x, y, θ), m, m, rad.
    pub endpoint_std: [f64; 3],
    /// Weight of the drive in W of Eq. (4.17) (1 = nominal; the thesis weights
    /// o) and s) with 0.5).
    pub weight: f64,
}

impl CalibrationDrive {
    /// "drive `name` (source)" for messages.
    pub fn label(&self) -> String {
        if self.source.is_empty() {
            format!("drive `{}`", self.name)
        } else {
            format!("drive `{}` ({})", self.name, self.source)
        }
    }

    /// Path length of the wheel odometry, ∫‖(v̄_x, v̄_y)‖ dt (trapezoidal
    /// over the samples), m.
    pub fn odometry_path_length(&self) -> f64 {
        odometry_path_length(&self.samples)
    }

    /// Straight-line distance between the measured start and end, m.
    pub fn measured_displacement(&self) -> f64 {
        (self.end[0] - self.start[0]).hypot(self.end[1] - self.start[1])
    }
}

/// ∫‖(v̄_x, v̄_y)‖ dt over `samples` (trapezoidal), m.
pub fn odometry_path_length(samples: &[OdometrySample]) -> f64 {
    samples
        .windows(2)
        .map(|w| {
            let speed = |s: &OdometrySample| s.twist[0].hypot(s.twist[1]);
            0.5 * (speed(&w[0]) + speed(&w[1])) * (w[1].t - w[0].t)
        })
        .sum()
}

/// Refuses samples the integration cannot use: fewer than two, a non-finite
/// field, or time not strictly increasing. The message names the sample.
pub fn validate_samples(samples: &[OdometrySample]) -> Result<(), String> {
    if samples.len() < 2 {
        return Err(format!(
            "has {} odometry sample(s); at least 2 are needed",
            samples.len()
        ));
    }
    for (i, s) in samples.iter().enumerate() {
        if !s.is_finite() {
            return Err(format!(
                "odometry sample {i} (t = {}) is not finite: {s:?}",
                s.t
            ));
        }
        if i > 0 && s.t <= samples[i - 1].t {
            return Err(format!(
                "odometry sample {i}: time {} s does not increase (previous {} s)",
                s.t,
                samples[i - 1].t
            ));
        }
    }
    Ok(())
}
