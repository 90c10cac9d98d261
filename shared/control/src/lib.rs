//! Pure controllers of the platform and the arm: steering position loop and
//! wheel velocity interface (§2.1.4, §2.2.1), Kanayama NLC (§4.2.1), joint
//! PD for the arm, the generalized tracking controller of the arm (§3.4), the
//! whole-body Cartesian impedance controller with QP redundancy resolution (§3.2), the linear MPC on the NLC (§4.2.1), and platform
//! reference trajectories.
//!
//! Everything here is a plain struct with a step-style method: no IO and no
//! heap allocation in the cycle (trajectories allocate when they are built).

pub mod allocation;
pub mod arm_pd;
pub mod arm_reference;
pub mod arm_section;
pub mod drive_friction;
pub mod gtc;
pub mod mpc;
pub mod nlc;
pub mod parameter;
pub mod platform_impedance;
pub mod platform_tracking;
pub mod slip_compensation;
pub mod steering;
pub mod tracking_controller;
pub mod trajectory;
pub mod velocity_profile;
pub mod wheel_velocity;
pub mod whole_body;
pub mod whole_body_tracking;
pub mod yaw_rate_limit;

pub use arm_pd::{JointPd, JointPdConfig, JointPdOutput, JACO2_JOINTS};
pub use nlc::{body_frame_error, KanayamaNlc, NlcConfig, NlcOutput};
pub use parameter::InvalidParameter;
pub use steering::{
    select_steering_candidate, SteeringCommand, SteeringLoopConfig, SteeringOutput,
    SteeringPositionLoop,
};
pub use trajectory::{
    PlatformTrajectory, Reference, Trajectory, TrajectoryConfig, TrajectoryError,
};
pub use wheel_velocity::{WheelVelocityInterface, WheelVelocityOutput};
