//! Whole-body passivity-based tracking control with implicit steering,
//! §3.3.2–3.3.3: the end effector tracks a task-space trajectory while the
//! platform's steering (β, κ) follows from the task-space kinematic
//! stability condition.
//!
//! So far: the kinematic stability condition (3.79)–(3.80) and its locked
//! form at the end of the trajectory ([`kinematic_stability`]).

pub mod kinematic_stability;

pub use kinematic_stability::{
    SingularTask, TaskKinematicGains, TaskKinematicInput, TaskKinematicReference,
    TaskKinematicStability,
};
