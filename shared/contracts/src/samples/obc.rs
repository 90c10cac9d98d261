//! Samples of the on-board-computer side (`etna/obc/*`).

use crate::sample::{RangeCheck, SampleError};
use crate::{sample, MAX_ARM_JOINTS, TRAJECTORY_POINTS};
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

/// Arm controller of [`ArmModeCmd::mode`] and [`crate::ArmStatus::mode`].
pub mod arm_control_mode {
    /// Joint hold: PD with gravity compensation around the pose at the switch.
    pub const HOLD: u32 = 0;
    /// Joint-space tracking of `etna/obc/arm_reference` (GTC, Eq. 3.95).
    pub const GTC: u32 = 1;
    /// Whole-body Cartesian impedance (§3.2).
    pub const WHOLE_BODY: u32 = 2;
    /// Whole-body passivity-based tracking with implicit steering (§3.3).
    pub const WHOLE_BODY_TRACKING: u32 = 3;
    /// Largest valid mode.
    pub const MAX: u32 = WHOLE_BODY_TRACKING;
    /// The mode's name, as in the scenario and the CLI.
    pub fn name(mode: u32) -> &'static str {
        match mode {
            HOLD => "hold",
            GTC => "gtc",
            WHOLE_BODY => "whole_body",
            WHOLE_BODY_TRACKING => "whole_body_tracking",
            _ => "invalid",
        }
    }
}

/// Meaning of [`ArmReference::ee_pose_valid`].
pub mod ee_reference {
    /// No end-effector reference.
    pub const NONE: u32 = 0;
    /// `ee_pose` is a world-frame pose (x, y, z, roll, pitch, yaw).
    pub const WORLD_POSE: u32 = 1;
    /// The end-effector trajectory of the whole-body tracking mode (§3.3):
    /// `ee_pose` is the offset Δx from the end-effector pose at the switch
    /// into the mode in task coordinates (x, y, z, ψ, θ, ϕ) (yaw-pitch-roll),
    /// with `ee_velocity` = Δẋ, `ee_acceleration` = Δẍ, and `t` the time
    /// since the OBC saw the mode start.
    pub const TASK_OFFSET: u32 = 2;
}

sample! {
    /// Desired arm motion at one instant (OBC → RTC): the joint-space
    /// reference η_des, η̇_des, η̈_des of the GTC (3.95), and an
    /// end-effector reference ([`ee_reference`]).
    pub struct ArmReference = "etna.ArmReference", size 408 {
        /// Number of valid joints (≤ 8).
        n_joints: u32 => "",
        /// [`ee_reference`]: what `ee_pose` holds (0 nothing).
        ee_pose_valid: u32 => "",
        /// Time the reference is for: since the run started, or, for a
        /// task offset, since the tracking mode started.
        t: f64 => "s",
        /// η_des.
        q: [f64; MAX_ARM_JOINTS] => "rad",
        /// η̇_des.
        qd: [f64; MAX_ARM_JOINTS] => "rad/s",
        /// η̈_des.
        qdd: [f64; MAX_ARM_JOINTS] => "rad/s^2",
        /// β(t) ≥ 0 of H_m = (α + β(t)) M_m, Eq. (3.114).
        beta: f64 => "1/s",
        /// Desired end-effector pose or task offset, see [`ee_reference`].
        ee_pose: [f64; 6] => "m, rad",
        /// Rate of the task offset (task coordinates).
        ee_velocity: [f64; 6] => "m/s, rad/s",
        /// Second derivative of the task offset.
        ee_acceleration: [f64; 6] => "m/s^2, rad/s^2",
        /// 1 once the end-effector trajectory has stopped (end of trajectory, §3.3.3).
        ee_stopped: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
    }
}

sample! {
    /// Run-time switch of the arm controller ([`arm_control_mode`]). A new
    /// `request_id` is a new request; the arm loop answers each once (applied
    /// or refused, see [`crate::ArmStatus`]).
    pub struct ArmModeCmd = "etna.ArmModeCmd", size 48 {
        /// Requested mode, 0…2.
        mode: u32 => "",
        /// Identifier of the request, > 0, increasing.
        request_id: u32 => "",
    }
}

impl RangeCheck for ArmReference {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.n_joints as usize > MAX_ARM_JOINTS
            || self.ee_pose_valid > ee_reference::TASK_OFFSET
            || self.ee_stopped > 1
        {
            return Err(SampleError {
                type_name: "etna.ArmReference",
                field: "n_joints",
                reason: format!(
                    "n_joints {} (≤ {MAX_ARM_JOINTS}) / ee_pose_valid {} (0…2) / ee_stopped {} \
                     (0 or 1) out of range",
                    self.n_joints, self.ee_pose_valid, self.ee_stopped
                ),
            });
        }
        Ok(())
    }
}

impl RangeCheck for ArmModeCmd {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.mode > arm_control_mode::MAX {
            return Err(SampleError {
                type_name: "etna.ArmModeCmd",
                field: "mode",
                reason: format!(
                    "mode {} is not 0 (hold), 1 (gtc) or 2 (whole_body)",
                    self.mode
                ),
            });
        }
        Ok(())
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
