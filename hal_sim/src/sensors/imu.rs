//! IMU with on-board attitude filter (Xsens MTi class, §2.1.2), mounted at
//! the platform centre with its axes along the body axes.
//!
//! Gyro and accelerometer: ỹ_k = y_k + b_k + σ_d n_k with white noise
//! σ_d = N √f (noise density N, rate f) and a bias b_k = b_0 + random walk,
//! b_{k+1} = b_k + K √Δt n'_k. The accelerometer measures specific force,
//! f = a − g in the body frame, so a level robot at rest reads +g on z.
//! Orientation: roll and pitch as an AHRS gives them (true + white noise;
//! gravity keeps them from drifting), yaw with a slow constant drift and
//! white noise (no magnetometer on a planetary rover).

use crate::config::ImuConfig;
use crate::kinematic::body_motion::wrap_angle;
use crate::simulator::RobotState;
use etna_model::STANDARD_GRAVITY;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// ChaCha stream of the IMU, so that other sensors seeded from the same
/// seed draw independent numbers.
const IMU_STREAM: u64 = 1;

/// One IMU sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuReading {
    /// Simulated time of the sample, s.
    pub time: f64,
    /// Gyroscope (x, y, z), rad/s.
    pub angular_velocity: [f64; 3],
    /// Accelerometer specific force (x, y, z), m/s².
    pub linear_acceleration: [f64; 3],
    /// Orientation of the IMU's own filter (roll, pitch, yaw), rad.
    pub orientation_rpy: [f64; 3],
}

/// Stateful IMU model (bias random walk, yaw drift, seeded noise).
#[derive(Debug, Clone)]
pub struct Imu {
    rng: ChaCha8Rng,
    gyro_sigma: f64,
    accel_sigma: f64,
    gyro_walk_sigma: f64,
    accel_walk_sigma: f64,
    roll_pitch_sigma: f64,
    yaw_sigma: f64,
    yaw_drift_rate: f64,
    gyro_bias: [f64; 3],
    accel_bias: [f64; 3],
}

impl Imu {
    /// IMU sampled at `config.rate_hz`, noise from `seed`.
    pub fn new(config: &ImuConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(IMU_STREAM);
        let rate = f64::from(config.rate_hz);
        let dt = 1.0 / rate;
        Self {
            rng,
            gyro_sigma: config.gyro_noise_density * rate.sqrt(),
            accel_sigma: config.accel_noise_density * rate.sqrt(),
            gyro_walk_sigma: config.gyro_bias_random_walk * dt.sqrt(),
            accel_walk_sigma: config.accel_bias_random_walk * dt.sqrt(),
            roll_pitch_sigma: config.roll_pitch_noise,
            yaw_sigma: config.yaw_noise,
            yaw_drift_rate: config.yaw_drift_rate,
            gyro_bias: config.gyro_bias,
            accel_bias: config.accel_bias,
        }
    }

    /// Per-sample white-noise standard deviations (gyro rad/s, accel m/s²).
    pub fn noise_std(&self) -> (f64, f64) {
        (self.gyro_sigma, self.accel_sigma)
    }

    /// Current gyro bias, rad/s.
    pub fn gyro_bias(&self) -> [f64; 3] {
        self.gyro_bias
    }

    /// Current accelerometer bias, m/s².
    pub fn accel_bias(&self) -> [f64; 3] {
        self.accel_bias
    }

    fn normal(&mut self) -> f64 {
        self.rng.sample(StandardNormal)
    }

    /// Takes one sample of the true state (then advances the biases).
    pub fn sample(&mut self, state: &RobotState) -> ImuReading {
        let [roll, pitch, yaw] = state.orientation_rpy;
        // Gravity (0, 0, −g) of the world seen in the body frame is
        // −g · (third row of R_z R_y R_x); specific force subtracts it.
        let gravity_up = [
            -pitch.sin(),
            roll.sin() * pitch.cos(),
            roll.cos() * pitch.cos(),
        ];
        // Draw order is fixed (gyro x, y, z, accel x, y, z, …): determinism.
        let mut angular_velocity = state.body_angular_velocity;
        for (k, w) in angular_velocity.iter_mut().enumerate() {
            *w += self.gyro_bias[k] + self.gyro_sigma * self.normal();
        }
        let mut linear_acceleration = state.body_linear_acceleration;
        for (k, a) in linear_acceleration.iter_mut().enumerate() {
            *a += STANDARD_GRAVITY * gravity_up[k]
                + self.accel_bias[k]
                + self.accel_sigma * self.normal();
        }
        let orientation_rpy = [
            roll + self.roll_pitch_sigma * self.normal(),
            pitch + self.roll_pitch_sigma * self.normal(),
            wrap_angle(yaw + self.yaw_drift_rate * state.time + self.yaw_sigma * self.normal()),
        ];
        for k in 0..3 {
            self.gyro_bias[k] += self.gyro_walk_sigma * self.normal();
        }
        for k in 0..3 {
            self.accel_bias[k] += self.accel_walk_sigma * self.normal();
        }
        ImuReading {
            time: state.time,
            angular_velocity,
            linear_acceleration,
            orientation_rpy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quiet_bias_config() -> ImuConfig {
        ImuConfig {
            gyro_bias_random_walk: 0.0,
            accel_bias_random_walk: 0.0,
            ..ImuConfig::default()
        }
    }

    fn mean_std(values: &[f64]) -> (f64, f64) {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var.sqrt())
    }

    #[test]
    fn white_noise_std_and_bias_mean_match_the_configuration_over_100k_samples() {
        let config = quiet_bias_config();
        let mut imu = Imu::new(&config, 7);
        let state = RobotState {
            body_angular_velocity: [0.0, 0.0, 0.2],
            ..RobotState::default()
        };
        let n = 100_000;
        let mut gyro = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        let mut accel = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        for k in 0..n {
            let r = imu.sample(&state);
            for a in 0..3 {
                gyro[a][k] = r.angular_velocity[a];
                accel[a][k] = r.linear_acceleration[a];
            }
        }
        let sigma_g = config.gyro_noise_density * 10.0; // √100 Hz
        let sigma_a = config.accel_noise_density * 10.0;
        for a in 0..3 {
            let (mean, std) = mean_std(&gyro[a]);
            assert!(
                (std / sigma_g - 1.0).abs() < 0.10,
                "gyro {a}: std {std} vs {sigma_g}"
            );
            let expected = state.body_angular_velocity[a] + config.gyro_bias[a];
            // 5 standard errors of the mean.
            assert!(
                (mean - expected).abs() < 5.0 * sigma_g / (n as f64).sqrt(),
                "gyro {a} mean {mean}"
            );
            let (mean, std) = mean_std(&accel[a]);
            assert!(
                (std / sigma_a - 1.0).abs() < 0.10,
                "accel {a}: std {std} vs {sigma_a}"
            );
            let expected = if a == 2 { STANDARD_GRAVITY } else { 0.0 } + config.accel_bias[a];
            assert!(
                (mean - expected).abs() < 5.0 * sigma_a / (n as f64).sqrt(),
                "accel {a} mean {mean}"
            );
        }
    }

    #[test]
    fn bias_random_walk_variance_grows_linearly_with_time() {
        // Var(b_n − b_0) = K² n Δt; over 400 independent seeds after 250 samples.
        let config = ImuConfig::default();
        let (steps, seeds) = (250, 400);
        let state = RobotState::default();
        let drift: Vec<f64> = (0..seeds)
            .map(|seed| {
                let mut imu = Imu::new(&config, seed);
                for _ in 0..steps {
                    imu.sample(&state);
                }
                imu.gyro_bias()[0] - config.gyro_bias[0]
            })
            .collect();
        let var = drift.iter().map(|d| d * d).sum::<f64>() / seeds as f64;
        let expected = config.gyro_bias_random_walk.powi(2) * steps as f64 / 100.0;
        // Relative std error of a variance estimate from 400 samples ≈ 7 %.
        assert!((var / expected - 1.0).abs() < 0.25, "{var} vs {expected}");
    }

    #[test]
    fn accelerometer_sees_gravity_rotate_with_roll_and_pitch() {
        let config = ImuConfig {
            accel_noise_density: 0.0,
            accel_bias: [0.0; 3],
            accel_bias_random_walk: 0.0,
            ..ImuConfig::default()
        };
        let mut imu = Imu::new(&config, 1);
        let state = RobotState {
            orientation_rpy: [0.0, std::f64::consts::FRAC_PI_2, 0.0],
            ..RobotState::default()
        };
        // Nose pitched down by 90° (positive pitch about y): +x of the body points down,
        // so the upward specific force appears on −x.
        let f = imu.sample(&state).linear_acceleration;
        assert!(
            (f[0] + STANDARD_GRAVITY).abs() < 1e-12 && f[2].abs() < 1e-12,
            "{f:?}"
        );
    }

    #[test]
    fn yaw_drifts_at_the_configured_rate() {
        let config = ImuConfig {
            yaw_noise: 0.0,
            ..ImuConfig::default()
        };
        let mut imu = Imu::new(&config, 1);
        let state = RobotState {
            time: 3600.0,
            orientation_rpy: [0.0, 0.0, 0.5],
            ..RobotState::default()
        };
        let yaw = imu.sample(&state).orientation_rpy[2];
        assert!((yaw - (0.5 + config.yaw_drift_rate * 3600.0)).abs() < 1e-12);
    }

    #[test]
    fn same_seed_same_samples_other_seed_other_samples() {
        let config = ImuConfig::default();
        let state = RobotState::default();
        let run = |seed| {
            let mut imu = Imu::new(&config, seed);
            (0..100).map(|_| imu.sample(&state)).collect::<Vec<_>>()
        };
        assert_eq!(run(42), run(42));
        let (a, b) = (run(42), run(43));
        assert!(a
            .iter()
            .zip(b.iter())
            .all(|(x, y)| x.angular_velocity != y.angular_velocity));
    }
}
