//! Combined wheeled-mobile-manipulator model, §2.2.3.

pub mod config;
pub mod model;

pub use model::{
    full_dynamics, input_matrix_full, reduced_dynamics, selection_matrix, SteeringConfiguration,
    WmmData, WmmModel, N_PLATFORM, STEERABILITY,
};
