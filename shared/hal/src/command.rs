//! The actuator command the HAL writes to the hardware each tick.

use etna_contracts::{MAX_ARM_JOINTS, N_WHEELS};

/// Wheel propulsion mode requested from the drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WheelMode {
    /// Drives track a wheel speed (drive-internal loop).
    #[default]
    Velocity,
    /// Drives realise a torque from scaled motor current.
    Torque,
}

/// What the hardware is told to do over one tick. By the time
/// [`crate::Hardware::write`] sees it, it is fresh, finite and within
/// Table 2.2, or the safe state of the actuator concerned.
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

impl ActuatorCommand {
    /// Every actuator in its safe state: steering held at `steering_measured`,
    /// wheels at zero speed, arm brakes engaged.
    pub fn safe(steering_measured: [f64; N_WHEELS]) -> Self {
        Self {
            steering: steering_measured,
            ..Self::default()
        }
    }

    /// Steering held at `steering_measured` rather than chasing an old setpoint.
    pub fn hold_steering(&mut self, steering_measured: &[f64; N_WHEELS]) {
        self.steering = *steering_measured;
    }

    /// Wheels at zero speed (velocity mode, zero torque).
    pub fn stop_wheels(&mut self) {
        self.wheel_mode = WheelMode::Velocity;
        self.wheel_speed = [0.0; N_WHEELS];
        self.wheel_torque = [0.0; N_WHEELS];
    }

    /// Arm brakes engaged, no motor torque.
    pub fn hold_arm(&mut self) {
        self.arm_hold = true;
        self.arm_torque = [0.0; MAX_ARM_JOINTS];
    }
}

impl Default for ActuatorCommand {
    /// Wheels at zero speed and arm held; the steering setpoint is 0, so a
    /// caller that means "safe" uses [`ActuatorCommand::safe`] with the
    /// measured steering instead.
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
