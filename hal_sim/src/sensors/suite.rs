//! All sensors of the simulated robot, fired on a deterministic tick schedule.

use super::encoders::{EncoderReading, Encoders};
use super::ground_truth::GroundTruthReading;
use super::imu::{Imu, ImuReading};
use super::schedule::fires_at_tick;
use super::visual_odometry::{VisualOdometry, VoReading};
use crate::config::SimConfig;
use crate::simulator::RobotState;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// ChaCha stream of the ground-truth position noise.
const GROUND_TRUTH_STREAM: u64 = 3;

/// What the sensors produce at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorOutputs {
    /// IMU sample, at `imu.rate_hz` (100 Hz: every 10th tick).
    pub imu: Option<ImuReading>,
    /// Ground truth, at `ground_truth.rate_hz` (60 Hz), position noise per
    /// `ground_truth.position_noise`.
    pub ground_truth: Option<GroundTruthReading>,
    /// Visual odometry, at `vo.rate_hz` (14 Hz) from its second frame on.
    pub vo: Option<VoReading>,
    /// Encoders, every tick (they go out with the 1 kHz platform state).
    pub encoders: EncoderReading,
}

/// IMU, ground truth and encoders with their schedule.
#[derive(Debug, Clone)]
pub struct SensorSuite {
    tick_rate_hz: u32,
    imu_rate_hz: u32,
    ground_truth_rate_hz: u32,
    ground_truth_noise: f64,
    ground_truth_rng: ChaCha8Rng,
    vo_rate_hz: Option<u32>,
    vo: VisualOdometry,
    imu: Imu,
    encoders: Encoders,
}

impl SensorSuite {
    /// Sensors as configured, noise seeded from `config.seed`.
    pub fn new(config: &SimConfig) -> Self {
        Self {
            tick_rate_hz: config.tick_rate_hz,
            imu_rate_hz: config.imu.rate_hz,
            ground_truth_rate_hz: config.ground_truth.rate_hz,
            ground_truth_noise: config.ground_truth.position_noise,
            ground_truth_rng: {
                let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
                rng.set_stream(GROUND_TRUTH_STREAM);
                rng
            },
            vo_rate_hz: config.vo.enabled.then_some(config.vo.rate_hz),
            vo: VisualOdometry::new(&config.vo, config.seed),
            imu: Imu::new(&config.imu, config.seed),
            encoders: Encoders::new(&config.encoders),
        }
    }

    /// Samples the sensors due at `tick` (ticks count from 0 at
    /// `tick_rate_hz`) from the state after that tick's step. Call once per
    /// tick in order: the IMU's bias walk advances with each IMU sample.
    pub fn sample(&mut self, tick: u64, state: &RobotState) -> SensorOutputs {
        let imu = fires_at_tick(tick, self.imu_rate_hz, self.tick_rate_hz)
            .then(|| self.imu.sample(state));
        let ground_truth =
            fires_at_tick(tick, self.ground_truth_rate_hz, self.tick_rate_hz).then(|| {
                let mut g = GroundTruthReading::from_state(state);
                if self.ground_truth_noise > 0.0 {
                    for p in &mut g.position {
                        let n: f64 = self.ground_truth_rng.sample(StandardNormal);
                        *p += self.ground_truth_noise * n;
                    }
                }
                g
            });
        let vo = match self.vo_rate_hz {
            Some(rate) if fires_at_tick(tick, rate, self.tick_rate_hz) => {
                self.vo.sample(tick, state)
            }
            _ => None,
        };
        SensorOutputs {
            imu,
            ground_truth,
            vo,
            encoders: self.encoders.read(state),
        }
    }

    /// The IMU model (bias inspection).
    pub fn imu(&self) -> &Imu {
        &self.imu
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_second_gives_100_imu_and_60_ground_truth_samples() {
        let mut suite = SensorSuite::new(&SimConfig::default());
        let state = RobotState::default();
        let outputs: Vec<_> = (0..1000).map(|t| suite.sample(t, &state)).collect();
        assert_eq!(outputs.iter().filter(|o| o.imu.is_some()).count(), 100);
        assert_eq!(
            outputs.iter().filter(|o| o.ground_truth.is_some()).count(),
            60
        );
        assert!(outputs[0].imu.is_some() && outputs[10].imu.is_some() && outputs[5].imu.is_none());
        assert!(outputs[17].ground_truth.is_some() && outputs[16].ground_truth.is_none());
    }

    #[test]
    fn vo_fires_at_14_hz_and_dgps_noise_has_its_standard_deviation() {
        let config = SimConfig {
            ground_truth: crate::config::GroundTruthConfig {
                rate_hz: 100,
                position_noise: 0.1,
            },
            ..SimConfig::default()
        };
        let mut suite = SensorSuite::new(&config);
        let state = RobotState {
            position: [3.0, -1.0, 0.2],
            ..RobotState::default()
        };
        let outputs: Vec<_> = (0..100_000).map(|t| suite.sample(t, &state)).collect();
        // The first VO frame only sets the reference: 14 per second from then on.
        let vo = outputs.iter().filter(|o| o.vo.is_some()).count();
        assert_eq!(vo, 1400 - 1);
        let errors: Vec<f64> = outputs
            .iter()
            .filter_map(|o| o.ground_truth)
            .map(|g| g.position[0] - 3.0)
            .collect();
        let std = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        assert!((std / 0.1 - 1.0).abs() < 0.05, "DGPS noise std {std}");
    }

    #[test]
    fn same_seed_same_outputs_other_seed_different() {
        let state = RobotState {
            body_angular_velocity: [0.0, 0.0, 0.1],
            ..RobotState::default()
        };
        let run = |seed| {
            let config = SimConfig {
                seed,
                ..SimConfig::default()
            };
            let mut suite = SensorSuite::new(&config);
            (0..200)
                .map(|t| suite.sample(t, &state))
                .collect::<Vec<_>>()
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}
