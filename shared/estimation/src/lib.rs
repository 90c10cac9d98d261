//! Pose estimation (§4.1): the pose EKF of Fig. 4.1, online slip-parameter
//! adaption (See+13 style), and the wheel-odometry pose integrators.

pub mod ekf;
pub mod odometry_pose;
pub mod pose_between_fixes;
pub mod slip_adaption;

pub use odometry_pose::{
    se2_body_displacement, OdometryPoseConfig, OdometryPoseEstimator, PoseEstimate, YawRateSource,
};
pub use pose_between_fixes::PoseBetweenFixes;
