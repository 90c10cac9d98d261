//! The desired platform motion ξ_des, ξ̇_des, ξ̈_des (world frame).

use crate::trajectory::Reference;

/// ξ_des = (x, y, θ) with its first and second time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceMotion {
    /// ξ_des, m, m, rad.
    pub pose: [f64; 3],
    /// ξ̇_des, m/s, m/s, rad/s.
    pub velocity: [f64; 3],
    /// ξ̈_des, m/s², m/s², rad/s².
    pub acceleration: [f64; 3],
}

impl ReferenceMotion {
    /// From a unicycle reference (4.33): ξ̇_des = (v cos θ, v sin θ, ω) and
    /// ξ̈_des = (v̇ cos θ − v ω sin θ, v̇ sin θ + v ω cos θ, ω̇).
    pub fn from_unicycle(r: &Reference, v_dot: f64, omega_dot: f64) -> Self {
        let (s, c) = r.theta.sin_cos();
        Self {
            pose: [r.x, r.y, r.theta],
            velocity: [r.v * c, r.v * s, r.omega],
            acceleration: [
                v_dot * c - r.v * r.omega * s,
                v_dot * s + r.v * r.omega * c,
                omega_dot,
            ],
        }
    }

    /// From a sampler of the reference (a trajectory, or the interpolated
    /// window of the planner) at `t`: v̇ and ω̇ by central differences over
    /// ±`h` (one-sided where the sampler has no value).
    pub fn from_sampler(sample: impl Fn(f64) -> Option<Reference>, t: f64, h: f64) -> Option<Self> {
        let r = sample(t)?;
        let (before, after) = (sample(t - h), sample(t + h));
        let (lo, hi, span) = match (before, after) {
            (Some(a), Some(b)) => (a, b, 2.0 * h),
            (None, Some(b)) => (r, b, h),
            (Some(a), None) => (a, r, h),
            (None, None) => (r, r, 1.0),
        };
        let v_dot = (hi.v - lo.v) / span;
        let omega_dot = (hi.omega - lo.omega) / span;
        Some(Self::from_unicycle(&r, v_dot, omega_dot))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{PlatformTrajectory, Sinusoid, SinusoidConfig};

    #[test]
    fn derivatives_match_finite_differences_of_the_pose() {
        let traj = Sinusoid::new(&SinusoidConfig::default()).unwrap();
        let h = 1e-4;
        for k in 1..40 {
            let t = traj.duration() * k as f64 / 41.0;
            let m = ReferenceMotion::from_sampler(|t| Some(traj.sample(t)), t, 1e-3).unwrap();
            let a = traj.sample(t - h);
            let b = traj.sample(t + h);
            let r = traj.sample(t);
            let fd = [
                (b.x - a.x) / (2.0 * h),
                (b.y - a.y) / (2.0 * h),
                (b.theta - a.theta) / (2.0 * h),
            ];
            for (i, (v, f)) in m.velocity.iter().zip(fd).enumerate() {
                assert!((v - f).abs() < 1e-6, "v[{i}] at t = {t}");
            }
            let fdd = [
                (b.x - 2.0 * r.x + a.x) / (h * h),
                (b.y - 2.0 * r.y + a.y) / (h * h),
            ];
            for (i, (a, f)) in m.acceleration.iter().zip(fdd).enumerate() {
                assert!((a - f).abs() < 1e-4, "a[{i}] at t = {t}: {a} vs {f}");
            }
        }
    }
}
