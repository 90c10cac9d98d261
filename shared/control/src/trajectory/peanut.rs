//! "Peanut" trajectory of Exp. 4.1 (Fig. 4.9): a closed curve with two
//! round ends and a pinched waist, driven counter-clockwise at constant
//! speed. The waist is concave, so the curvature changes sign twice per
//! lap, and the ends are tighter than those of the figure-of-eight.
//!
//! Curve: x(u) = c_x + a cos u, y(u) = c_y + b sin u (1 + p cos 2u)
//! = c_y + b ((1 − p/2) sin u + (p/2) sin 3u), with p the pinch. Its default
//! size and centre place it in the PEL sand box (10 m × 5 m) with the right
//! end on the 15° slope (x > 7 m), §4.2.2.

use super::closed_curve::{ArcLengthLoop, ClosedCurve};
use super::{PlatformTrajectory, Reference};
use crate::parameter::{positive, InvalidParameter};
use serde::Deserialize;
use std::f64::consts::PI;

/// Size, place, speed and laps of the peanut.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PeanutConfig {
    /// Extent along x, m. Default 6.5.
    pub length: f64,
    /// Extent along y (across the lobes), m. Default 3.4.
    pub width: f64,
    /// Pinch p ∈ [0, 1): 0 is an ellipse; the waist height is (1 − p) b.
    /// Default 0.7.
    pub pinch: f64,
    /// Centre (c_x, c_y), m. Default (5.5, 2.5), the PEL sand box.
    pub center: [f64; 2],
    /// Constant tangential speed, m/s. Default 0.3 (§4.2.2).
    pub speed: f64,
    /// Laps. Default 3 (§4.2.2).
    pub laps: u32,
}

impl Default for PeanutConfig {
    fn default() -> Self {
        Self {
            length: 6.5,
            width: 3.4,
            pinch: 0.7,
            center: [5.5, 2.5],
            speed: 0.3,
            laps: 3,
        }
    }
}

impl PeanutConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("length", self.length)?;
        positive("width", self.width)?;
        positive("speed", self.speed)?;
        if !(self.pinch.is_finite() && (0.0..1.0).contains(&self.pinch)) {
            return Err(InvalidParameter::new(
                "pinch",
                format!("must be in [0, 1), got {}", self.pinch),
            ));
        }
        if !self.center.iter().all(|c| c.is_finite()) {
            return Err(InvalidParameter::new("center", "must be finite"));
        }
        if self.laps == 0 {
            return Err(InvalidParameter::new("laps", "must be ≥ 1"));
        }
        Ok(())
    }
}

/// The peanut curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeanutCurve {
    a: f64,
    b: f64,
    p: f64,
    center: [f64; 2],
}

impl PeanutCurve {
    /// max over u of sin u (1 + p cos 2u) = s(1 + p) − 2p s³ (s = sin u):
    /// at s² = (1 + p)/(6p) when that is ≤ 1, else at s = 1.
    fn lobe_height(p: f64) -> f64 {
        if 6.0 * p > 1.0 + p {
            2.0 / 3.0 * (1.0 + p) * ((1.0 + p) / (6.0 * p)).sqrt()
        } else {
            1.0 - p
        }
    }
}

impl ClosedCurve for PeanutCurve {
    fn point(&self, u: f64) -> [f64; 2] {
        let (p, b) = (self.p, self.b);
        [
            self.center[0] + self.a * u.cos(),
            self.center[1] + b * ((1.0 - p / 2.0) * u.sin() + p / 2.0 * (3.0 * u).sin()),
        ]
    }
    fn d1(&self, u: f64) -> [f64; 2] {
        let (p, b) = (self.p, self.b);
        [
            -self.a * u.sin(),
            b * ((1.0 - p / 2.0) * u.cos() + 1.5 * p * (3.0 * u).cos()),
        ]
    }
    fn d2(&self, u: f64) -> [f64; 2] {
        let (p, b) = (self.p, self.b);
        [
            -self.a * u.cos(),
            -b * ((1.0 - p / 2.0) * u.sin() + 4.5 * p * (3.0 * u).sin()),
        ]
    }
}

/// Peanut trajectory, starting at the bottom of the waist heading +x
/// (u₀ = 3π/2: on the flat part, towards the slope).
#[derive(Debug, Clone, PartialEq)]
pub struct Peanut(ArcLengthLoop<PeanutCurve>);

impl Peanut {
    /// Builds the curve and its arc-length table (allocates here only).
    pub fn new(config: &PeanutConfig) -> Result<Self, InvalidParameter> {
        config.validate()?;
        let curve = PeanutCurve {
            a: config.length / 2.0,
            b: config.width / (2.0 * PeanutCurve::lobe_height(config.pinch)),
            p: config.pinch,
            center: config.center,
        };
        Ok(Self(ArcLengthLoop::new(
            curve,
            config.speed,
            config.laps,
            1.5 * PI,
        )))
    }

    /// Length of one lap, m.
    pub fn lap_length(&self) -> f64 {
        self.0.lap_length()
    }
}

impl PlatformTrajectory for Peanut {
    fn sample(&self, t: f64) -> Reference {
        self.0.sample(t)
    }
    fn duration(&self) -> f64 {
        self.0.duration()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::closed_curve::test_support::sweep;
    use crate::trajectory::test_support::assert_feed_forward_consistent;

    #[test]
    fn fits_the_pel_sand_box_with_its_right_end_on_the_slope() {
        let p = Peanut::new(&PeanutConfig::default()).unwrap();
        let (b, max_w, max_jump) = sweep(&p.0);
        assert!((b[1] - b[0] - 6.5).abs() < 1e-3, "{b:?}");
        assert!((b[3] - b[2] - 3.4).abs() < 1e-3, "{b:?}");
        assert!(
            b[0] > 0.5 && b[1] < 9.5 && b[2] > 0.5 && b[3] < 4.5,
            "{b:?}"
        );
        assert!(b[1] > 7.5, "right end on the slope (x > 7 m): {b:?}");
        // Within the low-level yaw-rate limit of 1 rad/s, continuous.
        assert!(max_w < 1.0 && max_jump < 0.01, "{max_w} {max_jump}");
        assert_feed_forward_consistent(&p, 1e-5);
    }

    #[test]
    fn starts_at_the_waist_heading_plus_x_and_the_waist_is_concave() {
        let p = Peanut::new(&PeanutConfig::default()).unwrap();
        let r = p.sample(0.0);
        assert!((r.x - 5.5).abs() < 1e-12 && r.theta.abs() < 1e-12, "{r:?}");
        // Waist bottom: y = c_y − b (1 − p); ω = v κ < 0 there (concave).
        let b = 3.4 / (2.0 * PeanutCurve::lobe_height(0.7));
        assert!((r.y - (2.5 - b * 0.3)).abs() < 1e-9, "{r:?}");
        assert!(r.omega < 0.0, "{r:?}");
        // One lap later it is back, with one full turn.
        let lap = p.lap_length() / 0.3;
        let r1 = p.sample(lap);
        assert!((r1.x - r.x).hypot(r1.y - r.y) < 1e-9);
        assert!((r1.theta - 2.0 * PI).abs() < 1e-9, "{r1:?}");
    }

    #[test]
    fn lobe_height_matches_the_closed_form() {
        // p = 0.7: s² = 1.7/4.2, max = 2/3 · 1.7 · s.
        let s = (1.7f64 / 4.2).sqrt();
        assert!((PeanutCurve::lobe_height(0.7) - 2.0 / 3.0 * 1.7 * s).abs() < 1e-12);
        assert_eq!(PeanutCurve::lobe_height(0.1), 0.9);
        assert!(PeanutConfig {
            pinch: 1.0,
            ..Default::default()
        }
        .validate()
        .is_err());
    }
}
