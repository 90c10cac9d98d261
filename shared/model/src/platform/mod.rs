//! Platform model, §2.2.1.

pub mod constraints;
pub mod geometry;
pub mod wrench;

pub use geometry::{PlatformLimits, PlatformModel, N_WHEELS};
pub mod odometry;
pub mod velocity_kinematics;
pub use odometry::{OdometryEstimate, WheelOdometry};
pub use velocity_kinematics::{
    body_velocity, steering_parameters, wheel_steering, wheel_steering_from_parameters,
    wheel_velocities, BodyVelocity, MotionMode, SteeringParameters, WheelSteering, WheelVelocity,
};
