//! The steering reference the whole-body tracking controller hands the
//! steering loop (§3.3.4, Remark 1): the controller's (β_ref, κ_ref) from
//! (3.79), followed no faster than the steering drives can turn (Table 2.2:
//! 80 °/s per wheel), and the reference velocity limited to 0.5 m/s while
//! the steering is not consistent ("a safety feature … active in the first
//! 3 s, when the steering configuration is not yet reached", Exp. 3.7).
//!
//! The rate limit acts on the wheel angles: with φ_i = atan2(sin β + l_x,i κ,
//! cos β − l_y,i κ) (2.17), a step (Δβ, Δκ) turns wheel i by
//! ∂φ_i/∂(β, κ) (Δβ, Δκ), and the whole step is scaled so that no wheel
//! exceeds the limit. A wheel at the ICR (|(a, b)| of (2.17) below
//! `icr_threshold`) is skipped: its angle is undefined, and the steering
//! loop holds it.

use crate::parameter::{positive, wrap_angle, InvalidParameter};
use etna_model::PlatformModel;
use etna_model::N_WHEELS;

/// Limits of the steering reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringReferenceLimits {
    /// Largest wheel steering rate, rad/s (Table 2.2: 80 °/s).
    pub steering_rate: f64,
    /// |ν_ref| while the steering is not consistent, m/s (LRU2: 0.5).
    pub inconsistent_speed: f64,
    /// Per-unit-ν wheel speed below which a wheel sits at the ICR
    /// (as the steering loop's `hold_speed_per_nu`).
    pub icr_threshold: f64,
}

impl SteeringReferenceLimits {
    /// The platform's steering rate limit, 0.5 m/s, 0.01.
    pub fn for_platform(platform: &PlatformModel) -> Self {
        Self {
            steering_rate: platform.limits.steering_rate,
            inconsistent_speed: 0.5,
            icr_threshold: 0.01,
        }
    }

    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("steering_rate", self.steering_rate)?;
        positive("inconsistent_speed", self.inconsistent_speed)?;
        positive("icr_threshold", self.icr_threshold)?;
        Ok(())
    }
}

/// What goes to the steering loop this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LimitedSteeringReference {
    /// β sent, rad.
    pub beta: f64,
    /// κ sent, 1/m.
    pub kappa: f64,
    /// β̇ of what is sent, rad/s.
    pub beta_rate: f64,
    /// κ̇ of what is sent, 1/(m s).
    pub kappa_rate: f64,
    /// ν_ref after the limit, m/s.
    pub nu: f64,
    /// The sent steering equals the controller's and the steering loop
    /// reports its wheels there (Remark 1).
    pub consistent: bool,
    /// The step toward the controller's steering was cut by the rate limit.
    pub rate_limited: bool,
    /// |ν_ref| was cut to `inconsistent_speed`.
    pub speed_limited: bool,
}

/// The generator; its state is the steering reference last sent.
#[derive(Debug, Clone, PartialEq)]
pub struct SteeringReferenceGenerator {
    limits: SteeringReferenceLimits,
    wheel_positions: [[f64; 2]; N_WHEELS],
    beta: f64,
    kappa: f64,
}

impl SteeringReferenceGenerator {
    /// For `platform`'s wheel positions; starts at β = κ = 0.
    pub fn new(
        platform: &PlatformModel,
        limits: &SteeringReferenceLimits,
    ) -> Result<Self, InvalidParameter> {
        limits.validate()?;
        Ok(Self {
            limits: *limits,
            wheel_positions: platform.wheel_positions,
            beta: 0.0,
            kappa: 0.0,
        })
    }

    /// Restarts from the steering the platform has (e.g. at a mode switch).
    pub fn reset(&mut self, beta: f64, kappa: f64) {
        self.beta = beta;
        self.kappa = kappa;
    }

    /// The steering reference last sent.
    pub fn current(&self) -> (f64, f64) {
        (self.beta, self.kappa)
    }

    /// Largest |φ̇_i| per unit step (Δβ, Δκ), i.e. max_i |∂φ_i/∂(β, κ) · Δ|.
    fn wheel_turn(&self, d_beta: f64, d_kappa: f64) -> f64 {
        let (s, c) = self.beta.sin_cos();
        let mut worst = 0.0_f64;
        for &[l_x, l_y] in &self.wheel_positions {
            let a = s + l_x * self.kappa;
            let b = c - l_y * self.kappa;
            let n2 = a * a + b * b;
            if n2.sqrt() < self.limits.icr_threshold {
                continue;
            }
            let da = c * d_beta + l_x * d_kappa;
            let db = -s * d_beta - l_y * d_kappa;
            worst = worst.max(((b * da - a * db) / n2).abs());
        }
        worst
    }

    /// One tick of length `dt` toward the controller's (β, κ, ν) with the
    /// steering loop's consistency flag.
    pub fn step(
        &mut self,
        dt: f64,
        beta: f64,
        kappa: f64,
        nu: f64,
        steering_consistent: bool,
    ) -> LimitedSteeringReference {
        let d_beta = wrap_angle(beta - self.beta);
        let d_kappa = kappa - self.kappa;
        let turn = self.wheel_turn(d_beta, d_kappa);
        let allowed = self.limits.steering_rate * dt;
        let scale = if turn > allowed { allowed / turn } else { 1.0 };
        self.beta = wrap_angle(self.beta + scale * d_beta);
        self.kappa += scale * d_kappa;
        let rate_limited = scale < 1.0;
        let consistent = !rate_limited && steering_consistent;
        let v_max = self.limits.inconsistent_speed;
        let speed_limited = !consistent && nu.abs() > v_max;
        LimitedSteeringReference {
            beta: self.beta,
            kappa: self.kappa,
            beta_rate: scale * d_beta / dt,
            kappa_rate: scale * d_kappa / dt,
            nu: if consistent {
                nu
            } else {
                nu.clamp(-v_max, v_max)
            },
            consistent,
            rate_limited,
            speed_limited,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_model::platform::constraints::steering_from_icr;

    fn generator() -> (PlatformModel, SteeringReferenceGenerator) {
        let p = PlatformModel::lru();
        let g = SteeringReferenceGenerator::new(&p, &SteeringReferenceLimits::for_platform(&p))
            .unwrap();
        (p, g)
    }

    #[test]
    fn no_wheel_turns_faster_than_80_deg_per_s() {
        let (p, mut g) = generator();
        let dt = 1e-3;
        let limit = 80f64.to_radians();
        let mut last = steering_from_icr(&p, 0.0, 0.0);
        let mut ticks = 0;
        // A jump to (β, κ) = (1.2, 0.8): must take a while and never exceed
        // the limit on any wheel (to first order in the step).
        loop {
            let r = g.step(dt, 1.2, 0.8, 0.3, true);
            let now = steering_from_icr(&p, r.beta, r.kappa);
            for i in 0..N_WHEELS {
                let rate = wrap_angle(now[i] - last[i]).abs() / dt;
                assert!(
                    rate <= limit * 1.001,
                    "wheel {i}: {} °/s",
                    rate.to_degrees()
                );
            }
            last = now;
            ticks += 1;
            if !r.rate_limited {
                assert!(r.consistent);
                assert!((r.beta - 1.2).abs() < 1e-12 && (r.kappa - 0.8).abs() < 1e-12);
                break;
            }
            assert!(!r.consistent && r.nu <= 0.5);
            assert!(ticks < 5000, "never arrived");
        }
        // Wheel turns of up to ~70° at 80 °/s: most of a second.
        assert!(ticks > 500, "{ticks} ticks");
    }

    #[test]
    fn speed_is_limited_only_while_inconsistent() {
        let (_, mut g) = generator();
        let r = g.step(1e-3, 0.0, 0.0, 0.9, true);
        assert!(r.consistent && r.nu == 0.9 && !r.speed_limited);
        let r = g.step(1e-3, 0.0, 0.0, -0.9, false);
        assert!(!r.consistent && r.nu == -0.5 && r.speed_limited);
        let r = g.step(1e-3, 0.5, 0.0, 0.3, true);
        assert!(r.rate_limited && r.nu == 0.3 && !r.speed_limited);
    }

    #[test]
    fn beta_steps_across_pi_the_short_way() {
        let (_, mut g) = generator();
        g.reset(3.1, 0.0);
        let r = g.step(1.0, -3.1, 0.0, 0.1, true);
        assert!(
            !r.rate_limited,
            "a 0.08 rad step in 1 s is within the limit"
        );
        assert!((r.beta + 3.1).abs() < 1e-12);
        assert!(r.beta_rate > 0.0 && r.beta_rate < 0.1);
        let bad = SteeringReferenceLimits {
            inconsistent_speed: 0.0,
            ..SteeringReferenceLimits::for_platform(&PlatformModel::lru())
        };
        assert_eq!(
            SteeringReferenceGenerator::new(&PlatformModel::lru(), &bad)
                .unwrap_err()
                .key,
            "inconsistent_speed"
        );
    }
}
