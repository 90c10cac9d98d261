//! The seam between the HAL process and whatever simulates the robot: the
//! kinematic core (hal_sim v1) and the WMM physics core implement
//! [`RobotSimulator`]; the HAL node only moves samples in and out of it.

use etna_model::N_WHEELS;

/// Capacity of the arm joint arrays (matches the contracts).
pub const MAX_ARM_JOINTS: usize = 8;

/// Wheel propulsion mode requested from the drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WheelMode {
    /// Drives track a wheel speed (drive-internal loop).
    #[default]
    Velocity,
    /// Drives realise a torque from scaled motor current.
    Torque,
}

/// What the RTC side commands at one tick (already validated and clipped by the HAL node).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorCommand {
    /// Steering angle setpoints φ_i, rad.
    pub steering: [f64; N_WHEELS],
    /// Wheel mode.
    pub wheel_mode: WheelMode,
    /// Wheel speed setpoints ω_w,i, rad/s (velocity mode).
    pub wheel_speed: [f64; N_WHEELS],
    /// Wheel torque setpoints, N m (torque mode).
    pub wheel_torque: [f64; N_WHEELS],
    /// Arm joint torques, N m.
    pub arm_torque: [f64; MAX_ARM_JOINTS],
    /// Arm brakes engaged (hold position).
    pub arm_hold: bool,
}

impl Default for ActuatorCommand {
    /// Safe state: steering held where it is must be set by the caller; wheels
    /// at zero speed, arm held.
    fn default() -> Self {
        Self {
            steering: [0.0; N_WHEELS],
            wheel_mode: WheelMode::Velocity,
            wheel_speed: [0.0; N_WHEELS],
            wheel_torque: [0.0; N_WHEELS],
            arm_torque: [0.0; MAX_ARM_JOINTS],
            arm_hold: true,
        }
    }
}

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
    /// Cumulative count of commands clipped to the Table 2.2 limits.
    pub limit_violations: u64,
}

/// A simulated robot advanced at a fixed step (1 kHz in etna).
///
/// Implementations are deterministic for a given configuration and seed, do
/// no IO and do not allocate in [`RobotSimulator::step`].
pub trait RobotSimulator: Send {
    /// Advances the simulation by `dt` seconds with `command` applied over the step.
    fn step(&mut self, command: &ActuatorCommand, dt: f64);
    /// The state after the last step.
    fn state(&self) -> &RobotState;
}
