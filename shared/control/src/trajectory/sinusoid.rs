//! Sinusoidal trajectory of Exp. 3.6 (§3.3.4): constant velocity along x,
//! y = A sin(2π x / λ), θ along the tangent.
//!
//! The thesis gives the speed (0.05 m/s in x) but the amplitude and the
//! wavelength only as a plot (Fig. 3.10, not in the text); the defaults
//! below (A = 0.25 m, λ = 2 m, two periods) are placeholders of that order.

use super::{PlatformTrajectory, Reference};
use crate::parameter::{positive, InvalidParameter};
use serde::Deserialize;
use std::f64::consts::PI;

/// Shape and speed of the sinusoid.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SinusoidConfig {
    /// Constant velocity along the world x axis, m/s. Default 0.05 (Exp. 3.6).
    pub speed_x: f64,
    /// Amplitude A, m. Default 0.25 (placeholder).
    pub amplitude: f64,
    /// Wavelength λ, m. Default 2.0 (placeholder).
    pub wavelength: f64,
    /// Number of periods. Default 2.
    pub periods: f64,
}

impl Default for SinusoidConfig {
    fn default() -> Self {
        Self {
            speed_x: 0.05,
            amplitude: 0.25,
            wavelength: 2.0,
            periods: 2.0,
        }
    }
}

impl SinusoidConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("speed_x", self.speed_x)?;
        crate::parameter::non_negative("amplitude", self.amplitude)?;
        positive("wavelength", self.wavelength)?;
        positive("periods", self.periods)?;
        Ok(())
    }
}

/// The sinusoid y = A sin(k x), x = v_x t, starting at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid {
    config: SinusoidConfig,
}

impl Sinusoid {
    /// A validated sinusoid.
    pub fn new(config: &SinusoidConfig) -> Result<Self, InvalidParameter> {
        config.validate()?;
        Ok(Self { config: *config })
    }
}

impl PlatformTrajectory for Sinusoid {
    fn sample(&self, t: f64) -> Reference {
        let c = &self.config;
        let tc = t.clamp(0.0, self.duration());
        let k = 2.0 * PI / c.wavelength;
        let x = c.speed_x * tc;
        let y = c.amplitude * (k * x).sin();
        let dy = c.amplitude * k * (k * x).cos(); // dy/dx
        let ddy = -c.amplitude * k * k * (k * x).sin();
        let r = Reference {
            t,
            x,
            y,
            theta: dy.atan(),
            v: c.speed_x * (1.0 + dy * dy).sqrt(),
            // dθ/dt = (dθ/dx) ẋ with θ = atan(y').
            omega: c.speed_x * ddy / (1.0 + dy * dy),
        };
        if t < 0.0 || t > self.duration() {
            r.at_rest(t)
        } else {
            r
        }
    }

    fn duration(&self) -> f64 {
        self.config.periods * self.config.wavelength / self.config.speed_x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::test_support::assert_feed_forward_consistent;

    #[test]
    fn exp_3_6_defaults_move_at_0_05_m_s_in_x() {
        let s = Sinusoid::new(&SinusoidConfig::default()).unwrap();
        assert!((s.duration() - 80.0).abs() < 1e-12);
        // Quarter wavelength: x = 0.5 m at t = 10 s, crest y = A, θ = 0.
        let r = s.sample(10.0);
        assert!((r.x - 0.5).abs() < 1e-12 && (r.y - 0.25).abs() < 1e-12);
        assert!(r.theta.abs() < 1e-12 && (r.v - 0.05).abs() < 1e-12);
        // At the start the slope is A k = 0.25 π: θ = atan(π/4).
        let r0 = s.sample(0.0);
        assert!((r0.theta - (PI / 4.0).atan()).abs() < 1e-12);
        assert_feed_forward_consistent(&s, 1e-6);
    }
}
