//! Whole-body passivity-based tracking control with implicit steering,
//! §3.3.2–3.3.3: the end effector tracks a task-space trajectory while the
//! platform's steering (β, κ) follows from the task-space kinematic
//! stability condition.
//!
//! * [`kinematic_stability`]: (3.79)–(3.80) with joints 4–6 as null-space
//!   coordinates, its locked form at the end of the trajectory, and the
//!   rates of the solution along the measured motion;
//! * [`controller`]: the torque law (3.74)–(3.75) over the reduced WMM
//!   dynamics, the damping by double diagonalisation, the storage function
//!   (3.76) and the two end-of-trajectory variants;
//! * [`steering_reference`]: the steering rate limit of Table 2.2 and the
//!   0.5 m/s limit while the steering is inconsistent (Remark 1);
//! * [`trajectory`]: the end-effector trajectory (ramp plus periodic part,
//!   Exp. 3.7's reconstruction), validated at load;
//! * [`config`]: the gains of Table 3.1;
//! * [`section`]: `[arm.whole_body_tracking]` of a scenario.

pub mod config;
pub mod controller;
pub mod kinematic_stability;
pub mod section;
pub mod steering_reference;
pub mod trajectory;

pub use config::{EndOfTrajectory, WholeBodyTrackingConfig};
pub use controller::{
    TrackingDesired, TrackingOutcome, TrackingState, TrackingStorage, WholeBodyTracking,
    WholeBodyTrackingWorkspace,
};
pub use kinematic_stability::{
    SingularTask, TaskKinematicGains, TaskKinematicInput, TaskKinematicMotion, TaskKinematicRates,
    TaskKinematicReference, TaskKinematicStability,
};
pub use section::{PlatformInterface, TrajectorySource, WholeBodyTrackingSection};
pub use steering_reference::{
    LimitedSteeringReference, SteeringReferenceGenerator, SteeringReferenceLimits,
};
pub use trajectory::{
    StreamedSampleFault, TaskTrajectory, TaskTrajectoryConfig, TaskTrajectorySample,
};
