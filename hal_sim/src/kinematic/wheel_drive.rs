//! One propulsion drive and the wheel load it sees in the kinematic core.
//!
//! Load model (placeholder physics, kept simple and unconditionally stable):
//! the drive accelerates an equivalent inertia J_eq = J_w + (m / n_w) r_w²
//! (wheel, reflected rotor and a quarter of the platform mass) against
//! viscous damping b ω and a rolling friction τ_rr tanh(ω / ω_s) with
//! τ_rr = C_rr (m g / n_w) r_w. The platform itself does not react on the
//! wheels: the body follows the wheels kinematically (see `body_motion`).

/// Wheel state change over one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelStep {
    /// ω_w at the end of the step, rad/s.
    pub speed: f64,
    /// Wheel angle travelled during the step, rad.
    pub angle_increment: f64,
    /// Propulsion torque over the step, N m (as the drive estimates it from
    /// its current; saturated at the peak torque).
    pub torque: f64,
}

/// Propulsion drive parameters, derived once from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelDrive {
    /// Velocity-loop lag τ, s.
    pub speed_time_constant: f64,
    /// J_eq, kg m².
    pub equivalent_inertia: f64,
    /// b, N m s/rad.
    pub damping: f64,
    /// τ_rr, N m.
    pub rolling_friction: f64,
    /// ω_s, rad/s.
    pub friction_smoothing_speed: f64,
    /// |ω_w| ≤ this, rad/s (360 °/s, Table 2.2).
    pub speed_limit: f64,
    /// |τ_w| ≤ this, N m (25 N m peak, Table 2.2).
    pub torque_limit: f64,
}

impl WheelDrive {
    /// Load torque J_eq ω̇ + b ω + τ_rr tanh(ω / ω_s).
    pub fn load_torque(&self, speed: f64, acceleration: f64) -> f64 {
        self.equivalent_inertia * acceleration + self.resistance(speed)
    }

    fn resistance(&self, speed: f64) -> f64 {
        self.damping * speed
            + self.rolling_friction * (speed / self.friction_smoothing_speed).tanh()
    }

    /// Velocity mode: the drive's loop tracks `setpoint` with a first-order
    /// lag, ω̇ = (ω_cmd − ω) / τ, solved exactly over the step (so ω reaches
    /// 63 % of a step at t = τ independently of dt). The torque is the load
    /// torque of the mean acceleration, saturated at the peak torque (the
    /// kinematic core does not let the saturation slow the wheel down).
    pub fn step_velocity(&self, speed: f64, setpoint: f64, dt: f64) -> WheelStep {
        let tau = self.speed_time_constant;
        let decay = (-dt / tau).exp();
        let next = setpoint + (speed - setpoint) * decay;
        let angle_increment = setpoint * dt + (speed - setpoint) * tau * (1.0 - decay);
        let torque = self
            .load_torque(next, (next - speed) / dt)
            .clamp(-self.torque_limit, self.torque_limit);
        WheelStep {
            speed: next,
            angle_increment,
            torque,
        }
    }

    /// Torque mode: J_eq ω̇ = τ − b ω − τ_rr tanh(ω / ω_s), one linearly
    /// implicit Euler step (A-stable for this monotone resistance, so any dt
    /// is stable), speed then limited to the drive's ±360 °/s.
    pub fn step_torque(&self, speed: f64, torque: f64, dt: f64) -> WheelStep {
        let j = self.equivalent_inertia;
        let f = (torque - self.resistance(speed)) / j;
        let sech = 1.0 / (speed / self.friction_smoothing_speed).cosh();
        let dresistance =
            self.damping + self.rolling_friction / self.friction_smoothing_speed * sech * sech;
        let next = (speed + dt * f / (1.0 + dt * dresistance / j))
            .clamp(-self.speed_limit, self.speed_limit);
        WheelStep {
            speed: next,
            angle_increment: 0.5 * (speed + next) * dt,
            torque,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive() -> WheelDrive {
        WheelDrive {
            speed_time_constant: 0.02,
            equivalent_inertia: 0.135,
            damping: 0.05,
            rolling_friction: 0.515,
            friction_smoothing_speed: 0.05,
            speed_limit: 360f64.to_radians(),
            torque_limit: 25.0,
        }
    }

    #[test]
    fn lag_angle_increment_is_the_integral_of_the_speed() {
        // Fine trapezoidal integration of the exact lag response vs the
        // closed-form increment of one coarse step.
        let d = drive();
        let (w0, wc, dt) = (1.0, 5.0, 0.01);
        let coarse = d.step_velocity(w0, wc, dt).angle_increment;
        let n = 10_000;
        let h = dt / n as f64;
        let w = |t: f64| wc + (w0 - wc) * (-t / 0.02).exp();
        let fine: f64 = (0..n)
            .map(|k| 0.5 * (w(k as f64 * h) + w((k + 1) as f64 * h)) * h)
            .sum();
        assert!((coarse - fine).abs() < 1e-9, "{coarse} vs {fine}");
    }

    #[test]
    fn steady_velocity_torque_balances_the_resistance() {
        let d = drive();
        let s = d.step_velocity(3.0, 3.0, 1e-3);
        let expected = 0.05 * 3.0 + 0.515 * (3.0f64 / 0.05).tanh();
        assert!((s.torque - expected).abs() < 1e-12);
    }

    #[test]
    fn torque_mode_reaches_the_force_balance_without_oscillating_even_at_coarse_dt() {
        let d = drive();
        for dt in [1e-3, 0.1, 1.0] {
            let mut w = 0.0;
            let mut previous = 0.0;
            for _ in 0..(20.0 / dt) as usize {
                w = d.step_torque(w, 1.0, dt).speed;
                assert!(w >= previous - 1e-12, "monotone spin-up, dt {dt}");
                previous = w;
            }
            // τ = b ω + τ_rr tanh(ω/ω_s) ⇒ ω ≈ (1 − 0.515)/0.05 = 9.7 rad/s,
            // above the speed limit: the drive holds 2π rad/s.
            assert!((w - 360f64.to_radians()).abs() < 1e-9, "dt {dt}: {w}");
        }
        // Below the friction level the wheel only creeps.
        let mut w = 0.0;
        for _ in 0..20_000 {
            w = d.step_torque(w, 0.3, 1e-3).speed;
        }
        let residual = 0.3 - (0.05 * w + 0.515 * (w / 0.05).tanh());
        assert!(residual.abs() < 1e-9 && w > 0.0 && w < 0.05, "{w}");
    }
}
