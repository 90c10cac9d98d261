//! hal_sim: simulated LRU hardware behind the `etna/hal/*` contract. The
//! simulation cores are plain structs behind [`simulator::RobotSimulator`];
//! the HAL node maps contract samples in and out.

pub mod config;
pub mod kinematic;
pub mod sensors;
pub mod simulator;

pub use simulator::{ActuatorCommand, RobotSimulator, RobotState, WheelMode, MAX_ARM_JOINTS};
