//! IPEM calibration of the body-slip model (§4.1.2, Eq. 4.7–4.31):
//! Integrated Prediction Error Minimization [See+13]. Only the start and
//! end poses of each calibration drive are measured; the wheel odometry
//! recorded during the drive is integrated with the slip-aware velocity
//! v_plf(p) (4.28) to a predicted end pose, and p is found by iterated,
//! weighted least squares over the stacked parameter Jacobians of all
//! drives (4.16)–(4.17).
//!
//! - [`drive`]: odometry samples and calibration drives;
//! - [`integration`]: the pose integration (4.23) and the parameter
//!   Jacobian, analytic (4.30) and numeric (4.31), also for one short
//!   segment (online adaption);
//! - [`calibration`]: the campaign fit with its refusals;
//! - [`synthetic`]: a test-support generator of campaigns with known p.

pub mod calibration;
pub mod drive;
pub mod error;
pub mod integration;
pub mod options;
pub mod synthetic;

pub use calibration::{
    calibrate, endpoint_error, validate_drive, wrap_angle, Calibration, DriveFit, IterationStep,
    RANK_TOLERANCE,
};
pub use drive::{odometry_path_length, validate_samples, CalibrationDrive, OdometrySample};
pub use error::IpemError;
pub use integration::{
    integrate_end_pose, numeric_parameter_jacobian, parameter_jacobian,
    parameter_jacobian_with_step, predict_end_pose, propagate, propagate_with_jacobian,
    propagate_with_numeric_jacobian, ParameterJacobian, Pose2, ResampledDrive, ResampledSteps,
    StepInput,
};
pub use options::{IpemOptions, JacobianMethod, DEFAULT_EPSILON};
