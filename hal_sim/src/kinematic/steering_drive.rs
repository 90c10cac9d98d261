//! The drives' steering position loop (§2.1.1: the steering actuators run the
//! Elmo position controllers): a P-controller whose rate saturates at the
//! Table 2.2 limit, on an actuator that stops at the ±150° range.

/// Steering position loop of one drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringDrive {
    /// Proportional gain K_p, 1/s.
    pub gain: f64,
    /// |φ̇| ≤ this, rad/s (80 °/s, Table 2.2).
    pub rate_limit: f64,
    /// |φ| ≤ this, rad (150°, Table 2.2).
    pub angle_limit: f64,
}

impl SteeringDrive {
    /// Advances the steering angle by `dt` towards `setpoint`; returns the
    /// new angle and the mean rate over the step.
    ///
    /// φ̇ = sat_{±rate_limit}(K_p (φ_cmd − φ)), held over the step but never
    /// stepping past the setpoint (so a large K_p dt does not oscillate),
    /// then φ clamped to the range.
    pub fn step(&self, angle: f64, setpoint: f64, dt: f64) -> (f64, f64) {
        let error = setpoint - angle;
        let mut rate = (self.gain * error).clamp(-self.rate_limit, self.rate_limit);
        if (rate * dt).abs() > error.abs() {
            rate = error / dt;
        }
        let next = (angle + rate * dt).clamp(-self.angle_limit, self.angle_limit);
        (next, (next - angle) / dt)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lru() -> SteeringDrive {
        SteeringDrive {
            gain: 20.0,
            rate_limit: 80f64.to_radians(),
            angle_limit: 150f64.to_radians(),
        }
    }

    #[test]
    fn small_error_decays_with_the_p_gain() {
        let d = lru();
        // 1° error, K_p = 20 1/s: rate 20°/s < 80°/s, unsaturated.
        let (next, rate) = d.step(0.0, 1f64.to_radians(), 1e-3);
        assert!((rate - 20f64.to_radians()).abs() < 1e-12);
        assert!((next - 0.02f64.to_radians()).abs() < 1e-15);
    }

    #[test]
    fn never_overshoots_even_with_a_coarse_step() {
        let d = lru();
        let (next, _) = d.step(0.0, 0.01, 0.5);
        assert_eq!(next, 0.01);
    }
}
