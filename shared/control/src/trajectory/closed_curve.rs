//! Constant-speed traversal of a smooth closed plane curve: the common core
//! of the PEL trajectories of Exp. 4.1–4.2 ([`super::Peanut`],
//! [`super::StrangeEight`]). The curve r(u), u ∈ [0, 2π), is reparameterised
//! by arc length through a table, so v_x,des is constant and
//! ω_des = v κ(u) with κ = (x′y″ − y′x″)/|r′|³, continuous where the
//! curve is twice differentiable.

use super::Reference;
use std::f64::consts::PI;

/// A smooth closed curve r(u), u ∈ [0, 2π), with |r′(u)| > 0 everywhere.
pub trait ClosedCurve {
    /// r(u), m.
    fn point(&self, u: f64) -> [f64; 2];
    /// r′(u).
    fn d1(&self, u: f64) -> [f64; 2];
    /// r″(u).
    fn d2(&self, u: f64) -> [f64; 2];
}

/// Nodes of the arc-length table per lap.
const NODES: usize = 1024;

/// A closed curve driven at constant speed for a number of laps, starting
/// at u₀ (the pose is held, at rest, before the start and after the end).
#[derive(Debug, Clone, PartialEq)]
pub struct ArcLengthLoop<C> {
    curve: C,
    speed: f64,
    laps: u32,
    u0: f64,
    /// Arc length s(u_j) at u_j = u₀ + 2π j / NODES, j = 0…NODES.
    arc: Vec<f64>,
    /// Unwrapped heading at the nodes.
    heading: Vec<f64>,
}

impl<C: ClosedCurve> ArcLengthLoop<C> {
    /// Builds the arc-length table (allocates here only); `speed` > 0 and
    /// `laps` ≥ 1 are checked by the caller's configuration.
    pub fn new(curve: C, speed: f64, laps: u32, u0: f64) -> Self {
        let mut lp = Self {
            curve,
            speed,
            laps,
            u0,
            arc: Vec::with_capacity(NODES + 1),
            heading: Vec::with_capacity(NODES + 1),
        };
        let h = 2.0 * PI / NODES as f64;
        let mut s = 0.0;
        let mut prev = {
            let [dx, dy] = lp.curve.d1(u0);
            dy.atan2(dx)
        };
        for j in 0..=NODES {
            let u = u0 + h * j as f64;
            if j > 0 {
                s += lp.arc_between(u - h, u);
            }
            let [dx, dy] = lp.curve.d1(u);
            let th = prev + crate::parameter::wrap_angle(dy.atan2(dx) - prev);
            lp.arc.push(s);
            lp.heading.push(th);
            prev = th;
        }
        lp
    }

    /// The curve.
    pub fn curve(&self) -> &C {
        &self.curve
    }

    /// Length of one lap, m.
    pub fn lap_length(&self) -> f64 {
        self.arc[NODES]
    }

    /// Duration of all laps, s.
    pub fn duration(&self) -> f64 {
        f64::from(self.laps) * self.lap_length() / self.speed
    }

    fn speed_u(&self, u: f64) -> f64 {
        let [dx, dy] = self.curve.d1(u);
        dx.hypot(dy)
    }

    /// ∫ |r′(u)| du over [u0, u1], Simpson's rule.
    fn arc_between(&self, u0: f64, u1: f64) -> f64 {
        let m = 0.5 * (u0 + u1);
        (u1 - u0) / 6.0 * (self.speed_u(u0) + 4.0 * self.speed_u(m) + self.speed_u(u1))
    }

    /// Curve parameter of arc length s ∈ [0, lap] and its table interval.
    fn parameter_at(&self, s: f64) -> (f64, usize) {
        let j = match self.arc.binary_search_by(|x| x.total_cmp(&s)) {
            Ok(j) => j.min(NODES - 1),
            Err(j) => j.saturating_sub(1).min(NODES - 1),
        };
        let h = 2.0 * PI / NODES as f64;
        let u_j = self.u0 + h * j as f64;
        // Newton on S(u) − s with S′ = |r′(u)| > 0.
        let mut u = u_j + h * (s - self.arc[j]) / (self.arc[j + 1] - self.arc[j]);
        for _ in 0..3 {
            let f = self.arc[j] + self.arc_between(u_j, u) - s;
            u -= f / self.speed_u(u);
        }
        (u, j)
    }

    /// The reference at time `t` since the start.
    pub fn sample(&self, t: f64) -> Reference {
        let duration = self.duration();
        let tc = t.clamp(0.0, duration);
        let lap = self.lap_length();
        let travelled = self.speed * tc;
        let (mut s, mut laps_done) = (travelled.rem_euclid(lap), (travelled / lap).floor());
        if tc >= duration {
            (s, laps_done) = (0.0, f64::from(self.laps));
        }
        // θ stays continuous over the laps: each adds the curve's net turning.
        let turning = laps_done * (self.heading[NODES] - self.heading[0]);
        let (u, j) = self.parameter_at(s);
        let [px, py] = self.curve.point(u);
        let [dx, dy] = self.curve.d1(u);
        let [ddx, ddy] = self.curve.d2(u);
        let n = dx.hypot(dy);
        let kappa = (dx * ddy - dy * ddx) / (n * n * n);
        let theta = turning
            + self.heading[j]
            + crate::parameter::wrap_angle(dy.atan2(dx) - self.heading[j]);
        let r = Reference {
            t,
            x: px,
            y: py,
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
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::*;

    /// Extent (x_min, x_max, y_min, y_max), largest |ω| and the largest
    /// change of ω per 10 ms step over the whole trajectory; checks the
    /// constant speed along the way.
    pub fn sweep<C: ClosedCurve>(lp: &ArcLengthLoop<C>) -> ([f64; 4], f64, f64) {
        let dt = 0.01;
        let mut prev = lp.sample(0.0);
        let mut b = [prev.x, prev.x, prev.y, prev.y];
        let (mut max_w, mut max_jump) = (0.0f64, 0.0f64);
        let n = (lp.duration() / dt) as usize;
        for k in 1..n {
            let r = lp.sample(k as f64 * dt);
            let ds = (r.x - prev.x).hypot(r.y - prev.y);
            // Chord of 3 mm at 0.3 m/s: equal to the arc to < 1e-5 m.
            assert!((ds - lp.speed * dt).abs() < 1e-5, "t={}: ds={ds}", r.t);
            b = [b[0].min(r.x), b[1].max(r.x), b[2].min(r.y), b[3].max(r.y)];
            max_w = max_w.max(r.omega.abs());
            max_jump = max_jump.max((r.omega - prev.omega).abs());
            prev = r;
        }
        (b, max_w, max_jump)
    }
}
