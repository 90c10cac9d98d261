//! Table 2.2 limits enforced on the commands that reach the simulated drives.
//!
//! The HAL node validates commands already; the simulator enforces the limits
//! again because that is what the hardware does (a drive never exceeds its
//! range), and counts every clipped element so that a controller that
//! leans on the limits shows up in `RobotState::limit_violations`.

use crate::simulator::{ActuatorCommand, WheelMode, MAX_ARM_JOINTS};
use etna_model::{PlatformModel, N_WHEELS};

/// Actuator limits applied to one command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLimits {
    /// |φ_cmd| ≤ this, rad.
    pub steering_angle: f64,
    /// |ω_cmd| ≤ this, rad/s.
    pub wheel_speed: f64,
    /// |τ_cmd| ≤ this, N m.
    pub wheel_torque: f64,
    /// Arm joint peak torques, N m (first `arm_joints` entries used).
    pub arm_torque: [f64; MAX_ARM_JOINTS],
    /// Number of simulated arm joints.
    pub arm_joints: usize,
}

impl CommandLimits {
    /// Platform limits from the model, arm limits as given.
    pub fn new(model: &PlatformModel, arm_torque_limits: &[f64]) -> Self {
        let mut arm_torque = [0.0; MAX_ARM_JOINTS];
        let arm_joints = arm_torque_limits.len().min(MAX_ARM_JOINTS);
        arm_torque[..arm_joints].copy_from_slice(&arm_torque_limits[..arm_joints]);
        Self {
            steering_angle: model.limits.steering_angle,
            wheel_speed: model.limits.wheel_speed,
            wheel_torque: model.limits.wheel_torque,
            arm_torque,
            arm_joints,
        }
    }

    /// Clips `command` in place and returns the number of elements that were
    /// out of range. Non-finite values count as violations and become the
    /// safe value: steering holds `steering_now`, wheel speeds and torques 0.
    /// Only the active wheel mode's setpoints are checked (the other array is
    /// not used by the drives).
    pub fn apply(&self, command: &mut ActuatorCommand, steering_now: &[f64; N_WHEELS]) -> u64 {
        let mut violations = 0;
        for (cmd, &now) in command.steering.iter_mut().zip(steering_now.iter()) {
            violations += clip(cmd, self.steering_angle, now);
        }
        let (wheel, limit) = match command.wheel_mode {
            WheelMode::Velocity => (&mut command.wheel_speed, self.wheel_speed),
            WheelMode::Torque => (&mut command.wheel_torque, self.wheel_torque),
        };
        for cmd in wheel.iter_mut() {
            violations += clip(cmd, limit, 0.0);
        }
        for (cmd, &limit) in command.arm_torque[..self.arm_joints]
            .iter_mut()
            .zip(self.arm_torque.iter())
        {
            violations += clip(cmd, limit, 0.0);
        }
        violations
    }
}

fn clip(value: &mut f64, limit: f64, safe: f64) -> u64 {
    if !value.is_finite() {
        *value = safe;
        1
    } else if value.abs() > limit {
        *value = value.clamp(-limit, limit);
        1
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_and_non_finite_commands_are_clipped_and_counted() {
        let model = PlatformModel::lru();
        let limits = CommandLimits::new(&model, &[29.0, 55.0]);
        let mut cmd = ActuatorCommand {
            steering: [3.0, f64::NAN, 0.1, -3.0],
            wheel_speed: [10.0, 1.0, f64::INFINITY, -1.0],
            wheel_torque: [100.0; N_WHEELS], // inactive in velocity mode
            arm_torque: [30.0, 10.0, 99.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..ActuatorCommand::default()
        };
        let n = limits.apply(&mut cmd, &[0.0, 0.2, 0.0, 0.0]);
        // steering 3.0, NaN, -3.0; wheel 10.0, inf; arm joint 1 (joint 3 is not simulated).
        assert_eq!(n, 6);
        let lim = 150f64.to_radians();
        assert_eq!(cmd.steering, [lim, 0.2, 0.1, -lim]);
        assert_eq!(cmd.wheel_speed, [model.limits.wheel_speed, 1.0, 0.0, -1.0]);
        assert_eq!(cmd.arm_torque[..3], [29.0, 10.0, 99.0]);
    }
}
