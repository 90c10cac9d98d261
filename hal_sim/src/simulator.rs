//! The seam between [`crate::SimHardware`] and whatever simulates the robot:
//! the kinematic core (hal_sim v1) and the WMM physics core implement
//! [`RobotSimulator`]. The command they get has passed the HAL's rules
//! (`etna_hal`): fresh, finite and within Table 2.2.

use etna_model::N_WHEELS;

pub use etna_contracts::MAX_ARM_JOINTS;
pub use etna_hal::{ActuatorCommand, WheelMode};

/// True state of the simulated robot after a step (SI units, world frame z up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Simulated time since start, s.
    pub time: f64,
    /// Platform centre position (x, y, z) in the world frame, m.
    pub position: [f64; 3],
    /// Platform orientation (roll, pitch, yaw θ), rad.
    pub orientation_rpy: [f64; 3],
    /// Body velocity (v_x, v_y, ω) in the body frame, Eq. (2.3).
    pub body_velocity: [f64; 3],
    /// Body angular velocity (x, y, z) in the body frame, rad/s (what a gyro sees).
    pub body_angular_velocity: [f64; 3],
    /// Body linear acceleration (x, y, z) in the body frame without gravity, m/s².
    pub body_linear_acceleration: [f64; 3],
    /// Steering angles φ_i, rad.
    pub steering_angle: [f64; N_WHEELS],
    /// Steering rates, rad/s.
    pub steering_rate: [f64; N_WHEELS],
    /// Wheel angles (unwrapped), rad.
    pub wheel_angle: [f64; N_WHEELS],
    /// Wheel speeds ω_w,i, rad/s.
    pub wheel_speed: [f64; N_WHEELS],
    /// Propulsion motor currents, A.
    pub wheel_current: [f64; N_WHEELS],
    /// Wheel torque as the drive estimates it from the current, N m.
    pub wheel_torque: [f64; N_WHEELS],
    /// Bogie angles (front, rear), rad.
    pub bogie_angle: [f64; 2],
    /// Number of arm joints simulated.
    pub arm_joints: usize,
    /// Arm joint positions, rad.
    pub arm_q: [f64; MAX_ARM_JOINTS],
    /// Arm joint velocities, rad/s.
    pub arm_qd: [f64; MAX_ARM_JOINTS],
    /// Arm joint torques applied, N m.
    pub arm_tau: [f64; MAX_ARM_JOINTS],
    /// External wrench at the end effector as a wrist force/torque sensor
    /// measures it (world-aligned axes), when the simulator has one.
    pub arm_ee_wrench: Option<[f64; 6]>,
}

/// A simulated robot advanced at a fixed step (1 kHz in etna).
///
/// Implementations are deterministic for a given configuration and seed, do
/// no IO and do not allocate in [`RobotSimulator::step`]. They model the
/// drives' own saturation but apply no HAL rule (clipping, freshness).
pub trait RobotSimulator: Send {
    /// Advances the simulation by `dt` seconds with `command` applied over the step.
    fn step(&mut self, command: &ActuatorCommand, dt: f64);
    /// The state after the last step.
    fn state(&self) -> &RobotState;
}
