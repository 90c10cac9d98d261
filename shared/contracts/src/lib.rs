//! etna contracts: every sample that crosses a process boundary, the service
//! names and their quality of service. Nothing else is shared between processes.
//!
//! Every sample is `#[repr(C)]`, fixed-size, zero-copy (`ZeroCopySend`),
//! starts with a [`Header`], documents the SI unit of each field, describes
//! itself as JSON schema (the recorder writes it) and validates itself
//! ([`Sample::validate`]) when it is received.

pub mod field;
pub mod header;
pub mod ids;
pub mod json_read;
pub mod sample;
pub mod samples;
pub mod services;
pub mod tick;

pub use field::FixedName;
pub use header::{flags, Header};
pub use ids::SourceId;
pub use sample::{RangeCheck, Sample, SampleError};
pub use samples::diag::{Diag, LockstepAck};
pub use samples::estimation::{slip_flags, EkfStatus, SlipEstimate, EKF_INPUTS};
pub use samples::hal::{
    arm_mode, drive_mode, ArmCmd, ArmState, BogieAngle, GroundTruth, HalResetCmd, Imu,
    PlatformState, SteeringCmd, VisualOdometry, WheelCmd, MAX_BOGIE_ANGLE,
};
pub use samples::lbmpc::{lbmpc_flags, lbmpc_mode, LbmpcModeCmd, LbmpcStatus, LBMPC_HORIZON};
pub use samples::nn::{NnReloadCmd, NnRequest, NnResponse};
pub use samples::obc::{
    arm_control_mode, ee_reference, ArmModeCmd, ArmReference, Pose, TrackingStatus, Trajectory,
    VelocityCmd,
};
pub use samples::rtc::{
    arm_outcome, arm_refusal, steering_drive, tracking_outcome, tracking_steering,
    whole_body_outcome, wrench_kind, ArmStatus, PlatformWrench, SteeringRef, SteeringStatus,
    WholeBodyStatus, WholeBodyTrackingStatus, WHOLE_BODY_NV,
};

/// Number of wheels of the LRU platform.
pub const N_WHEELS: usize = 4;
/// Capacity of the arm joint arrays (the Jaco2 uses 6).
pub const MAX_ARM_JOINTS: usize = 8;
/// Points per trajectory window.
pub const TRAJECTORY_POINTS: usize = 64;
pub use tick::{
    period_ticks, rate_divides_tick_rate, seconds_from_ticks, ticks_from_seconds, TICK_NS,
    TICK_RATE_HZ, TICK_S,
};
