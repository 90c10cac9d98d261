//! hal_sim: simulated LRU hardware behind the `etna/hal/*` contract. The
//! simulation cores are plain structs behind [`simulator::RobotSimulator`];
//! [`SimHardware`] presents them to the generic HAL (`etna_hal::HalNode`),
//! which applies every HAL-boundary rule.

pub mod config;
pub mod hardware;
pub mod kinematic;
pub mod physics;
pub mod sensors;
pub mod simulator;

pub use hardware::SimHardware;
pub use simulator::{ActuatorCommand, RobotSimulator, RobotState, WheelMode, MAX_ARM_JOINTS};

use etna_hal::{CommandLimits, HalNode};

/// The simulated HAL process core.
pub type SimHal = HalNode<SimHardware>;

/// Builds the simulation core the configuration selects.
pub fn build_simulator(
    platform: &etna_model::PlatformModel,
    config: &config::SimConfig,
) -> Result<Box<dyn RobotSimulator>, String> {
    match config.kind {
        config::SimulatorKind::Kinematic => kinematic::KinematicSim::from_config(platform, config)
            .map(|s| Box::new(s) as Box<dyn RobotSimulator>),
        config::SimulatorKind::Physics => {
            physics::PhysicsSim::new(platform, config, std::path::Path::new("[simulator]"))
                .map(|s| Box::new(s) as Box<dyn RobotSimulator>)
                .map_err(|e| e.to_string())
        }
    }
}

/// The HAL over the simulator of `config` for `ticks` ticks: commands
/// clipped to Table 2.2 of `platform` and the arm torque limits of `config`.
pub fn hal_node(
    platform: &etna_model::PlatformModel,
    config: &config::SimConfig,
    ticks: u64,
) -> Result<SimHal, String> {
    let sim = build_simulator(platform, config)?;
    let arm_joints = sim.state().arm_joints.min(config.arm.torque_limits.len());
    let limits = CommandLimits::new(platform, &config.arm.torque_limits[..arm_joints]);
    HalNode::new(SimHardware::new(sim, config), limits, ticks).map_err(|e| e.to_string())
}
