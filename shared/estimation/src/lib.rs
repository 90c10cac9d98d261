//! Pose estimation: wheel odometry with IMU yaw rate (v1), IPEM calibration of
//! the body-slip model (§4.1.2); EKF later (4.1).

pub mod ipem;
pub mod odometry_pose;
pub mod pose_between_fixes;

pub use odometry_pose::{
    se2_body_displacement, OdometryPoseConfig, OdometryPoseEstimator, PoseEstimate, YawRateSource,
};
pub use pose_between_fixes::PoseBetweenFixes;
