//! All sensors of the simulated robot, fired on a deterministic tick schedule.

use super::encoders::{EncoderReading, Encoders};
use super::ground_truth::GroundTruthReading;
use super::imu::{Imu, ImuReading};
use super::schedule::fires_at_tick;
use crate::config::SimConfig;
use crate::simulator::RobotState;

/// What the sensors produce at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorOutputs {
    /// IMU sample, at `imu.rate_hz` (100 Hz: every 10th tick).
    pub imu: Option<ImuReading>,
    /// Ground truth, at `ground_truth.rate_hz` (60 Hz).
    pub ground_truth: Option<GroundTruthReading>,
    /// Encoders, every tick (they go out with the 1 kHz platform state).
    pub encoders: EncoderReading,
}

/// IMU, ground truth and encoders with their schedule.
#[derive(Debug, Clone)]
pub struct SensorSuite {
    tick_rate_hz: u32,
    imu_rate_hz: u32,
    ground_truth_rate_hz: u32,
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
        let ground_truth = fires_at_tick(tick, self.ground_truth_rate_hz, self.tick_rate_hz)
            .then(|| GroundTruthReading::from_state(state));
        SensorOutputs {
            imu,
            ground_truth,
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
