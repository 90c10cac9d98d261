//! Figure-of-eight at constant speed (the trajectory of Exp. 4.1–4.2),
//! an arc-length reparameterised lemniscate of Gerono.
//!
//! Curve: x(u) = a sin u, y(u) = b sin u cos u with a = length/2, b = width,
//! so it spans `length` × `width`. It is analytic with |r'(u)| > 0
//! everywhere, hence its curvature is continuous (no jumps in ω_des, unlike
//! two tangent circles). It is traversed from u₀ = π/4, the top of the right
//! lobe, where the tangent is +x; the curve is shifted so that this point is
//! the origin. The figure then occupies
//! x ∈ [−a(1 + 1/√2), a(1 − 1/√2)], y ∈ [−b, 0].

use super::{PlatformTrajectory, Reference};
use crate::parameter::{positive, InvalidParameter};
use serde::Deserialize;
use std::f64::consts::{FRAC_PI_4, PI};

/// Where on the curve the trajectory starts (the curve is shifted so that
/// this point is the origin).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FigureEightStart {
    /// u₀ = π/4, the top of the right lobe: tangent +x, curvature −4b/a².
    #[default]
    Lobe,
    /// u₀ = 0, the crossing: an inflection point (zero curvature), tangent
    /// atan2(b, a). A rover starting here at rest with straight steering
    /// needs no steering change to follow, so Remark 1 does not stop the
    /// wheels at the start (with K_x = 0.045 1/s such a stop decays slowly).
    Crossing,
}

impl FigureEightStart {
    fn parameter(self) -> f64 {
        match self {
            Self::Lobe => FRAC_PI_4,
            Self::Crossing => 0.0,
        }
    }
}

/// Size, speed and laps of the figure-of-eight.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FigureEightConfig {
    /// Extent along x, m. Default 6 m (fits the 10 m × 5 m PEL sand box, §4.2.2).
    pub length: f64,
    /// Extent along y, m. Default 3 m.
    pub width: f64,
    /// Constant tangential speed v_x,des, m/s. Default 0.3 (§4.2.2).
    pub speed: f64,
    /// Number of laps. Default 3 (§4.2.2: "a minimum of 3 laps").
    pub laps: u32,
    /// Start point on the curve. Default the lobe top (tangent +x).
    pub start: FigureEightStart,
    /// Place the crossing here (m) instead of the start point at the origin,
    /// e.g. (5.5, 2.5) for the PEL sand box. Default none.
    pub center: Option<[f64; 2]>,
}

impl Default for FigureEightConfig {
    fn default() -> Self {
        Self {
            length: 6.0,
            width: 3.0,
            speed: 0.3,
            laps: 3,
            start: FigureEightStart::Lobe,
            center: None,
        }
    }
}

impl FigureEightConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("length", self.length)?;
        positive("width", self.width)?;
        positive("speed", self.speed)?;
        if self.laps == 0 {
            return Err(InvalidParameter::new("laps", "must be ≥ 1"));
        }
        if self
            .center
            .is_some_and(|c| !c.iter().all(|v| v.is_finite()))
        {
            return Err(InvalidParameter::new("center", "must be finite"));
        }
        Ok(())
    }
}

/// Nodes of the arc-length table per lap.
const NODES: usize = 1024;

/// Figure-of-eight trajectory with a precomputed arc-length table.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureEight {
    a: f64,
    b: f64,
    speed: f64,
    laps: u32,
    u0: f64,
    /// Arc length s(u_j) at u_j = u₀ + 2π j / NODES, j = 0…NODES.
    arc: Vec<f64>,
    /// Unwrapped heading at the nodes.
    heading: Vec<f64>,
    origin: [f64; 2],
}

impl FigureEight {
    /// Builds the curve and its arc-length table (allocates here only).
    pub fn new(config: &FigureEightConfig) -> Result<Self, InvalidParameter> {
        config.validate()?;
        let a = config.length / 2.0;
        let b = config.width;
        let mut curve = Self {
            a,
            b,
            speed: config.speed,
            laps: config.laps,
            u0: config.start.parameter(),
            arc: Vec::with_capacity(NODES + 1),
            heading: Vec::with_capacity(NODES + 1),
            origin: [0.0; 2],
        };
        // The crossing r(0) is the curve's origin.
        curve.origin = match config.center {
            Some([x, y]) => [-x, -y],
            None => curve.point(curve.u0),
        };
        let h = 2.0 * PI / NODES as f64;
        let mut s = 0.0;
        let mut prev_heading = {
            let [dx, dy] = curve.d1(curve.u0);
            dy.atan2(dx)
        };
        for j in 0..=NODES {
            let u = curve.u0 + h * j as f64;
            if j > 0 {
                s += curve.arc_between(u - h, u);
            }
            let [dx, dy] = curve.d1(u);
            let raw = dy.atan2(dx);
            let th = prev_heading + crate::parameter::wrap_angle(raw - prev_heading);
            curve.arc.push(s);
            curve.heading.push(th);
            prev_heading = th;
        }
        Ok(curve)
    }

    /// Length of one lap, m.
    pub fn lap_length(&self) -> f64 {
        self.arc[NODES]
    }

    fn point(&self, u: f64) -> [f64; 2] {
        [self.a * u.sin(), self.b * u.sin() * u.cos()]
    }

    fn d1(&self, u: f64) -> [f64; 2] {
        [self.a * u.cos(), self.b * (2.0 * u).cos()]
    }

    fn d2(&self, u: f64) -> [f64; 2] {
        [-self.a * u.sin(), -2.0 * self.b * (2.0 * u).sin()]
    }

    fn speed_u(&self, u: f64) -> f64 {
        let [dx, dy] = self.d1(u);
        dx.hypot(dy)
    }

    /// ∫ |r'(u)| du over [u0, u1], Simpson's rule (the table spacing makes
    /// its error ~1e-13 m per interval).
    fn arc_between(&self, u0: f64, u1: f64) -> f64 {
        let m = 0.5 * (u0 + u1);
        (u1 - u0) / 6.0 * (self.speed_u(u0) + 4.0 * self.speed_u(m) + self.speed_u(u1))
    }

    /// Curve parameter u of arc length s ∈ [0, lap] and the table interval.
    fn parameter_at(&self, s: f64) -> (f64, usize) {
        let j = match self.arc.binary_search_by(|x| x.total_cmp(&s)) {
            Ok(j) => j.min(NODES - 1),
            Err(j) => j.saturating_sub(1).min(NODES - 1),
        };
        let h = 2.0 * PI / NODES as f64;
        let u_j = self.u0 + h * j as f64;
        // Newton on S(u) − s with S' = |r'(u)| > 0.
        let mut u = u_j + h * (s - self.arc[j]) / (self.arc[j + 1] - self.arc[j]);
        for _ in 0..3 {
            let f = self.arc[j] + self.arc_between(u_j, u) - s;
            u -= f / self.speed_u(u);
        }
        (u, j)
    }
}

impl PlatformTrajectory for FigureEight {
    fn sample(&self, t: f64) -> Reference {
        let duration = self.duration();
        let tc = t.clamp(0.0, duration);
        let lap = self.lap_length();
        let mut s = (self.speed * tc).rem_euclid(lap);
        if tc >= duration {
            s = 0.0;
        }
        let (u, j) = self.parameter_at(s);
        let [px, py] = self.point(u);
        let [dx, dy] = self.d1(u);
        let [ddx, ddy] = self.d2(u);
        let n = dx.hypot(dy);
        let kappa = (dx * ddy - dy * ddx) / (n * n * n);
        let theta = self.heading[j] + crate::parameter::wrap_angle(dy.atan2(dx) - self.heading[j]);
        let r = Reference {
            t,
            x: px - self.origin[0],
            y: py - self.origin[1],
            theta,
            v: self.speed,
            omega: self.speed * kappa,
        };
        if t < 0.0 || t > duration {
            r.at_rest(t)
        } else {
            r
        }
    }

    fn duration(&self) -> f64 {
        f64::from(self.laps) * self.lap_length() / self.speed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::test_support::assert_feed_forward_consistent;

    fn eight() -> FigureEight {
        FigureEight::new(&FigureEightConfig::default()).unwrap()
    }

    #[test]
    fn starts_at_the_origin_heading_plus_x_and_closes_each_lap() {
        let e = eight();
        let r0 = e.sample(0.0);
        assert!(r0.x.abs() < 1e-12 && r0.y.abs() < 1e-12 && r0.theta.abs() < 1e-12);
        let lap_t = e.lap_length() / 0.3;
        let r1 = e.sample(lap_t);
        assert!(r1.x.abs() < 1e-9 && r1.y.abs() < 1e-9, "{r1:?}");
        // Net turning over a lap of a figure-eight is zero.
        assert!(r1.theta.abs() < 1e-9, "{r1:?}");
        assert!((e.duration() - 3.0 * lap_t).abs() < 1e-9);
    }

    #[test]
    fn hand_computed_curvature_at_the_lobe_tops() {
        // At u = π/4: κ = −4b/a² = −4·3/9; ω = v κ = −0.4 rad/s.
        let e = eight();
        assert!((e.sample(0.0).omega + 0.4).abs() < 1e-9);
    }

    #[test]
    fn constant_speed_and_fits_the_pel_sand_box() {
        let e = eight();
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut max_step_jump = 0.0f64;
        let dt = 0.01;
        let mut prev = e.sample(0.0);
        let n = (e.duration() / dt) as usize;
        for k in 1..n {
            let r = e.sample(k as f64 * dt);
            assert_eq!(r.v, 0.3);
            let ds = (r.x - prev.x).hypot(r.y - prev.y);
            // Chord of 3 mm at 0.3 m/s: equal to the arc to < 1e-6 m.
            assert!((ds - 0.003).abs() < 1e-6, "t={}: ds={ds}", r.t);
            max_step_jump = max_step_jump.max((r.omega - prev.omega).abs());
            xmin = xmin.min(r.x);
            xmax = xmax.max(r.x);
            ymin = ymin.min(r.y);
            ymax = ymax.max(r.y);
            prev = r;
        }
        assert!((xmax - xmin - 6.0).abs() < 1e-3 && (ymax - ymin - 3.0).abs() < 1e-3);
        // Continuous curvature: ω changes by little per 10 ms step.
        assert!(max_step_jump < 0.01, "{max_step_jump}");
        assert_feed_forward_consistent(&e, 1e-5);
    }

    #[test]
    fn holds_the_end_pose_after_the_last_lap() {
        let e = eight();
        let r = e.sample(e.duration() + 5.0);
        assert_eq!((r.v, r.omega), (0.0, 0.0));
        assert!(r.x.abs() < 1e-9 && r.y.abs() < 1e-9);
    }
}
