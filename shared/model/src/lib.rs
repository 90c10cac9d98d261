//! etna-model: platform kinematics (§2.2.1), arm dynamics from URDF (§2.2.2),
//! the combined wheeled-mobile-manipulator model (§2.2.3) and the task space
//! (§2.2.4). Pinocchio-style: immutable models built once, preallocated data,
//! algorithms as functions over both, no allocation in the cycle.

pub mod angle;
pub mod arm;
pub mod gravity;
pub mod platform;
pub mod slip;
pub mod task;
pub mod wmm;

pub use gravity::STANDARD_GRAVITY;
pub use platform::{PlatformModel, N_WHEELS};
