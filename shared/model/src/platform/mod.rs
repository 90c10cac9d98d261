//! Platform model, §2.2.1.

pub mod geometry;

pub use geometry::{PlatformLimits, PlatformModel, N_WHEELS};
