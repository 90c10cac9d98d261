//! etna-hal: the generic half of the HAL process.
//!
//! [`HalNode`] maps the `etna/hal/*` contract onto any [`Hardware`] and
//! keeps every HAL-boundary rule in one place, so that the simulator
//! (`hal_sim`) and a real hardware adapter share them and their tests:
//!
//! - a stale or missing command puts that actuator in its safe state
//!   (wheels at zero speed, steering held where it is measured, arm brakes);
//! - commands are clipped to the limits of Table 2.2 ([`CommandLimits`]);
//! - commands with non-finite values are refused (safe state, counted);
//! - a hardware read/write error goes through [`Hardware::on_error`] into a
//!   latched fault: safe commands only, state flagged `FAULT | SAFE_STATE`;
//! - [`HalCounters`] counts each of these for the diagnostics.
//!
//! The hardware side implements only [`Hardware`], whose lifecycle follows
//! ros2_control's hardware component: configure → activate → read/write each
//! tick → deactivate, and on_error.

pub mod command;
pub mod contract;
pub mod counters;
pub mod hardware;
pub mod limits;
pub mod node;

pub use command::{ActuatorCommand, WheelMode};
pub use counters::HalCounters;
pub use hardware::{
    ArmMeasurement, Cycle, GroundTruthMeasurement, Hardware, HardwareError, HardwareInfo,
    HardwareStage, HardwareState, ImuMeasurement, PlatformMeasurement, VoMeasurement,
};
pub use limits::CommandLimits;
pub use node::{HalNode, Lifecycle, COMMAND_TIMEOUT_TICKS};
