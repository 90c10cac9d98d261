//! Circle at constant speed: the simplest reference with constant curvature.

use super::{PlatformTrajectory, Reference};

/// Counter-clockwise circle of radius R at speed v, starting at the origin
/// heading +x (centre at (0, R)), for a number of laps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    radius: f64,
    speed: f64,
    laps: u32,
}

impl Circle {
    /// A circle; `radius` and `speed` must be > 0 (non-positive values are
    /// replaced by their magnitude, 0 gives a standing reference).
    pub fn new(radius: f64, speed: f64, laps: u32) -> Self {
        Self {
            radius: radius.abs(),
            speed: speed.abs(),
            laps,
        }
    }
}

impl PlatformTrajectory for Circle {
    fn sample(&self, t: f64) -> Reference {
        let tc = t.clamp(0.0, self.duration());
        let phi = if self.radius > 0.0 {
            self.speed * tc / self.radius
        } else {
            0.0
        };
        let r = Reference {
            t,
            x: self.radius * phi.sin(),
            y: self.radius * (1.0 - phi.cos()),
            theta: phi,
            v: self.speed,
            omega: if self.radius > 0.0 {
                self.speed / self.radius
            } else {
                0.0
            },
        };
        if t < 0.0 || t > self.duration() {
            r.at_rest(t)
        } else {
            r
        }
    }

    fn duration(&self) -> f64 {
        if self.speed > 0.0 {
            f64::from(self.laps) * 2.0 * std::f64::consts::PI * self.radius / self.speed
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::test_support::assert_feed_forward_consistent;

    #[test]
    fn quarter_lap_is_at_the_hand_computed_point() {
        let c = Circle::new(2.0, 0.5, 1);
        let r = c.sample(c.duration() / 4.0);
        assert!((r.x - 2.0).abs() < 1e-12 && (r.y - 2.0).abs() < 1e-12);
        assert!((r.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((r.omega - 0.25).abs() < 1e-15);
        assert_feed_forward_consistent(&c, 1e-6);
        assert_eq!(c.sample(c.duration() + 1.0).v, 0.0);
    }
}
