//! Pose from wheel odometry and the IMU yaw rate (ekf v1; Fig. 4.1 without
//! the visual-odometry update and the slip model, which come later).
//!
//! Each step takes the wheel-odometry body velocity of Eq. (2.9), replaces
//! its yaw rate by the gyro's when a fresh gyro sample is given (wheel
//! odometry is poorest in yaw: skid steering scrubs the wheels), and
//! integrates the pose exactly on SE(2) assuming a constant body twist over
//! the step. The pose covariance is diagonal and grows by the process noise
//! documented on [`OdometryPoseConfig`].

use etna_model::platform::odometry::{DegenerateGeometry, WheelOdometry};
use etna_model::platform::{PlatformModel, N_WHEELS};
use serde::Deserialize;

/// Process noise of the odometry pose estimator, as continuous-time
/// random-walk densities (variance growth per second).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryPoseConfig {
    /// Translational noise density at standstill, m²/s. Default 1e-6
    /// (1 mm/√s: encoder quantisation and bogie jitter).
    pub translation_noise: f64,
    /// Translational noise per speed, m²/s per (m/s)²: Var grows by
    /// (translation_noise + translation_noise_per_speed · (v_x² + v_y²)) dt.
    /// Default 0.01, i.e. 10 % of the distance as 1σ per √s at 1 m/s, the
    /// order of the slip the thesis measures on soft soil (§4.1).
    pub translation_noise_per_speed: f64,
    /// Yaw noise density when ω comes from wheel odometry, rad²/s, per (rad/s)²
    /// plus a floor: Var θ grows by (yaw_noise_odometry + 0.04 ω²) dt. Default 1e-4.
    pub yaw_noise_odometry: f64,
    /// Yaw noise density when ω comes from the gyro, rad²/s. Default 1e-6
    /// (angle random walk of an automotive-grade MEMS gyro, ≈ 0.06 °/√s).
    pub yaw_noise_gyro: f64,
}

impl Default for OdometryPoseConfig {
    fn default() -> Self {
        Self {
            translation_noise: 1e-6,
            translation_noise_per_speed: 0.01,
            yaw_noise_odometry: 1e-4,
            yaw_noise_gyro: 1e-6,
        }
    }
}

/// Relative yaw noise of wheel odometry per (rad/s)² (20 % of ω as 1σ).
const ODOMETRY_YAW_NOISE_PER_RATE: f64 = 0.04;

impl OdometryPoseConfig {
    /// Refuses negative or non-finite densities, naming the key.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (key, v) in [
            ("translation_noise", self.translation_noise),
            (
                "translation_noise_per_speed",
                self.translation_noise_per_speed,
            ),
            ("yaw_noise_odometry", self.yaw_noise_odometry),
            ("yaw_noise_gyro", self.yaw_noise_gyro),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, format!("`{key}` must be finite and ≥ 0, got {v}")));
            }
        }
        Ok(())
    }
}

/// Where the yaw rate of a step came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum YawRateSource {
    /// The wheel odometry (no fresh gyro sample).
    Odometry,
    /// The IMU gyro.
    Gyro,
}

/// State of the estimator after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseEstimate {
    /// ξ = (x, y, θ) in the world frame, θ continuous.
    pub pose: [f64; 3],
    /// Body velocity used for the step (v_x, v_y, ω).
    pub velocity: [f64; 3],
    /// Diagonal of the pose covariance (σ_x², σ_y², σ_θ²).
    pub covariance: [f64; 3],
    /// Wheel-odometry residual of the step, m/s (see `OdometryEstimate`).
    pub residual: f64,
    /// Source of ω.
    pub yaw_source: YawRateSource,
}

/// Exact SE(2) displacement in the body frame for a constant twist over `dt`.
pub fn se2_body_displacement(velocity: &[f64; 3], dt: f64) -> [f64; 3] {
    let [vx, vy, w] = *velocity;
    let a = w * dt;
    // sin(a)/a and (1 − cos a)/a, with Taylor series near a = 0.
    let (s, c) = if a.abs() < 1e-6 {
        (1.0 - a * a / 6.0, a / 2.0 - a * a * a / 24.0)
    } else {
        (a.sin() / a, (1.0 - a.cos()) / a)
    };
    [dt * (s * vx - c * vy), dt * (c * vx + s * vy), a]
}

/// Odometry pose estimator: immutable odometry model plus the pose state.
#[derive(Debug, Clone, PartialEq)]
pub struct OdometryPoseEstimator {
    odometry: WheelOdometry,
    config: OdometryPoseConfig,
    state: PoseEstimate,
}

impl OdometryPoseEstimator {
    /// Starts at `pose` with zero covariance.
    pub fn new(
        model: &PlatformModel,
        config: &OdometryPoseConfig,
        pose: [f64; 3],
    ) -> Result<Self, DegenerateGeometry> {
        Ok(Self {
            odometry: WheelOdometry::new(model)?,
            config: *config,
            state: PoseEstimate {
                pose,
                velocity: [0.0; 3],
                covariance: [0.0; 3],
                residual: 0.0,
                yaw_source: YawRateSource::Odometry,
            },
        })
    }

    /// Resets the pose (e.g. to ground truth) with the given covariance diagonal.
    pub fn reset(&mut self, pose: [f64; 3], covariance: [f64; 3]) {
        self.state.pose = pose;
        self.state.covariance = covariance;
    }

    /// The latest estimate.
    pub fn estimate(&self) -> &PoseEstimate {
        &self.state
    }

    /// Advances by `dt` s with measured steering angles (rad), wheel speeds
    /// (rad/s) and, if fresh, the gyro yaw rate (rad/s). A non-finite input
    /// or dt ≤ 0 leaves the pose unchanged.
    pub fn step(
        &mut self,
        dt: f64,
        steering: &[f64; N_WHEELS],
        wheel_speed: &[f64; N_WHEELS],
        gyro_yaw_rate: Option<f64>,
    ) -> &PoseEstimate {
        let finite = steering
            .iter()
            .chain(wheel_speed.iter())
            .all(|v| v.is_finite());
        if !(dt > 0.0 && dt.is_finite() && finite) {
            return &self.state;
        }
        let odo = self.odometry.estimate(steering, wheel_speed);
        let mut velocity = odo.velocity;
        let c = &self.config;
        let (source, yaw_density) = match gyro_yaw_rate {
            Some(w) if w.is_finite() => {
                velocity[2] = w;
                (YawRateSource::Gyro, c.yaw_noise_gyro)
            }
            _ => (
                YawRateSource::Odometry,
                c.yaw_noise_odometry + ODOMETRY_YAW_NOISE_PER_RATE * velocity[2] * velocity[2],
            ),
        };
        let d = se2_body_displacement(&velocity, dt);
        let [x, y, th] = self.state.pose;
        let (s, co) = th.sin_cos();
        let dx = co * d[0] - s * d[1];
        let dy = s * d[0] + co * d[1];
        // Diagonal of F P Fᵀ + Q dt with ∂x⁺/∂θ = −Δy, ∂y⁺/∂θ = Δx; the
        // cross-covariances are dropped (a diagonal, conservative growth).
        let p = self.state.covariance;
        let speed2 = velocity[0] * velocity[0] + velocity[1] * velocity[1];
        let q_t = (c.translation_noise + c.translation_noise_per_speed * speed2) * dt;
        self.state = PoseEstimate {
            pose: [x + dx, y + dy, th + d[2]],
            velocity,
            covariance: [
                p[0] + dy * dy * p[2] + q_t,
                p[1] + dx * dx * p[2] + q_t,
                p[2] + yaw_density * dt,
            ],
            residual: odo.residual,
            yaw_source: source,
        };
        &self.state
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_model::platform::velocity_kinematics::wheel_steering;
    use std::f64::consts::PI;

    fn wheels(model: &PlatformModel, v: &[f64; 3]) -> ([f64; 4], [f64; 4]) {
        let s = wheel_steering(model, v);
        let mut phi = [0.0; 4];
        let mut w = [0.0; 4];
        for i in 0..4 {
            phi[i] = s[i].angle;
            w[i] = s[i].speed / model.wheel_radius;
        }
        (phi, w)
    }

    #[test]
    fn se2_displacement_matches_the_arc_geometry() {
        // Quarter circle of radius 1 at 1 m/s: displacement (1, 1, π/2).
        let d = se2_body_displacement(&[1.0, 0.0, 1.0], PI / 2.0);
        assert!((d[0] - 1.0).abs() < 1e-12 && (d[1] - 1.0).abs() < 1e-12);
        // Straight: exact.
        let d = se2_body_displacement(&[0.3, -0.1, 0.0], 2.0);
        assert_eq!(d, [0.6, -0.2, 0.0]);
        // Series branch against the cancellation-free closed form
        // (1 − cos a)/a = 2 sin²(a/2)/a just below the switch.
        let w = 0.99e-6;
        let b = se2_body_displacement(&[0.3, 0.2, w], 1.0);
        let (s, c) = (w.sin() / w, 2.0 * (w / 2.0).sin().powi(2) / w);
        assert!((b[0] - (s * 0.3 - c * 0.2)).abs() < 1e-15);
        assert!((b[1] - (c * 0.3 + s * 0.2)).abs() < 1e-15);
    }

    #[test]
    fn driving_a_circle_with_exact_wheel_data_returns_to_the_start() {
        let m = PlatformModel::lru();
        let mut est =
            OdometryPoseEstimator::new(&m, &OdometryPoseConfig::default(), [1.0, 2.0, 0.5])
                .unwrap();
        // Radius 1.5 m at 0.3 m/s, 10 ms steps; one lap = 2π · 1.5 / 0.3 s = 3141.59… steps.
        let v = [0.3, 0.0, 0.2];
        let (phi, w) = wheels(&m, &v);
        let dt = 2.0 * PI / 0.2 / 3000.0;
        let mut max_cov_x = 0.0f64;
        for k in 0..3000 {
            let e = est.step(dt, &phi, &w, None);
            assert!(e.residual < 1e-12);
            assert!(e.covariance[0] >= max_cov_x);
            max_cov_x = e.covariance[0];
            if k == 1499 {
                // Half a lap: opposite side of the circle, 2 R away along the start normal.
                let (s, c) = 0.5f64.sin_cos();
                assert!((e.pose[0] - (1.0 - 3.0 * s)).abs() < 1e-9, "{e:?}");
                assert!((e.pose[1] - (2.0 + 3.0 * c)).abs() < 1e-9, "{e:?}");
            }
        }
        let e = est.estimate();
        assert!(
            (e.pose[0] - 1.0).abs() < 1e-9 && (e.pose[1] - 2.0).abs() < 1e-9,
            "{e:?}"
        );
        assert!((e.pose[2] - (0.5 + 2.0 * PI)).abs() < 1e-9);
        assert_eq!(e.yaw_source, YawRateSource::Odometry);
        assert!(e.covariance.iter().all(|&c| c > 0.0));
    }

    #[test]
    fn gyro_yaw_rate_replaces_the_odometry_one() {
        let m = PlatformModel::lru();
        let mut est =
            OdometryPoseEstimator::new(&m, &OdometryPoseConfig::default(), [0.0; 3]).unwrap();
        let (phi, w) = wheels(&m, &[0.3, 0.0, 0.0]);
        let e = *est.step(0.1, &phi, &w, Some(0.5));
        assert_eq!(e.yaw_source, YawRateSource::Gyro);
        assert!((e.pose[2] - 0.05).abs() < 1e-15);
        assert_eq!(e.velocity[2], 0.5);
        // Gyro yaw variance grows by its own density: 1e-6 · 0.1.
        assert!((e.covariance[2] - 1e-7).abs() < 1e-20);
        // Without gyro: straight odometry, yaw variance grows by 1e-4 · 0.1.
        let e2 = *est.step(0.1, &phi, &w, None);
        assert!((e2.pose[2] - 0.05).abs() < 1e-12);
        assert!((e2.covariance[2] - (1e-7 + 1e-5)).abs() < 1e-15);
    }

    #[test]
    fn bad_input_leaves_the_pose_unchanged() {
        let m = PlatformModel::lru();
        let mut est =
            OdometryPoseEstimator::new(&m, &OdometryPoseConfig::default(), [0.0; 3]).unwrap();
        let before = *est.estimate();
        est.step(0.01, &[f64::NAN, 0.0, 0.0, 0.0], &[1.0; 4], None);
        est.step(-0.01, &[0.0; 4], &[1.0; 4], None);
        assert_eq!(*est.estimate(), before);
    }
}
