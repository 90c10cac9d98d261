//! Drive models of the physics core: the steering position loop with the
//! elastic spokes, and the propulsion drives in velocity or torque mode.
//!
//! Relaxes Assumptions 1 and 3 of §2.1.3: the steering follows its setpoint
//! only at the Table 2.2 rate and the wheel surface lags the actuator through
//! the spokes; the wheel torque is realised through a current loop with a
//! torque-constant error, lag and noise, not by an ideal torque source.

use super::params::{SteeringParams, WheelParams};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// One steering drive: position loop on the actuator angle φ_m, and the
/// elastic-spoke offset Δφ between actuator and wheel surface.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SteeringDrive {
    /// Actuator angle φ_m (what the drive's encoder reports), rad.
    pub angle: f64,
    /// Actuator rate, rad/s.
    pub rate: f64,
    /// Spoke offset Δφ, rad: the wheel surface points at φ_m + Δφ.
    pub spoke_offset: f64,
    /// Rate of the spoke offset, rad/s.
    pub spoke_rate: f64,
}

impl SteeringDrive {
    /// Saturated linear spoke spring of Fig. 4.5 b): Δφ = sat(τ / k, Δφ_max).
    pub fn spoke_offset_for(params: &SteeringParams, steering_torque: f64) -> f64 {
        (steering_torque / params.spoke_stiffness)
            .clamp(-params.spoke_saturation, params.spoke_saturation)
    }

    /// Advances the position loop (rate K_p (φ_ref − φ_m) saturated at ±`rate_limit`)
    /// and lets the spoke offset relax towards the spring characteristic for
    /// the ground's steering torque `steering_torque` (N m).
    pub fn step(
        &mut self,
        params: &SteeringParams,
        setpoint: f64,
        rate_limit: f64,
        angle_limit: f64,
        steering_torque: f64,
        dt: f64,
    ) {
        self.rate = (params.position_gain * (setpoint - self.angle)).clamp(-rate_limit, rate_limit);
        self.angle = (self.angle + self.rate * dt).clamp(-angle_limit, angle_limit);
        let target = Self::spoke_offset_for(params, steering_torque);
        let alpha = 1.0 - (-dt / params.spoke_time_constant).exp();
        let next = self.spoke_offset + alpha * (target - self.spoke_offset);
        self.spoke_rate = (next - self.spoke_offset) / dt;
        self.spoke_offset = next;
    }

    /// Wheel-surface heading φ = φ_m + Δφ, rad.
    pub fn wheel_heading(&self) -> f64 {
        self.angle + self.spoke_offset
    }

    /// Wheel-surface steering rate, rad/s.
    pub fn wheel_heading_rate(&self) -> f64 {
        self.rate + self.spoke_rate
    }
}

/// One propulsion drive: velocity PI (drive-internal) or torque setpoint,
/// both realised through a first-order current loop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelDrive {
    /// Integral state of the velocity loop, N m.
    pub integral: f64,
    /// Current in the winding (realised, noise-free), A.
    pub current: f64,
    /// Current as the drive measures it, A.
    pub measured_current: f64,
}

/// Output of [`WheelDrive::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveOutput {
    /// Torque the motor applies at the wheel (real torque constant), N m.
    pub motor_torque: f64,
    /// Torque the drive believes it applies (nominal constant × measured current), N m.
    pub estimated_torque: f64,
}

/// Setpoint of a propulsion drive for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WheelSetpoint {
    /// Track a wheel speed, rad/s.
    Speed(f64),
    /// Realise a torque, N m.
    Torque(f64),
}

impl WheelDrive {
    /// One drive cycle: torque demand (PI on the measured speed with clamping
    /// anti-windup, or the torque setpoint), saturated at ±`torque_limit`, to a
    /// current reference i* = τ/k_t; the current follows with the loop lag;
    /// the motor applies k_t (1 + ε) i plus ripple; the drive reports
    /// k_t · i_measured.
    pub fn step(
        &mut self,
        params: &WheelParams,
        setpoint: WheelSetpoint,
        wheel_speed: f64,
        torque_limit: f64,
        rng: &mut ChaCha8Rng,
        dt: f64,
    ) -> DriveOutput {
        let demand = match setpoint {
            WheelSetpoint::Speed(reference) => {
                let error = reference - wheel_speed;
                let unsaturated = params.velocity_kp * error + self.integral;
                let saturated = unsaturated.abs() >= torque_limit;
                // Clamping anti-windup: integrate unless it drives further into saturation.
                if !saturated || unsaturated.signum() != error.signum() {
                    self.integral += params.velocity_ki * error * dt;
                    self.integral = self.integral.clamp(-torque_limit, torque_limit);
                }
                unsaturated
            }
            WheelSetpoint::Torque(torque) => {
                self.integral = 0.0;
                torque
            }
        };
        let reference_current = demand.clamp(-torque_limit, torque_limit) / params.torque_constant;
        let alpha = 1.0 - (-dt / params.current_time_constant).exp();
        self.current += alpha * (reference_current - self.current);
        let ripple: f64 = rng.sample(StandardNormal);
        let noise: f64 = rng.sample(StandardNormal);
        let actual = self.current + params.current_noise * ripple;
        self.measured_current = self.current + params.current_noise * noise;
        DriveOutput {
            motor_torque: params.torque_constant * (1.0 + params.torque_scale_error) * actual,
            estimated_torque: params.torque_constant * self.measured_current,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn steering_respects_the_rate_limit_and_spokes_saturate() {
        let p = SteeringParams::default();
        let mut s = SteeringDrive::default();
        let limit = 80f64.to_radians();
        for _ in 0..100 {
            s.step(&p, 1.0, limit, 2.6, 0.0, 1e-3);
        }
        assert!((s.angle - 0.1 * limit).abs() < 1e-9, "{}", s.angle);
        assert_eq!(SteeringDrive::spoke_offset_for(&p, 1e3), p.spoke_saturation);
        let small = 0.5;
        assert!(
            (SteeringDrive::spoke_offset_for(&p, small) - small / p.spoke_stiffness).abs() < 1e-15
        );
    }

    #[test]
    fn torque_mode_shows_scale_error_and_lag() {
        let p = WheelParams {
            current_noise: 0.0,
            ..WheelParams::default()
        };
        let mut d = WheelDrive::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let first = d.step(&p, WheelSetpoint::Torque(10.0), 0.0, 25.0, &mut rng, 1e-3);
        assert!(
            first.motor_torque < 0.5 * 10.0,
            "lagged: {}",
            first.motor_torque
        );
        let mut out = first;
        for _ in 0..50 {
            out = d.step(&p, WheelSetpoint::Torque(10.0), 0.0, 25.0, &mut rng, 1e-3);
        }
        assert!((out.motor_torque - 10.0 * (1.0 + p.torque_scale_error)).abs() < 1e-6);
        assert!((out.estimated_torque - 10.0).abs() < 1e-6);
    }
}
