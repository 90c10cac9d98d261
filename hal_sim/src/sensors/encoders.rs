//! Drive encoders: wheel and steering angles quantised to whole counts.

use crate::config::EncoderConfig;
use crate::simulator::RobotState;
use etna_model::N_WHEELS;
use std::f64::consts::TAU;

/// Encoder counts and the angles they represent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderReading {
    /// Wheel encoder counts (unwrapped, multi-turn).
    pub wheel_counts: [i64; N_WHEELS],
    /// Wheel angle = counts · 2π / counts_per_rev, rad.
    pub wheel_angle: [f64; N_WHEELS],
    /// Steering encoder counts (absolute, 0 = straight ahead).
    pub steering_counts: [i64; N_WHEELS],
    /// Steering angle = counts · 2π / counts_per_rev, rad.
    pub steering_angle: [f64; N_WHEELS],
}

/// Quantising encoders of the four drives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Encoders {
    wheel_resolution: f64,
    steering_resolution: f64,
}

impl Encoders {
    /// Resolutions 2π / counts_per_rev.
    pub fn new(config: &EncoderConfig) -> Self {
        Self {
            wheel_resolution: TAU / config.wheel_counts_per_rev as f64,
            steering_resolution: TAU / config.steering_counts_per_rev as f64,
        }
    }

    /// Wheel encoder resolution, rad/count.
    pub fn wheel_resolution(&self) -> f64 {
        self.wheel_resolution
    }

    /// Steering encoder resolution, rad/count.
    pub fn steering_resolution(&self) -> f64 {
        self.steering_resolution
    }

    /// Reads the encoders: an incremental encoder reports the last count
    /// edge passed, i.e. ⌊angle / resolution⌋.
    pub fn read(&self, state: &RobotState) -> EncoderReading {
        let quantise = |angle: f64, res: f64| (angle / res).floor() as i64;
        let wheel_counts = state
            .wheel_angle
            .map(|a| quantise(a, self.wheel_resolution));
        let steering_counts = state
            .steering_angle
            .map(|a| quantise(a, self.steering_resolution));
        EncoderReading {
            wheel_counts,
            wheel_angle: wheel_counts.map(|c| c as f64 * self.wheel_resolution),
            steering_counts,
            steering_angle: steering_counts.map(|c| c as f64 * self.steering_resolution),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_are_floored_to_whole_counts() {
        let enc = Encoders::new(&EncoderConfig {
            wheel_counts_per_rev: 1 << 17,
            steering_counts_per_rev: 1 << 12,
        });
        let res = TAU / 131_072.0;
        let state = RobotState {
            wheel_angle: [10.5 * res, -0.5 * res, 3.0 * TAU + 0.25 * res, 0.0],
            steering_angle: [1.0, -1.0, 0.0, 0.5],
            ..RobotState::default()
        };
        let r = enc.read(&state);
        assert_eq!(r.wheel_counts, [10, -1, 3 * 131_072, 0]);
        assert!((r.wheel_angle[0] - 10.0 * res).abs() < 1e-15);
        let sres = TAU / 4096.0;
        for i in 0..N_WHEELS {
            let err = state.steering_angle[i] - r.steering_angle[i];
            assert!(
                (0.0..sres).contains(&err),
                "quantisation error {err} in [0, {sres})"
            );
            let werr = state.wheel_angle[i] - r.wheel_angle[i];
            assert!((-1e-12..res).contains(&werr));
        }
    }
}
