//! Platform reference trajectories ξ_des(t) with feed-forward (v_x,des, ω_des)
//! for the tracking controllers (§4.2, §3.3.4), and the fixed-size window
//! helpers used to ship them between processes.
//!
//! Every trajectory is sampled by time since its start. Before the start it
//! returns the first pose, after [`PlatformTrajectory::duration`] the last
//! pose, both with zero velocity (a finished trajectory asks the robot to
//! stand still where it ended). θ is continuous (not wrapped), so a window of
//! samples can be interpolated and differentiated without jumps.

mod circle;
mod closed_curve;
mod config;
mod csv;
mod figure_eight;
mod peanut;
mod reference_clock;
mod sinusoid;
mod strange_eight;
mod window;
mod x_profile;

pub use circle::Circle;
pub use closed_curve::{ArcLengthLoop, ClosedCurve};
pub use config::{Trajectory, TrajectoryConfig};
pub use csv::{CsvLimits, CsvTrajectory, TrajectoryError};
pub use figure_eight::{FigureEight, FigureEightConfig, FigureEightStart};
pub use peanut::{Peanut, PeanutConfig};
pub use reference_clock::{ReferenceClock, ReferenceClockOptions, ReferenceTime, SteeringGate};
pub use sinusoid::{Sinusoid, SinusoidConfig};
pub use strange_eight::{StrangeEight, StrangeEightConfig};
pub use window::{fill_window, interpolate_window, WindowFill, WindowMut, WindowRef};
pub use x_profile::{XProfile, MAX_RAMP_SPEED};

/// One reference sample: ξ_des = (x, y, θ) in the world frame and the
/// unicycle inputs (v_x,des, ω_des) of (4.33) that move along it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Time since trajectory start, s.
    pub t: f64,
    /// x_des, m.
    pub x: f64,
    /// y_des, m.
    pub y: f64,
    /// θ_des, rad (continuous).
    pub theta: f64,
    /// v_x,des, m/s (tangential speed).
    pub v: f64,
    /// ω_des, rad/s.
    pub omega: f64,
}

impl Reference {
    /// The same pose at time `t` with zero velocity.
    pub fn at_rest(&self, t: f64) -> Self {
        Self {
            t,
            v: 0.0,
            omega: 0.0,
            ..*self
        }
    }
}

/// A platform trajectory: pure, allocation-free sampling.
pub trait PlatformTrajectory {
    /// The reference at time `t` since the start, s.
    fn sample(&self, t: f64) -> Reference;
    /// Length in time, s; the pose is held afterwards.
    fn duration(&self) -> f64;
}

#[cfg(test)]
pub(crate) mod test_support {
    use super::*;

    /// Checks that (v, ω) are the derivatives of the sampled pose (central differences).
    pub fn assert_feed_forward_consistent(traj: &dyn PlatformTrajectory, tol: f64) {
        let h = 1e-4;
        let n = 400;
        for k in 1..n {
            let t = traj.duration() * k as f64 / n as f64;
            let a = traj.sample(t - h);
            let b = traj.sample(t + h);
            let r = traj.sample(t);
            let dx = (b.x - a.x) / (2.0 * h);
            let dy = (b.y - a.y) / (2.0 * h);
            let dth = (b.theta - a.theta) / (2.0 * h);
            let along = dx * r.theta.cos() + dy * r.theta.sin();
            let across = -dx * r.theta.sin() + dy * r.theta.cos();
            assert!((along - r.v).abs() < tol, "t={t}: v {along} vs {}", r.v);
            assert!(across.abs() < tol, "t={t}: lateral velocity {across}");
            assert!((dth - r.omega).abs() < tol, "t={t}: ω {dth} vs {}", r.omega);
        }
    }
}
