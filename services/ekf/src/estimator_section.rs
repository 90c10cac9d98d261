//! `[estimator]` of a scenario: the pose estimator.

use etna_estimation::odometry_pose::OdometryPoseConfig;
use serde::Deserialize;

/// `[estimator]`: publication rate, gyro use and the odometry noise model.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSection {
    /// Publication rate of the pose, Hz (divides 1000).
    pub rate_hz: u32,
    /// Use the IMU yaw rate when one is fresh.
    pub use_gyro: bool,
    /// Noise model of the odometry integration.
    pub odometry: OdometryPoseConfig,
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            rate_hz: 100,
            use_gyro: true,
            odometry: OdometryPoseConfig::default(),
        }
    }
}
