//! Trajectory tracking errors and their RMSEs.
//!
//! Errors are ξ̃ = ξ − ξ_des (world frame) and, rotated into the body frame by
//! the robot's heading θ, ᵇξ̃ of Eq. (4.34):
//! ᵇx̃ = cos θ·x̃ + sin θ·ỹ, ᵇỹ = −sin θ·x̃ + cos θ·ỹ, θ̃ = θ − θ_des wrapped to (−π, π].

use etna_model::angle::wrap_angle;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::Path;

/// Tracking error of one ground-truth sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingError {
    /// Time, s.
    pub t: f64,
    /// World-frame error x̃, m.
    pub world_x: f64,
    /// World-frame error ỹ, m.
    pub world_y: f64,
    /// Body-frame (along-track) error ᵇx̃, Eq. (4.34), m.
    pub body_x: f64,
    /// Body-frame (cross-track) error ᵇỹ, Eq. (4.34), m.
    pub body_y: f64,
    /// Heading error θ̃, rad, in (−π, π].
    pub theta: f64,
}

impl TrackingError {
    /// Translational error √(x̃² + ỹ²), m.
    pub fn translation(&self) -> f64 {
        self.world_x.hypot(self.world_y)
    }
}

/// Tracking error ᵇξ̃ of pose `actual` = (x, y, θ) w.r.t. `desired`, Eq. (4.34).
pub fn tracking_error(t: f64, actual: (f64, f64, f64), desired: (f64, f64, f64)) -> TrackingError {
    let (x, y, theta) = actual;
    let (xd, yd, thetad) = desired;
    let (ex, ey) = (x - xd, y - yd);
    let (s, c) = theta.sin_cos();
    TrackingError {
        t,
        world_x: ex,
        world_y: ey,
        body_x: c * ex + s * ey,
        body_y: -s * ex + c * ey,
        theta: wrap_angle(theta - thetad),
    }
}

/// Errors of every ground-truth sample `(t, x, y, θ)` taken at least
/// `settling_time_s` after the first one and for which `reference(t)` is defined.
pub fn tracking_errors(
    ground_truth: &[(f64, f64, f64, f64)],
    reference: impl Fn(f64) -> Option<(f64, f64, f64)>,
    settling_time_s: f64,
) -> Vec<TrackingError> {
    let Some(&(t0, ..)) = ground_truth.first() else {
        return Vec::new();
    };
    ground_truth
        .iter()
        .filter(|&&(t, ..)| t - t0 >= settling_time_s)
        .filter_map(|&(t, x, y, theta)| {
            reference(t).map(|desired| tracking_error(t, (x, y, theta), desired))
        })
        .collect()
}

/// The reference time τ(t) of a run, from the `(t, τ)` pairs of its tracking
/// samples (`reference_time` of `etna/obc/tracking`): with pre-steering or
/// reference time scaling the controller tracks ξ_des(τ), not ξ_des(t), and
/// is evaluated against what it tracked. Linear between samples; outside
/// them τ runs at rate 1 (never below 0); without samples τ = t.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ReferenceTimes {
    samples: Vec<(f64, f64)>,
}

impl ReferenceTimes {
    /// From `(t, τ)` pairs in any order.
    pub fn new(mut samples: Vec<(f64, f64)>) -> Self {
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self { samples }
    }

    /// τ at time `t`, s.
    pub fn at(&self, t: f64) -> f64 {
        let (Some(&(t0, tau0)), Some(&(t1, tau1))) = (self.samples.first(), self.samples.last())
        else {
            return t;
        };
        if t <= t0 {
            return (tau0 - (t0 - t)).max(0.0);
        }
        if t >= t1 {
            return tau1 + (t - t1);
        }
        let k = self.samples.partition_point(|s| s.0 <= t);
        let ((ta, a), (tb, b)) = (self.samples[k - 1], self.samples[k]);
        a + (b - a) * (t - ta) / (tb - ta)
    }
}

/// RMSEs of a tracking run. Fields are declared in alphabetical order so that
/// serde output has sorted keys too; [`TrackingMetrics::to_json`] is the
/// byte-stable form for `metrics.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackingMetrics {
    /// Translational error of the last sample, m (is the goal reached?).
    pub final_translation_error_m: f64,
    /// Largest |x̃| in the world frame, m (Exp. 3.6 reports x and y errors).
    pub max_abs_world_x_m: f64,
    /// Largest |ỹ| in the world frame, m.
    pub max_abs_world_y_m: f64,
    /// Largest translational error √(x̃² + ỹ²), m.
    pub max_translation_error_m: f64,
    /// RMSE of the body-frame along-track error ᵇx̃, Eq. (4.34), m.
    pub rmse_body_x_m: f64,
    /// RMSE of the body-frame cross-track error ᵇỹ, Eq. (4.34), m.
    pub rmse_body_y_m: f64,
    /// RMSE of the heading error θ̃, rad.
    pub rmse_theta_rad: f64,
    /// Translational RMSE √(mean(x̃² + ỹ²)), m.
    pub rmse_translation_m: f64,
    /// RMSE of the world-frame error x̃, m.
    pub rmse_world_x_m: f64,
    /// RMSE of the world-frame error ỹ, m.
    pub rmse_world_y_m: f64,
    /// Number of samples the RMSEs are taken over.
    pub samples: u64,
    /// Samples skipped during settling, s.
    pub settling_time_s: f64,
}

/// Digits after the decimal point in [`TrackingMetrics::to_json`] (1 nm, 1 nrad).
const JSON_DECIMALS: usize = 9;

impl TrackingMetrics {
    /// RMSEs over `errors`; all zero (and `samples` 0) if there are none.
    pub fn from_errors(errors: &[TrackingError], settling_time_s: f64) -> Self {
        let n = errors.len();
        let rms = |f: &dyn Fn(&TrackingError) -> f64| {
            if n == 0 {
                0.0
            } else {
                (errors.iter().map(|e| f(e).powi(2)).sum::<f64>() / n as f64).sqrt()
            }
        };
        Self {
            final_translation_error_m: errors.last().map_or(0.0, TrackingError::translation),
            max_abs_world_x_m: errors.iter().map(|e| e.world_x.abs()).fold(0.0, f64::max),
            max_abs_world_y_m: errors.iter().map(|e| e.world_y.abs()).fold(0.0, f64::max),
            max_translation_error_m: errors
                .iter()
                .map(TrackingError::translation)
                .fold(0.0, f64::max),
            rmse_body_x_m: rms(&|e| e.body_x),
            rmse_body_y_m: rms(&|e| e.body_y),
            rmse_theta_rad: rms(&|e| e.theta),
            rmse_translation_m: rms(&TrackingError::translation),
            rmse_world_x_m: rms(&|e| e.world_x),
            rmse_world_y_m: rms(&|e| e.world_y),
            samples: n as u64,
            settling_time_s,
        }
    }

    /// Metrics of ground-truth poses `(t, x, y, θ)` against `reference`, see
    /// [`tracking_errors`].
    pub fn compute(
        ground_truth: &[(f64, f64, f64, f64)],
        reference: impl Fn(f64) -> Option<(f64, f64, f64)>,
        settling_time_s: f64,
    ) -> Self {
        Self::from_errors(
            &tracking_errors(ground_truth, reference, settling_time_s),
            settling_time_s,
        )
    }

    /// Pretty JSON with sorted keys and every float printed with a fixed
    /// number of decimals, so that identical runs give identical bytes.
    /// Non-finite values are written as `null`.
    pub fn to_json(&self) -> String {
        let float = |v: f64| {
            if v.is_finite() {
                // `+ 0.0` turns −0.0 into 0.0 so that zero always prints alike.
                format!("{:.*}", JSON_DECIMALS, v + 0.0)
            } else {
                "null".into()
            }
        };
        let fields = [
            (
                "final_translation_error_m",
                float(self.final_translation_error_m),
            ),
            ("max_abs_world_x_m", float(self.max_abs_world_x_m)),
            ("max_abs_world_y_m", float(self.max_abs_world_y_m)),
            (
                "max_translation_error_m",
                float(self.max_translation_error_m),
            ),
            ("rmse_body_x_m", float(self.rmse_body_x_m)),
            ("rmse_body_y_m", float(self.rmse_body_y_m)),
            ("rmse_theta_rad", float(self.rmse_theta_rad)),
            ("rmse_translation_m", float(self.rmse_translation_m)),
            ("rmse_world_x_m", float(self.rmse_world_x_m)),
            ("rmse_world_y_m", float(self.rmse_world_y_m)),
            ("samples", self.samples.to_string()),
            ("settling_time_s", float(self.settling_time_s)),
        ];
        debug_assert!(fields.windows(2).all(|w| w[0].0 < w[1].0), "keys sorted");
        let mut out = String::from("{\n");
        for (i, (key, value)) in fields.iter().enumerate() {
            let comma = if i + 1 < fields.len() { "," } else { "" };
            let _ = writeln!(out, "  \"{key}\": {value}{comma}");
        }
        out.push_str("}\n");
        out
    }

    /// Writes [`Self::to_json`] to `path`.
    pub fn write_json(&self, path: impl AsRef<Path>) -> std::io::Result<()> {
        std::fs::write(path, self.to_json())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const R: f64 = 3.0;
    const OMEGA: f64 = 0.25;
    const DT: f64 = 0.01;

    /// Circle of radius R at angular rate ω, heading tangent to it.
    fn reference(t: f64) -> Option<(f64, f64, f64)> {
        (0.0..=40.0 * PI).contains(&t).then(|| {
            let a = OMEGA * t;
            (R * a.cos(), R * a.sin(), a + 0.5 * PI)
        })
    }

    /// The robot runs `along` ahead, `cross` to the left of the reference in
    /// its own body frame, with heading error `dtheta`; during the first
    /// `settle` s it is 1 m off instead.
    fn ground_truth(
        along: f64,
        cross: f64,
        dtheta: f64,
        settle: f64,
        t_end: f64,
    ) -> Vec<(f64, f64, f64, f64)> {
        let n = (t_end / DT).round() as usize;
        (0..=n)
            .map(|i| {
                let t = i as f64 * DT;
                let (xd, yd, thd) = reference(t).unwrap_or((0.0, 0.0, 0.0));
                let theta = thd + dtheta;
                let (s, c) = theta.sin_cos();
                let (a, b) = if t < settle {
                    (1.0, 0.0)
                } else {
                    (along, cross)
                };
                (t, xd + c * a - s * b, yd + s * a + c * b, theta)
            })
            .collect()
    }

    #[test]
    fn constant_body_offset_is_the_body_rmse() {
        let (along, cross, dtheta) = (0.10, -0.05, 0.02);
        // One revolution takes 2π/ω ≈ 25.13 s; settle 2 s then exactly 4 revolutions.
        let period = 2.0 * PI / OMEGA;
        let t_end = 2.0 + 4.0 * period;
        let gt = ground_truth(along, cross, dtheta, 2.0, t_end);
        let m = TrackingMetrics::compute(&gt, reference, 2.0);
        assert!((m.rmse_body_x_m - along).abs() < 1e-12, "{m:?}");
        assert!((m.rmse_body_y_m - cross.abs()).abs() < 1e-12, "{m:?}");
        assert!((m.rmse_theta_rad - dtheta).abs() < 1e-12, "{m:?}");
        let offset = along.hypot(cross);
        assert!((m.rmse_translation_m - offset).abs() < 1e-12, "{m:?}");
        assert!((m.max_translation_error_m - offset).abs() < 1e-12, "{m:?}");
        // World errors turn with the heading: over whole revolutions each axis
        // carries half of the squared offset.
        let half = offset / 2f64.sqrt();
        assert!((m.rmse_world_x_m - half).abs() < 1e-4, "{m:?}");
        assert!((m.rmse_world_y_m - half).abs() < 1e-4, "{m:?}");
        let settle_samples = (2.0 / DT).round() as u64;
        assert_eq!(m.samples, gt.len() as u64 - settle_samples);
    }

    #[test]
    fn settling_samples_and_undefined_reference_are_excluded() {
        let gt = ground_truth(0.0, 0.0, 0.0, 5.0, 10.0);
        // Without settling the 1 m offset of the first 5 s counts.
        let all = TrackingMetrics::compute(&gt, reference, 0.0);
        assert!((all.max_translation_error_m - 1.0).abs() < 1e-12, "{all:?}");
        assert_eq!(all.samples, gt.len() as u64);
        let settled = TrackingMetrics::compute(&gt, reference, 5.0);
        assert!(settled.rmse_translation_m < 1e-12, "{settled:?}");
        // The reference ends at t = 8 s here: later samples are skipped.
        let short = |t: f64| if t <= 8.0 { reference(t) } else { None };
        let m = TrackingMetrics::compute(&gt, short, 5.0);
        assert_eq!(m.samples, 301); // t = 5.00 ..= 8.00
        let none = TrackingMetrics::compute(&[], reference, 0.0);
        assert_eq!((none.samples, none.rmse_translation_m), (0, 0.0));
    }

    #[test]
    fn reference_times_interpolate_and_run_on_outside_the_samples() {
        assert_eq!(ReferenceTimes::default().at(3.5), 3.5);
        // Held at 0 for 2 s (pre-steering), then running, held again at 4–5 s.
        let times = ReferenceTimes::new(vec![(4.0, 2.0), (1.0, 0.0), (2.0, 0.0), (5.0, 2.0)]);
        assert_eq!(times.at(0.5), 0.0);
        assert_eq!(times.at(1.5), 0.0);
        assert_eq!(times.at(3.0), 1.0);
        assert_eq!(times.at(4.5), 2.0);
        assert_eq!(times.at(6.5), 3.5);
        // A run whose τ is the scenario time evaluates as before.
        let gt = ground_truth(0.1, -0.05, 0.02, 2.0, 30.0);
        let identity = ReferenceTimes::new(
            (0..=300)
                .map(|k| (0.1 * k as f64, 0.1 * k as f64))
                .collect(),
        );
        let scaled = TrackingMetrics::compute(&gt, |t| reference(identity.at(t)), 2.0);
        let plain = TrackingMetrics::compute(&gt, reference, 2.0);
        assert!((scaled.rmse_translation_m - plain.rmse_translation_m).abs() < 1e-9);
    }

    #[test]
    fn heading_error_wraps_across_pi() {
        let e = tracking_error(0.0, (0.0, 0.0, PI - 0.01), (0.0, 0.0, -PI + 0.01));
        assert!((e.theta + 0.02).abs() < 1e-12, "{}", e.theta);
        // Eq. (4.34): rotation by the robot's heading θ = π/2.
        let e = tracking_error(0.0, (1.0, 2.0, 0.5 * PI), (0.0, 0.0, 0.5 * PI));
        assert!(
            (e.body_x - 2.0).abs() < 1e-12 && (e.body_y + 1.0).abs() < 1e-12,
            "{e:?}"
        );
    }

    #[test]
    fn metrics_json_is_byte_stable_sorted_and_parses_back() {
        let gt = ground_truth(0.1, -0.05, 0.02, 2.0, 30.0);
        let a = TrackingMetrics::compute(&gt, reference, 2.0).to_json();
        let b = TrackingMetrics::compute(&gt, reference, 2.0).to_json();
        assert_eq!(a, b);
        assert!(a.contains("\n  \"rmse_body_x_m\": 0.100000000,\n"), "{a}");
        assert!(a.contains("\n  \"samples\": 2801,\n"), "{a}");
        let keys: Vec<&str> = a
            .lines()
            .filter_map(|l| l.trim().strip_prefix('"'))
            .map(|l| l.split('"').next().unwrap())
            .collect();
        let mut sorted = keys.clone();
        sorted.sort_unstable();
        assert_eq!(keys, sorted);
        let parsed: TrackingMetrics = serde_json::from_str(&a).unwrap();
        let m = TrackingMetrics::compute(&gt, reference, 2.0);
        assert_eq!(parsed.samples, m.samples);
        assert!((parsed.rmse_world_x_m - m.rmse_world_x_m).abs() < 1e-9);
        // serde's own encoding has the same sorted keys.
        let serde_keys: Vec<String> = match serde_json::to_value(m).unwrap() {
            serde_json::Value::Object(map) => map.keys().cloned().collect(),
            _ => unreachable!(),
        };
        assert_eq!(serde_keys, keys);
    }
}
