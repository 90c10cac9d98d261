//! Velocity mode of the wheel torque interface: wheel speed commands for a
//! commanded body velocity, Eq. (2.5)–(2.8), gated by the steering
//! consistency of Remark 1 (§2.1.4).

use crate::steering::SteeringOutput;
use etna_model::platform::velocity_kinematics::{wheel_velocities, BodyVelocity};
use etna_model::platform::{PlatformModel, N_WHEELS};

/// Output of one step of the wheel velocity interface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelVelocityOutput {
    /// ω_w,i, rad/s: `direction_i · |v_w,i| / r_w`, zero while gated.
    pub wheel_speed: [f64; N_WHEELS],
    /// The body velocity the wheel speeds realise (the command after
    /// uniform scaling; zero while gated), m/s, m/s, rad/s.
    pub body_velocity: BodyVelocity,
    /// Factor (≤ 1) applied to the whole body velocity to respect the wheel speed limit.
    pub scale: f64,
    /// The wheel speed limit forced a scaling this cycle.
    pub clipped: bool,
    /// All wheel speeds forced to zero: steering not consistent (Remark 1)
    /// or a non-finite command.
    pub gated: bool,
}

/// Wheel velocity interface core: geometry plus the clip counter.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelVelocityInterface {
    model: PlatformModel,
    clip_count: u64,
}

impl WheelVelocityInterface {
    /// Builds the interface for a platform.
    pub fn new(model: &PlatformModel) -> Self {
        Self {
            model: model.clone(),
            clip_count: 0,
        }
    }

    /// Number of cycles in which the command had to be scaled down.
    pub fn clip_count(&self) -> u64 {
        self.clip_count
    }

    /// Wheel speeds for the commanded body velocity, using the wheel flips
    /// (`direction`) and consistency of this cycle's steering output.
    ///
    /// If some |ω_w,i| would exceed the wheel speed limit (Table 2.2), the
    /// whole body velocity is scaled by one factor, so the ICR and hence the
    /// path curvature stay what the steering is set for; scaling single
    /// wheels instead would break the rolling constraint (2.12).
    pub fn step(&mut self, v_cmd: &BodyVelocity, steering: &SteeringOutput) -> WheelVelocityOutput {
        let mut out = WheelVelocityOutput {
            wheel_speed: [0.0; N_WHEELS],
            body_velocity: [0.0; 3],
            scale: 1.0,
            clipped: false,
            gated: true,
        };
        if !v_cmd.iter().all(|v| v.is_finite()) {
            return out;
        }
        let r = self.model.wheel_radius;
        let wheels = wheel_velocities(&self.model, v_cmd);
        let fastest = wheels.iter().map(|w| w.speed() / r).fold(0.0f64, f64::max);
        let limit = self.model.limits.wheel_speed;
        if fastest > limit {
            out.scale = limit / fastest;
            out.clipped = true;
            self.clip_count += 1;
        }
        if !steering.consistent {
            return out;
        }
        out.gated = false;
        for ((speed, w), d) in out
            .wheel_speed
            .iter_mut()
            .zip(&wheels)
            .zip(&steering.direction)
        {
            *speed = d * out.scale * w.speed() / r;
        }
        out.body_velocity = v_cmd.map(|v| v * out.scale);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::steering::{SteeringCommand, SteeringLoopConfig, SteeringPositionLoop};

    fn consistent_steering(v: &BodyVelocity) -> SteeringOutput {
        let m = PlatformModel::lru();
        let mut s = SteeringPositionLoop::new(&m, &SteeringLoopConfig::default()).unwrap();
        let first = s.step(&SteeringCommand::BodyVelocity(*v), &[0.0; 4]);
        // Second step with the steering at its setpoints.
        s.step(&SteeringCommand::BodyVelocity(*v), &first.setpoint)
    }

    #[test]
    fn straight_driving_gives_speed_over_radius() {
        let mut w = WheelVelocityInterface::new(&PlatformModel::lru());
        let v = [0.3, 0.0, 0.0];
        let out = w.step(&v, &consistent_steering(&v));
        assert!(!out.gated && !out.clipped);
        for s in out.wheel_speed {
            assert!((s - 3.0).abs() < 1e-12);
        }
    }

    #[test]
    fn flipped_wheels_roll_backwards() {
        let mut w = WheelVelocityInterface::new(&PlatformModel::lru());
        let v = [-0.2, 0.0, 0.0];
        let st = consistent_steering(&v);
        assert_eq!(st.direction, [-1.0; 4]);
        let out = w.step(&v, &st);
        for s in out.wheel_speed {
            assert!((s + 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn inconsistent_steering_zeroes_every_wheel() {
        let mut w = WheelVelocityInterface::new(&PlatformModel::lru());
        let v = [0.0, 0.3, 0.0];
        let m = PlatformModel::lru();
        let mut s = SteeringPositionLoop::new(&m, &SteeringLoopConfig::default()).unwrap();
        // Steering still at 0 while 90° is commanded.
        let st = s.step(&SteeringCommand::BodyVelocity(v), &[0.0; 4]);
        assert!(!st.consistent);
        let out = w.step(&v, &st);
        assert!(out.gated);
        assert_eq!(out.wheel_speed, [0.0; 4]);
        assert_eq!(out.body_velocity, [0.0; 3]);
        // Non-finite command: zero as well.
        let out = w.step(
            &[f64::NAN, 0.0, 0.0],
            &consistent_steering(&[0.3, 0.0, 0.0]),
        );
        assert!(out.gated && out.wheel_speed == [0.0; 4]);
    }

    #[test]
    fn over_limit_command_is_scaled_uniformly_and_keeps_the_curvature() {
        let m = PlatformModel::lru();
        let mut w = WheelVelocityInterface::new(&m);
        // 1 m/s with κ = 0.5: fastest wheel (right side, l_y = −0.33)
        // at |(1 + 0.33·0.5, 0.35·0.5)| = |(1.165, 0.175)| m/s.
        let v = [1.0, 0.0, 0.5];
        let out = w.step(&v, &consistent_steering(&v));
        let fastest = 1.165f64.hypot(0.175) / 0.1;
        let expected_scale = 2.0 * std::f64::consts::PI / fastest;
        assert!(out.clipped && !out.gated);
        assert!((out.scale - expected_scale).abs() < 1e-12);
        let max = out.wheel_speed.iter().fold(0.0f64, |a, s| a.max(s.abs()));
        assert!((max - m.limits.wheel_speed).abs() < 1e-12);
        let kappa = out.body_velocity[2] / out.body_velocity[0];
        assert!((kappa - 0.5).abs() < 1e-12);
        assert_eq!(w.clip_count(), 1);
        w.step(&[0.1, 0.0, 0.0], &consistent_steering(&[0.1, 0.0, 0.0]));
        assert_eq!(w.clip_count(), 1);
    }
}
