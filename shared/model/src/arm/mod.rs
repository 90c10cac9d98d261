//! Serial/tree robot arm from URDF (§2.2.2): immutable [`ArmModel`],
//! preallocated [`ArmData`], and allocation-free algorithms over both
//! (forward kinematics, frame Jacobians, RNEA, CRBA, Coriolis matrix,
//! gravity), in the style of Pinocchio.

pub mod data;
pub mod dynamics;
pub mod kinematics;
pub mod model;
pub mod spatial;
pub mod urdf;

pub use crate::STANDARD_GRAVITY;
pub use data::ArmData;
pub use dynamics::{coriolis_matrix, crba, gravity, nonlinear_effects, rnea};
pub use kinematics::{
    forward_kinematics, frame_acceleration_bias, frame_jacobian, frame_jacobian_time_variation,
    frame_placement, frame_velocity, update_frame_placements,
};
pub use model::{ArmModel, Frame, FrameId, Joint, JointKind, JointLimits};
pub use spatial::{Force, Inertia, Motion, Pose};
pub use urdf::{check_urdf, jaco2};
