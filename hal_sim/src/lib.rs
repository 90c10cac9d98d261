//! hal_sim: simulated LRU hardware behind the `etna/hal/*` contract. The
//! simulation cores are plain structs behind [`simulator::RobotSimulator`];
//! the HAL node maps contract samples in and out.

pub mod config;
pub mod kinematic;
pub mod node;
pub mod physics;
pub mod sensors;
pub mod simulator;

pub use simulator::{ActuatorCommand, RobotSimulator, RobotState, WheelMode, MAX_ARM_JOINTS};

/// Builds the simulation core the configuration selects.
pub fn build_simulator(
    platform: &etna_model::PlatformModel,
    config: &config::SimConfig,
) -> Result<Box<dyn RobotSimulator>, String> {
    match config.kind {
        config::SimulatorKind::Kinematic => {
            Ok(Box::new(kinematic::KinematicSim::new(platform, config)))
        }
        config::SimulatorKind::Physics => {
            physics::PhysicsSim::new(platform, config, std::path::Path::new("[simulator]"))
                .map(|s| Box::new(s) as Box<dyn RobotSimulator>)
                .map_err(|e| e.to_string())
        }
    }
}
