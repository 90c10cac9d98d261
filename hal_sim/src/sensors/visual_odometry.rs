//! Visual odometry (the LRU's stereo VO, 14 Hz, §2.1.2): pose deltas of the
//! platform centre between consecutive frames, expressed in the body frame
//! at the start of the interval, with seeded white noise growing with the
//! distance travelled and occasional tracking dropouts.
//!
//! A dropout reports `valid = false` and keeps the reference frame, so the
//! next successful delta spans the whole gap (as a keyframe-based VO does
//! after re-localising against its last keyframe).
//!
//! Fault injection for tests: `dropouts` windows in which tracking is lost,
//! and `outliers`, deltas off by a jump (a wrong feature match).

use crate::config::{VoConfig, VoOutlier};
use crate::simulator::RobotState;
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// ChaCha stream of the VO (the IMU uses 1, the ground truth 3).
const VO_STREAM: u64 = 2;

/// One VO output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VoReading {
    /// Ticks the delta spans (since the last successful frame).
    pub interval_ticks: u64,
    /// Translation in the body frame of the interval start, m.
    pub delta_position: [f64; 3],
    /// Rotation over the interval (roll, pitch, yaw of R_startᵀ R_end), rad.
    pub delta_rpy: [f64; 3],
    /// Variances of (dx, dy, dz, droll, dpitch, dyaw), m², rad².
    pub variance: [f64; 6],
    /// Tracking succeeded.
    pub valid: bool,
}

/// Stateful VO model.
#[derive(Debug, Clone)]
pub struct VisualOdometry {
    rng: ChaCha8Rng,
    config: VoConfig,
    reference: Option<(u64, Vector3<f64>, Rotation3<f64>)>,
    /// `config.outliers` by time, and how many of them have been injected.
    outliers: Vec<VoOutlier>,
    injected: usize,
}

fn rotation(rpy: &[f64; 3]) -> Rotation3<f64> {
    Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

impl VisualOdometry {
    /// VO as configured, noise and dropouts from `seed`.
    pub fn new(config: &VoConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(VO_STREAM);
        let mut outliers = config.outliers.clone();
        outliers.sort_by(|a, b| a.t.total_cmp(&b.t));
        Self {
            rng,
            config: config.clone(),
            reference: None,
            outliers,
            injected: 0,
        }
    }

    fn normal(&mut self) -> f64 {
        self.rng.sample(StandardNormal)
    }

    /// Processes the frame taken at `tick` of the true state. The first
    /// frame only sets the reference (returns `None`).
    pub fn sample(&mut self, tick: u64, state: &RobotState) -> Option<VoReading> {
        let p = Vector3::from(state.position);
        let r = rotation(&state.orientation_rpy);
        let Some((t0, p0, r0)) = self.reference else {
            self.reference = Some((tick, p, r));
            return None;
        };
        // Draw order fixed (dropout, then six noises) for determinism.
        let dropout = self.rng.random::<f64>() < self.config.dropout_probability;
        let noise: [f64; 6] = std::array::from_fn(|_| self.normal());
        let t = tick as f64 * etna_contracts::TICK_S;
        let in_window = self.config.dropouts.iter().any(|w| w[0] <= t && t < w[1]);
        if dropout || in_window {
            return Some(VoReading {
                interval_ticks: tick - t0,
                delta_position: [0.0; 3],
                delta_rpy: [0.0; 3],
                variance: [0.0; 6],
                valid: false,
            });
        }
        let dp = r0.inverse() * (p - p0);
        let (droll, dpitch, dyaw) = (r0.inverse() * r).euler_angles();
        let sigma_t =
            self.config.translation_noise + self.config.translation_noise_per_metre * dp.norm();
        let sigma_r = self.config.rotation_noise;
        self.reference = Some((tick, p, r));
        let jump = match self.outliers.get(self.injected) {
            Some(o) if o.t <= t => {
                self.injected += 1;
                o.jump_m
            }
            _ => 0.0,
        };
        Some(VoReading {
            interval_ticks: tick - t0,
            delta_position: [
                dp.x + sigma_t * noise[0] + jump,
                dp.y + sigma_t * noise[1],
                dp.z + sigma_t * noise[2],
            ],
            delta_rpy: [
                droll + sigma_r * noise[3],
                dpitch + sigma_r * noise[4],
                dyaw + sigma_r * noise[5],
            ],
            variance: [
                sigma_t * sigma_t,
                sigma_t * sigma_t,
                sigma_t * sigma_t,
                sigma_r * sigma_r,
                sigma_r * sigma_r,
                sigma_r * sigma_r,
            ],
            valid: true,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moving_state(t: f64) -> RobotState {
        // Constant-speed arc: v = 0.3 m/s, ω = 0.2 rad/s, from (1, 2, 0) heading 0.5.
        let (v, w, th0) = (0.3, 0.2, 0.5);
        let th = th0 + w * t;
        RobotState {
            time: t,
            position: [
                1.0 + v / w * (th.sin() - th0.sin()),
                2.0 - v / w * (th.cos() - th0.cos()),
                0.0,
            ],
            orientation_rpy: [0.0, 0.0, th],
            ..RobotState::default()
        }
    }

    #[test]
    fn noise_free_deltas_compose_to_the_true_displacement() {
        let config = VoConfig {
            translation_noise: 0.0,
            translation_noise_per_metre: 0.0,
            rotation_noise: 0.0,
            dropout_probability: 0.0,
            ..VoConfig::default()
        };
        let mut vo = VisualOdometry::new(&config, 3);
        let (mut p, mut yaw) = (Vector3::new(1.0, 2.0, 0.0), 0.5);
        let start = moving_state(0.0);
        assert!(vo.sample(0, &start).is_none());
        let mut last_tick = 0;
        for k in 1..=14 {
            let tick = k * 1000 / 14;
            let r = vo.sample(tick, &moving_state(tick as f64 * 1e-3)).unwrap();
            assert!(r.valid);
            assert_eq!(r.interval_ticks, tick - last_tick);
            last_tick = tick;
            p += rotation(&[0.0, 0.0, yaw]) * Vector3::from(r.delta_position);
            yaw += r.delta_rpy[2];
        }
        let truth = moving_state(last_tick as f64 * 1e-3);
        assert!((p - Vector3::from(truth.position)).norm() < 1e-12);
        assert!((yaw - truth.orientation_rpy[2]).abs() < 1e-12);
    }

    #[test]
    fn dropouts_occur_at_the_configured_rate_and_the_next_delta_spans_the_gap() {
        let config = VoConfig::default();
        let mut vo = VisualOdometry::new(&config, 9);
        vo.sample(0, &moving_state(0.0));
        let n = 20_000u64;
        let (mut dropped, mut after_gap_ok) = (0, 0);
        let mut previous_valid = true;
        for k in 1..=n {
            let r = vo.sample(k * 71, &moving_state(k as f64 * 0.071)).unwrap();
            if !r.valid {
                dropped += 1;
            } else if !previous_valid {
                assert!(r.interval_ticks >= 142, "{}", r.interval_ticks);
                after_gap_ok += 1;
            }
            previous_valid = r.valid;
        }
        let rate = dropped as f64 / n as f64;
        let p = config.dropout_probability;
        let se = (p * (1.0 - p) / n as f64).sqrt();
        assert!((rate - p).abs() < 5.0 * se, "dropout rate {rate} vs {p}");
        assert!(after_gap_ok > 0);
    }

    #[test]
    fn injected_dropout_windows_and_outliers() {
        let config = VoConfig {
            translation_noise: 0.0,
            translation_noise_per_metre: 0.0,
            rotation_noise: 0.0,
            dropout_probability: 0.0,
            dropouts: vec![[1.0, 2.0]],
            outliers: vec![VoOutlier {
                t: 3.0,
                jump_m: 1.0,
            }],
            ..VoConfig::default()
        };
        let mut vo = VisualOdometry::new(&config, 3);
        vo.sample(0, &moving_state(0.0));
        let mut last_valid = 0;
        for k in 1..=60u64 {
            let tick = k * 71;
            let t = tick as f64 * 1e-3;
            let r = vo.sample(tick, &moving_state(t)).unwrap();
            assert_eq!(r.valid, !(1.0..2.0).contains(&t), "t = {t}");
            if r.valid {
                assert_eq!(r.interval_ticks, tick - last_valid);
                // Only the first frame at or after 3 s jumps.
                let truth_dx = {
                    let mut quiet = config.clone();
                    quiet.outliers.clear();
                    quiet.dropouts.clear();
                    let mut v = VisualOdometry::new(&quiet, 3);
                    v.sample(last_valid, &moving_state(last_valid as f64 * 1e-3));
                    v.sample(tick, &moving_state(t)).unwrap().delta_position[0]
                };
                let jump = r.delta_position[0] - truth_dx;
                let first_after = t >= 3.0 && t - 0.071 < 3.0;
                let expected = if first_after { 1.0 } else { 0.0 };
                assert!((jump - expected).abs() < 1e-12, "t = {t}: jump {jump}");
                last_valid = tick;
            }
        }
    }

    #[test]
    fn translation_noise_has_the_configured_standard_deviation() {
        let config = VoConfig {
            dropout_probability: 0.0,
            ..VoConfig::default()
        };
        let mut vo = VisualOdometry::new(&config, 4);
        let still = RobotState::default();
        vo.sample(0, &still);
        let xs: Vec<f64> = (1..=20_000)
            .map(|k| vo.sample(k * 71, &still).unwrap().delta_position[0])
            .collect();
        let std = (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt();
        assert!((std / config.translation_noise - 1.0).abs() < 0.05, "{std}");
    }
}
