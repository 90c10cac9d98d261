//! Samples of the on-board-computer side (`etna/obc/*`).

use crate::sample::{RangeCheck, SampleError};
use crate::{sample, TRAJECTORY_POINTS};
use iceoryx2::prelude::ZeroCopySend;

sample! {
    /// Commanded body velocity v_plf,cmd, Eq. (2.2), (4.45).
    pub struct VelocityCmd = "etna.VelocityCmd", size 64 {
        /// (v_x, v_y, ω) in the body frame.
        velocity: [f64; 3] => "m/s, m/s, rad/s",
    }
}

sample! {
    /// Estimated platform pose ξ, Eq. (2.1), with body velocity.
    pub struct Pose = "etna.Pose", size 224 {
        /// (x, y, θ) in the world frame.
        pose: [f64; 3] => "m, m, rad",
        /// (v_x, v_y, ω) in the body frame.
        velocity: [f64; 3] => "m/s, m/s, rad/s",
        /// Covariance of (x, y, θ), row-major 3×3.
        covariance: [f64; 9] => "m^2, rad^2",
        /// Residual norm of the wheel-odometry least squares, Eq. (2.9).
        odometry_residual: f64 => "m/s",
        /// Height z in the world frame.
        position_z: f64 => "m",
        /// Attitude (roll, pitch, yaw θ), Z-Y-X Euler angles.
        attitude_rpy: [f64; 3] => "rad",
        /// Variances of the body velocity (v_x, v_y, ω).
        velocity_variance: [f64; 3] => "m^2/s^2, m^2/s^2, rad^2/s^2",
    }
}

sample! {
    /// A window of the reference trajectory: TRAJECTORY_POINTS samples at fixed spacing.
    pub struct Trajectory = "etna.Trajectory", size 2632 {
        /// Identifier of the trajectory (changes when a new one is loaded).
        trajectory_id: u32 => "",
        /// Number of valid points (≤ 64).
        n_points: u32 => "",
        /// Spacing of the points.
        dt: f64 => "s",
        /// Time of the first point since trajectory start.
        t0: f64 => "s",
        /// 1 once the window reaches the end of the trajectory.
        finished: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
        /// x_des in the world frame.
        x: [f64; TRAJECTORY_POINTS] => "m",
        /// y_des in the world frame.
        y: [f64; TRAJECTORY_POINTS] => "m",
        /// θ_des.
        theta: [f64; TRAJECTORY_POINTS] => "rad",
        /// v_x,des.
        v: [f64; TRAJECTORY_POINTS] => "m/s",
        /// ω_des.
        omega: [f64; TRAJECTORY_POINTS] => "rad/s",
    }
}

sample! {
    /// Tracking controller status: reference, errors (4.34) and inputs
    /// (4.44)–(4.45), and the reference clock (τ, s) the reference was taken at.
    pub struct TrackingStatus = "etna.TrackingStatus", size 152 {
        /// ξ_des = (x, y, θ).
        reference: [f64; 3] => "m, m, rad",
        /// Body-frame error ᵇξ̃, Eq. (4.34).
        error_body: [f64; 3] => "m, m, rad",
        /// u_nlc = (v_x, ω), Eq. (4.44).
        u_nlc: [f64; 2] => "m/s, rad/s",
        /// u_cmd = (v_x, ω), Eq. (4.45).
        u_cmd: [f64; 2] => "m/s, rad/s",
        /// v_x,des.
        v_des: f64 => "m/s",
        /// ω_des.
        omega_des: f64 => "rad/s",
        /// Reference time τ: ξ_des = ξ_des(τ) (the scenario time when pre-steering
        /// and reference time scaling are off).
        reference_time: f64 => "s",
        /// Time scaling s = dτ/dt of the last step: 0 while the reference is held.
        time_scaling: f64 => "",
    }
}

impl RangeCheck for VelocityCmd {}
impl RangeCheck for Pose {}
impl RangeCheck for TrackingStatus {}

impl RangeCheck for Trajectory {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.n_points as usize > TRAJECTORY_POINTS || self.dt <= 0.0 {
            return Err(SampleError {
                type_name: "etna.Trajectory",
                field: "n_points",
                reason: format!("n_points {} / dt {} out of range", self.n_points, self.dt),
            });
        }
        Ok(())
    }
}
