//! "Strange eight" trajectory of Exp. 4.2 (Fig. 4.12, Drives 4–6): an
//! asymmetric figure-of-eight with a large lobe on the slope and a tight
//! clockwise lobe on the flat part, whose yaw rate exceeds the low-level
//! limit of −1 rad/s at 0.3 m/s (Fig. 4.13).
//!
//! Curve: a lemniscate of Gerono whose lobes are scaled by 1 + e sin u:
//! x(u) = c_x + a sin u (1 + e sin u), y(u) = c_y − b sin u cos u (1 + e sin u),
//! with the crossing at (c_x, c_y). Analytic, |r′| > 0 for e < 1/2.

use super::closed_curve::{ArcLengthLoop, ClosedCurve};
use super::{PlatformTrajectory, Reference};
use crate::parameter::{positive, InvalidParameter};
use serde::Deserialize;

/// Size, place, speed and laps of the strange eight.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StrangeEightConfig {
    /// Half length a along x of the symmetric lemniscate, m. Default 3.0.
    pub half_length: f64,
    /// Width b of the symmetric lemniscate, m. Default 3.2.
    pub width: f64,
    /// Lobe asymmetry e ∈ [0, 0.5): the large lobe is scaled by up to
    /// 1 + e, the small one by down to 1 − e. Default 0.35.
    pub asymmetry: f64,
    /// The crossing (c_x, c_y), m. Default (4.2, 2.5): the large lobe
    /// reaches the slope of the PEL sand box (x > 7 m).
    pub crossing: [f64; 2],
    /// Constant tangential speed, m/s. Default 0.3 (§4.2.2).
    pub speed: f64,
    /// Laps. Default 3 (§4.2.2).
    pub laps: u32,
}

impl Default for StrangeEightConfig {
    fn default() -> Self {
        Self {
            half_length: 3.0,
            width: 3.2,
            asymmetry: 0.35,
            crossing: [4.2, 2.5],
            speed: 0.3,
            laps: 3,
        }
    }
}

impl StrangeEightConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("half_length", self.half_length)?;
        positive("width", self.width)?;
        positive("speed", self.speed)?;
        if !(self.asymmetry.is_finite() && (0.0..0.5).contains(&self.asymmetry)) {
            return Err(InvalidParameter::new(
                "asymmetry",
                format!(
                    "must be in [0, 0.5) (the curve has a cusp from 0.5 on), got {}",
                    self.asymmetry
                ),
            ));
        }
        if !self.crossing.iter().all(|c| c.is_finite()) {
            return Err(InvalidParameter::new("crossing", "must be finite"));
        }
        if self.laps == 0 {
            return Err(InvalidParameter::new("laps", "must be ≥ 1"));
        }
        Ok(())
    }
}

/// The strange-eight curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrangeEightCurve {
    a: f64,
    b: f64,
    e: f64,
    crossing: [f64; 2],
}

impl ClosedCurve for StrangeEightCurve {
    fn point(&self, u: f64) -> [f64; 2] {
        let (s, c) = u.sin_cos();
        let k = 1.0 + self.e * s;
        [
            self.crossing[0] + self.a * s * k,
            self.crossing[1] - self.b * s * c * k,
        ]
    }
    fn d1(&self, u: f64) -> [f64; 2] {
        let (s, c) = u.sin_cos();
        let e = self.e;
        [
            self.a * c * (1.0 + 2.0 * e * s),
            -self.b * ((2.0 * u).cos() + e * (2.0 * s * c * c - s * s * s)),
        ]
    }
    fn d2(&self, u: f64) -> [f64; 2] {
        let (s, c) = u.sin_cos();
        let e = self.e;
        [
            self.a * (-s + 2.0 * e * (2.0 * u).cos()),
            -self.b * (-2.0 * (2.0 * u).sin() + e * (2.0 * c * c * c - 7.0 * s * s * c)),
        ]
    }
}

/// Strange-eight trajectory, starting at the crossing towards the large lobe.
#[derive(Debug, Clone, PartialEq)]
pub struct StrangeEight(ArcLengthLoop<StrangeEightCurve>);

impl StrangeEight {
    /// Builds the curve and its arc-length table (allocates here only).
    pub fn new(config: &StrangeEightConfig) -> Result<Self, InvalidParameter> {
        config.validate()?;
        let curve = StrangeEightCurve {
            a: config.half_length,
            b: config.width,
            e: config.asymmetry,
            crossing: config.crossing,
        };
        Ok(Self(ArcLengthLoop::new(
            curve,
            config.speed,
            config.laps,
            0.0,
        )))
    }

    /// Length of one lap, m.
    pub fn lap_length(&self) -> f64 {
        self.0.lap_length()
    }
}

impl PlatformTrajectory for StrangeEight {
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
    fn derivatives_match_finite_differences() {
        let c = StrangeEightCurve {
            a: 3.0,
            b: 3.2,
            e: 0.35,
            crossing: [4.2, 2.5],
        };
        let h = 1e-5;
        for k in 0..50 {
            let u = 0.13 * k as f64;
            let (p0, p1) = (c.point(u - h), c.point(u + h));
            let (d0, d1) = (c.d1(u - h), c.d1(u + h));
            for i in 0..2 {
                assert!(((p1[i] - p0[i]) / (2.0 * h) - c.d1(u)[i]).abs() < 1e-6);
                assert!(((d1[i] - d0[i]) / (2.0 * h) - c.d2(u)[i]).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn fits_the_pel_sand_box_and_its_tight_lobe_exceeds_the_yaw_rate_limit() {
        let e = StrangeEight::new(&StrangeEightConfig::default()).unwrap();
        let (b, _, max_jump) = sweep(&e.0);
        assert!(
            b[0] > 0.5 && b[1] < 9.5 && b[2] > 0.0 && b[3] < 5.0,
            "{b:?}"
        );
        assert!(b[1] > 7.5, "large lobe on the slope (x > 7 m): {b:?}");
        let (mut w_min, mut w_max) = (0.0f64, 0.0f64);
        let n = (e.duration() / 0.01) as usize;
        for k in 0..n {
            let w = e.sample(k as f64 * 0.01).omega;
            w_min = w_min.min(w);
            w_max = w_max.max(w);
        }
        // The small lobe is clockwise and asks for more than the −1 rad/s
        // the low-level controller allows (Fig. 4.13); the large one stays within.
        assert!(w_min < -1.0 && w_min > -1.5, "{w_min}");
        assert!(w_max > 0.0 && w_max < 1.0, "{w_max}");
        assert!(max_jump < 0.02, "{max_jump}");
        assert_feed_forward_consistent(&e, 1e-5);
    }

    #[test]
    fn starts_at_the_crossing_and_closes_each_lap_without_net_turning() {
        let e = StrangeEight::new(&StrangeEightConfig::default()).unwrap();
        let r0 = e.sample(0.0);
        assert!((r0.x - 4.2).abs() < 1e-12 && (r0.y - 2.5).abs() < 1e-12);
        // Tangent (a, −b) at the crossing.
        assert!((r0.theta - (-3.2f64).atan2(3.0)).abs() < 1e-12);
        let r1 = e.sample(e.lap_length() / 0.3);
        assert!((r1.x - r0.x).hypot(r1.y - r0.y) < 1e-9);
        assert!((r1.theta - r0.theta).abs() < 1e-9, "{r1:?}");
        let bad = StrangeEightConfig {
            asymmetry: 0.5,
            ..Default::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "asymmetry");
    }
}
