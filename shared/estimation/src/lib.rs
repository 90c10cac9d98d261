//! Pose estimation: wheel odometry with IMU yaw rate (v1); slip model and EKF later (4.1).

pub mod odometry_pose;
pub mod pose_between_fixes;

pub use odometry_pose::{
    se2_body_displacement, OdometryPoseConfig, OdometryPoseEstimator, PoseEstimate, YawRateSource,
};
pub use pose_between_fixes::PoseBetweenFixes;
