//! Table 2.2 limits applied to every command before it reaches the hardware.

use crate::command::{ActuatorCommand, WheelMode};
use etna_contracts::MAX_ARM_JOINTS;
use etna_model::PlatformModel;

/// Actuator limits applied to one command: the platform's from Table 2.2
/// (`PlatformModel::limits`, loaded from the platform parameters), the arm's
/// peak joint torques as the arm's description gives them.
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
    /// Number of arm joints (at most [`MAX_ARM_JOINTS`]).
    pub arm_joints: usize,
}

impl CommandLimits {
    /// Platform limits from the model, one arm torque limit per joint.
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

    /// Clips the finite `command` in place to the limits and returns the
    /// number of elements that were out of range. Only the active wheel
    /// mode's setpoints and the first `arm_joints` arm torques are checked
    /// (the hardware uses nothing else). Non-finite values are not this
    /// function's business: the HAL refuses them before ([`finite`]).
    pub fn clip(&self, command: &mut ActuatorCommand) -> u64 {
        let mut clipped = 0;
        for cmd in command.steering.iter_mut() {
            clipped += clip(cmd, self.steering_angle);
        }
        let (wheel, limit) = match command.wheel_mode {
            WheelMode::Velocity => (&mut command.wheel_speed, self.wheel_speed),
            WheelMode::Torque => (&mut command.wheel_torque, self.wheel_torque),
        };
        for cmd in wheel.iter_mut() {
            clipped += clip(cmd, limit);
        }
        for (cmd, &limit) in command.arm_torque[..self.arm_joints]
            .iter_mut()
            .zip(self.arm_torque.iter())
        {
            clipped += clip(cmd, limit);
        }
        clipped
    }
}

/// `true` if every value is finite.
pub fn finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn clip(value: &mut f64, limit: f64) -> u64 {
    if value.abs() > limit {
        *value = value.clamp(-limit, limit);
        1
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::N_WHEELS;

    #[test]
    fn out_of_range_commands_are_clipped_and_counted() {
        let model = PlatformModel::lru();
        let limits = CommandLimits::new(&model, &[29.0, 55.0]);
        let mut cmd = ActuatorCommand {
            steering: [3.0, 0.2, 0.1, -3.0],
            wheel_speed: [10.0, 1.0, -10.0, -1.0],
            wheel_torque: [100.0; N_WHEELS], // inactive in velocity mode
            arm_torque: [30.0, 10.0, 99.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..ActuatorCommand::default()
        };
        // steering 3.0, −3.0; wheel 10.0, −10.0; arm joint 1 (joint 3 does not exist).
        assert_eq!(limits.clip(&mut cmd), 5);
        let lim = 150f64.to_radians();
        assert_eq!(cmd.steering, [lim, 0.2, 0.1, -lim]);
        let w = model.limits.wheel_speed;
        assert_eq!(cmd.wheel_speed, [w, 1.0, -w, -1.0]);
        assert_eq!(cmd.wheel_torque, [100.0; N_WHEELS]);
        assert_eq!(cmd.arm_torque[..3], [29.0, 10.0, 99.0]);
        // In torque mode the torques are the active setpoints: 25 N m (Table 2.2).
        cmd.wheel_mode = WheelMode::Torque;
        assert_eq!(limits.clip(&mut cmd), 4);
        assert_eq!(cmd.wheel_torque, [25.0; N_WHEELS]);
    }
}
