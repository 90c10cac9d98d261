//! Standard gravity: the one value every model, simulator and evaluation of
//! etna uses (arm gravity torques g(q) of Eq. (2.25), the simulated chassis,
//! the IMU's specific force, slope estimates).

/// Magnitude of gravity along −z of the world (and of a fixed arm base), m/s².
///
/// 9.81 rather than the ISO 9.80665: it is Pinocchio's default
/// (`Model::gravity981`), with which the regression values of
/// robot-parameters.md were computed, so the arm model meets them exactly.
pub const STANDARD_GRAVITY: f64 = 9.81;
