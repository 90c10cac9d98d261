//! Wheel slip on body level, §4.1: the six-parameter model (4.2) in the
//! instantaneous driving frame (4.3)–(4.6), its influence matrix (4.29),
//! slip-aware wheel odometry (4.1)/(4.28), the steering offset of the
//! elastic spokes (Fig. 4.5 b), and a least-squares fit for when the true
//! body velocity is known. The endpoint-only calibration (IPEM, 4.7–4.31)
//! is `etna_estimation::ipem`.

pub mod body_slip;
pub mod driving_frame;
pub mod fit;
pub mod params;
pub mod slip_aware_odometry;
pub mod steering_offset;

pub use body_slip::{
    body_slip, body_slip_of, influence_matrix, DrivingState, InfluenceMatrix, SlipObservation,
};
pub use driving_frame::{
    rotation_x, rotation_z, Attitude, DrivingFrame, ForceRatios, STANDSTILL_SPEED,
};
pub use fit::{SlipFit, SlipFitResult};
pub use params::{BodySlipParams, N_SLIP_PARAMS, PARAMETER_MEANINGS, PARAMETER_NAMES, TABLE_4_1};
pub use slip_aware_odometry::{body_influence_matrix, slip_aware_velocity, slip_velocity};
pub use steering_offset::SteeringOffsetConfig;
