//! Simulated sensors sampled from the true [`crate::RobotState`]: IMU with
//! AHRS orientation, visual odometry, ground truth (exact or DGPS-like), drive encoders, and the schedule that
//! decides at which 1 kHz tick each one fires.

pub mod encoders;
pub mod ground_truth;
pub mod imu;
pub mod schedule;
pub mod suite;
pub mod visual_odometry;

pub use encoders::{EncoderReading, Encoders};
pub use ground_truth::{quaternion_from_rpy, GroundTruthReading};
pub use imu::{Imu, ImuReading};
pub use schedule::fires_at_tick;
pub use suite::{SensorOutputs, SensorSuite};
pub use visual_odometry::{VisualOdometry, VoReading};
