//! Piecewise-linear ("trapezoidal") position profile along the world x
//! axis with fixed heading, the reference of Exp. 3.1 and 3.2 (§3.1.2):
//! ramps between holds avoid jumps in the commanded position.

use super::{PlatformTrajectory, Reference};
use crate::parameter::InvalidParameter;

/// Largest ramp speed accepted, m/s (the LRU's straight-driving limit, Table 2.2).
pub const MAX_RAMP_SPEED: f64 = 0.6;

/// x(t) through waypoints (t_i, x_i), y = y₀, θ = 0 (the rover faces +x).
#[derive(Debug, Clone, PartialEq)]
pub struct XProfile {
    times: Vec<f64>,
    positions: Vec<f64>,
}

impl XProfile {
    /// From waypoints `[t, x]`: at least two, the first at t = 0, times
    /// strictly increasing, every ramp within [`MAX_RAMP_SPEED`].
    pub fn new(waypoints: &[[f64; 2]]) -> Result<Self, InvalidParameter> {
        let bad = |reason: String| InvalidParameter::new("waypoints", reason);
        if waypoints.len() < 2 {
            return Err(bad(format!(
                "needs at least two [t, x] points, got {}",
                waypoints.len()
            )));
        }
        if waypoints[0][0] != 0.0 {
            return Err(bad(format!(
                "the first point must be at t = 0, got t = {}",
                waypoints[0][0]
            )));
        }
        for (i, w) in waypoints.iter().enumerate() {
            if !(w[0].is_finite() && w[1].is_finite()) {
                return Err(bad(format!("point {i} is not finite: {w:?}")));
            }
        }
        for (i, pair) in waypoints.windows(2).enumerate() {
            let dt = pair[1][0] - pair[0][0];
            if dt <= 0.0 {
                return Err(bad(format!(
                    "times must increase: point {} at t = {} follows t = {}",
                    i + 1,
                    pair[1][0],
                    pair[0][0]
                )));
            }
            let speed = (pair[1][1] - pair[0][1]).abs() / dt;
            if speed > MAX_RAMP_SPEED {
                return Err(bad(format!(
                    "ramp {i}→{} needs {speed:.3} m/s, more than {MAX_RAMP_SPEED} m/s",
                    i + 1
                )));
            }
        }
        Ok(Self {
            times: waypoints.iter().map(|w| w[0]).collect(),
            positions: waypoints.iter().map(|w| w[1]).collect(),
        })
    }

    /// The final commanded position, m.
    pub fn goal(&self) -> f64 {
        *self.positions.last().expect("at least two points")
    }
}

impl PlatformTrajectory for XProfile {
    fn sample(&self, t: f64) -> Reference {
        let n = self.times.len();
        let at = |x: f64, v: f64| Reference {
            t,
            x,
            y: 0.0,
            theta: 0.0,
            v,
            omega: 0.0,
        };
        if t <= 0.0 {
            return at(self.positions[0], 0.0);
        }
        if t >= self.times[n - 1] {
            return at(self.positions[n - 1], 0.0);
        }
        // n is small (tens of points): a linear scan allocates nothing.
        let i = self
            .times
            .iter()
            .rposition(|&ti| ti <= t)
            .unwrap_or(0)
            .min(n - 2);
        let (t0, t1) = (self.times[i], self.times[i + 1]);
        let (x0, x1) = (self.positions[i], self.positions[i + 1]);
        let v = (x1 - x0) / (t1 - t0);
        at(x0 + v * (t - t0), v)
    }

    fn duration(&self) -> f64 {
        self.times[self.times.len() - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_ramps_and_holds() {
        let p =
            XProfile::new(&[[0.0, 0.0], [1.0, 0.0], [3.0, 0.2], [4.0, 0.2], [5.0, -0.1]]).unwrap();
        assert_eq!(p.sample(0.5).x, 0.0);
        let r = p.sample(2.0);
        assert!((r.x - 0.1).abs() < 1e-12 && (r.v - 0.1).abs() < 1e-12);
        assert!((p.sample(4.5).v + 0.3).abs() < 1e-12);
        assert_eq!(p.sample(9.0).x, -0.1);
        assert_eq!(p.sample(9.0).v, 0.0);
        assert_eq!(p.duration(), 5.0);
        assert_eq!(p.goal(), -0.1);
    }

    #[test]
    fn refuses_bad_waypoints_naming_the_problem() {
        let e = XProfile::new(&[[0.0, 0.0]]).unwrap_err();
        assert!(e.reason.contains("at least two"), "{e}");
        let e = XProfile::new(&[[0.0, 0.0], [1.0, 0.1], [1.0, 0.2]]).unwrap_err();
        assert!(e.reason.contains("increase"), "{e}");
        let e = XProfile::new(&[[0.0, 0.0], [0.1, 1.0]]).unwrap_err();
        assert!(e.reason.contains("m/s"), "{e}");
        let e = XProfile::new(&[[0.5, 0.0], [1.0, 0.0]]).unwrap_err();
        assert!(e.reason.contains("t = 0"), "{e}");
    }
}
