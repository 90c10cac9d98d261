//! hal_sim v1: the kinematic platform core.
//!
//! The drives are modelled as the thesis describes their low-level loops
//! (§2.1.1): position-controlled steering saturated at the Table 2.2 rate,
//! velocity- or torque-controlled propulsion. The platform then moves with
//! the body velocity that best explains the wheel contact velocities
//! (least squares on Eq. (2.9)) on flat ground; there are no forces, so an
//! inconsistent steering configuration yields a compromise motion (as if the
//! wheels skid) instead of internal tensions. A terrain lends the body its
//! attitude and height ([`terrain_pose`]); `[simulator.body_slip]` injects
//! the exact body slip of Eq. (4.2).

pub mod body_motion;
pub mod sim;
pub mod steering_drive;
pub mod terrain_pose;
pub mod wheel_drive;

pub use body_motion::{integrate_se2, BodyVelocityFit, ContactVelocityFit};
pub use sim::KinematicSim;
pub use steering_drive::SteeringDrive;
pub use terrain_pose::{KinematicTerrain, TerrainPose};
pub use wheel_drive::{WheelDrive, WheelStep};

#[cfg(test)]
mod sim_tests;
