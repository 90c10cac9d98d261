//! The pose EKF of Fig. 4.1 (§4.1): IMU prediction with gyro and
//! accelerometer bias states, fused with the slip-aware wheel-odometry
//! velocity (Eq. 4.1), visual-odometry pose deltas, the IMU's attitude and
//! optionally absolute pose fixes; per-input noise, masks, Mahalanobis gates
//! and timeouts, the Joseph form, a two-D mode and velocity-scaled process
//! noise as robot_localization offers them.

pub mod chi_square;
pub mod config;
pub mod covariance;
pub mod filter;
pub mod model;
pub mod state;

pub use chi_square::{chi_square_cdf, chi_square_quantile};
pub use config::{
    AbsolutePoseInputConfig, AbsolutePoseMode, Component, EkfConfig, EkfConfigError,
    ImuInputConfig, InitialStdConfig, ProcessNoiseConfig, VoInputConfig, WheelOdometryInputConfig,
};
pub use filter::{InputStats, Outcome, PoseEkf, RelativeMotionMeasurement};
pub use model::{EkfModel, Input, InputModel, N_INPUTS};
pub use state::{ErrorCovariance, NominalState, N_ERROR};

#[cfg(test)]
mod tests;
