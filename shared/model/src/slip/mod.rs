//! Wheel slip models, §4.1.

pub mod body_slip;

pub use body_slip::{
    body_slip, to_driving_frame, DrivingState, SlipFit, SlipFitResult, SlipObservation, TABLE_4_1,
};
