//! The hardware seam: what a simulator or a real robot implements.
//!
//! The lifecycle is ros2_control's hardware component
//! (`hardware_interface::SystemInterface`): [`Hardware::configure`] and
//! [`Hardware::activate`] before tick 0, then per tick [`Hardware::write`]
//! of a validated command and [`Hardware::read`] of the measurements, and
//! [`Hardware::deactivate`] at the end. A read or write error goes to
//! [`Hardware::on_error`], which must bring the actuators into their safe
//! state. [`crate::HalNode`] drives every transition; an implementation
//! applies no HAL-boundary rule of its own.

use crate::command::ActuatorCommand;
use etna_contracts::{MAX_ARM_JOINTS, N_WHEELS};
use std::borrow::Cow;
use std::fmt;

/// What the hardware reports about itself at [`Hardware::configure`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HardwareInfo {
    /// Process name in graphs and diagnostics (e.g. `hal_sim`).
    pub name: &'static str,
    /// `true` for a simulator: every sample carries `flags::SIMULATED`.
    pub simulated: bool,
    /// Arm joints the hardware drives (0: no arm); must match the limits.
    pub arm_joints: usize,
}

/// Timing of one HAL cycle as the hardware sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cycle {
    /// HAL tick of this cycle.
    pub tick: u64,
    /// Period the written command acts over, s (`etna_contracts::TICK_S`).
    pub period_s: f64,
}

/// Platform drive measurements (every tick).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlatformMeasurement {
    /// Steering angles φ_i as the steering encoders measure them, rad.
    pub steering_angle: [f64; N_WHEELS],
    /// Steering rates, rad/s.
    pub steering_rate: [f64; N_WHEELS],
    /// Wheel angles (unwrapped) as the wheel encoders measure them, rad.
    pub wheel_angle: [f64; N_WHEELS],
    /// Wheel speeds ω_w,i, rad/s.
    pub wheel_speed: [f64; N_WHEELS],
    /// Propulsion motor currents, A.
    pub wheel_current: [f64; N_WHEELS],
    /// Wheel torque as the drive estimates it from the current, N m.
    pub wheel_torque: [f64; N_WHEELS],
    /// Bogie angles (front, rear), rad.
    pub bogie_angle: [f64; 2],
}

/// Arm joint measurements (every tick).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmMeasurement {
    /// Joints measured (first entries of the arrays).
    pub joints: usize,
    /// Joint positions, rad.
    pub q: [f64; MAX_ARM_JOINTS],
    /// Joint velocities, rad/s.
    pub qd: [f64; MAX_ARM_JOINTS],
    /// Joint torques applied, N m.
    pub tau: [f64; MAX_ARM_JOINTS],
    /// End-effector wrench (f, m) from a wrist force/torque sensor,
    /// world-aligned axes, N and N m; `None` without one.
    pub ee_wrench: Option<[f64; 6]>,
}

/// One IMU sample (body frame).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuMeasurement {
    /// Angular velocity, rad/s.
    pub angular_velocity: [f64; 3],
    /// Specific force, m/s².
    pub linear_acceleration: [f64; 3],
    /// Orientation (roll, pitch, yaw), rad.
    pub orientation_rpy: [f64; 3],
}

/// One visual-odometry increment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VoMeasurement {
    /// Ticks between the two frames of the increment.
    pub interval_ticks: u64,
    /// Translation in the body frame of the interval start, m.
    pub delta_position: [f64; 3],
    /// Rotation over the interval (roll, pitch, yaw of R_startᵀ R_end), rad.
    pub delta_rpy: [f64; 3],
    /// Variances of (dx, dy, dz, droll, dpitch, dyaw), m², rad².
    pub variance: [f64; 6],
    /// `false` if the tracker lost the features.
    pub valid: bool,
}

/// One ground-truth pose (simulator, or motion capture).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GroundTruthMeasurement {
    /// Position in the world frame, m.
    pub position: [f64; 3],
    /// Orientation (roll, pitch, yaw), rad.
    pub orientation_rpy: [f64; 3],
    /// Orientation quaternion (x, y, z, w).
    pub orientation_xyzw: [f64; 4],
    /// Body velocity (v_x, v_y, ω), Eq. (2.3).
    pub body_velocity: [f64; 3],
}

/// Everything [`Hardware::read`] measured at one tick, in SI units and
/// hardware-agnostic form. The HAL clears the optional samples before each
/// read; the hardware sets those that arrived at this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HardwareState {
    /// Platform drives.
    pub platform: PlatformMeasurement,
    /// Arm joints.
    pub arm: ArmMeasurement,
    /// IMU sample of this tick, if one arrived.
    pub imu: Option<ImuMeasurement>,
    /// Visual-odometry increment of this tick, if one arrived.
    pub vo: Option<VoMeasurement>,
    /// Ground truth of this tick, if the hardware has any.
    pub ground_truth: Option<GroundTruthMeasurement>,
}

/// Lifecycle call that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HardwareStage {
    /// [`Hardware::configure`].
    Configure,
    /// [`Hardware::activate`].
    Activate,
    /// [`Hardware::read`].
    Read,
    /// [`Hardware::write`].
    Write,
    /// [`Hardware::deactivate`].
    Deactivate,
    /// [`Hardware::on_error`] itself.
    OnError,
    /// [`Hardware::reset`].
    Reset,
}

/// A failed lifecycle call. In the cycle (read/write) the reason should be
/// a `&'static str`, so that reporting a fault does not allocate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HardwareError {
    /// Where it failed.
    pub stage: HardwareStage,
    /// What failed, for the operator.
    pub reason: Cow<'static, str>,
}

impl HardwareError {
    /// An error of `stage` because of `reason`.
    pub fn new(stage: HardwareStage, reason: impl Into<Cow<'static, str>>) -> Self {
        Self {
            stage,
            reason: reason.into(),
        }
    }
}

impl fmt::Display for HardwareError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "hardware {:?} failed: {}", self.stage, self.reason)
    }
}

impl std::error::Error for HardwareError {}

/// A robot (or a simulation of one) behind the HAL.
///
/// Implementations do no allocation in [`Hardware::read`] and
/// [`Hardware::write`] and trust the command they are given: freshness,
/// Table 2.2 limits and finiteness are the HAL's rules, not theirs.
pub trait Hardware: Send {
    /// Unconfigured → inactive: open the bus, check the drives, report what
    /// the hardware is. Nothing moves yet.
    fn configure(&mut self) -> Result<HardwareInfo, HardwareError>;
    /// Inactive → active: enable the drives; from now on `write` commands them.
    fn activate(&mut self) -> Result<(), HardwareError>;
    /// Measurements of `cycle.tick` into `state` (optional samples are
    /// cleared by the caller).
    fn read(&mut self, cycle: &Cycle, state: &mut HardwareState) -> Result<(), HardwareError>;
    /// Applies `command` over the `cycle.period_s` ending at `cycle.tick`.
    fn write(&mut self, cycle: &Cycle, command: &ActuatorCommand) -> Result<(), HardwareError>;
    /// Active → inactive: actuators into their safe state, drives disabled.
    fn deactivate(&mut self) -> Result<(), HardwareError>;
    /// A lifecycle call failed with `error`: bring every actuator into its
    /// safe state by the hardware's own means (brakes, drive quick stop).
    fn on_error(&mut self, error: &HardwareError) -> Result<(), HardwareError>;
    /// Fault → active, on the operator's command: acknowledge the faults
    /// (drive fault reset) and enable the drives again; `Ok` once they
    /// follow commands. Hardware without a fault reset keeps the default,
    /// which refuses: the HAL then stays in its safe state.
    fn reset(&mut self) -> Result<(), HardwareError> {
        Err(HardwareError::new(
            HardwareStage::Reset,
            "this hardware has no fault reset (restart the HAL)",
        ))
    }
}
