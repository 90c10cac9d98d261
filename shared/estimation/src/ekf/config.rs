//! Configuration of the pose EKF (the scenario's `[estimator]` sub-tables):
//! process noise, initial uncertainty, and per input its noise, mask, gate
//! and timeout. Parsed once; [`crate::ekf::EkfModel`] turns it into the
//! immutable model the filter runs on.

use serde::Deserialize;

/// A component of the pose or body twist a sensor can feed (the
/// robot_localization `*_config` mask, by name).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Component {
    /// World x, m.
    X,
    /// World y, m.
    Y,
    /// World z, m.
    Z,
    /// Roll φ (Z-Y-X Euler angles), rad.
    Roll,
    /// Pitch, rad.
    Pitch,
    /// Yaw θ, rad.
    Yaw,
    /// Body velocity x, m/s.
    Vx,
    /// Body velocity y, m/s.
    Vy,
    /// Body velocity z, m/s.
    Vz,
    /// Body roll rate, rad/s.
    Vroll,
    /// Body pitch rate, rad/s.
    Vpitch,
    /// Body yaw rate, rad/s.
    Vyaw,
}

/// The six pose components, in measurement-row order.
pub const POSE_COMPONENTS: [Component; 6] = [
    Component::X,
    Component::Y,
    Component::Z,
    Component::Roll,
    Component::Pitch,
    Component::Yaw,
];

/// The six twist components, in measurement-row order.
pub const TWIST_COMPONENTS: [Component; 6] = [
    Component::Vx,
    Component::Vy,
    Component::Vz,
    Component::Vroll,
    Component::Vpitch,
    Component::Vyaw,
];

/// A configuration value the filter cannot run with: `table` is the
/// sub-table of `[estimator]` ("" for the section itself), `key` the key.
#[derive(Debug, Clone, PartialEq)]
pub struct EkfConfigError {
    /// Sub-table of `[estimator]`, e.g. "vo"; empty for the section itself.
    pub table: &'static str,
    /// The key.
    pub key: &'static str,
    /// Why it is refused.
    pub reason: String,
}

impl std::fmt::Display for EkfConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.table.is_empty() {
            write!(f, "`{}`: {}", self.key, self.reason)
        } else {
            write!(f, "`{}.{}`: {}", self.table, self.key, self.reason)
        }
    }
}

fn refuse(table: &'static str, key: &'static str, reason: String) -> EkfConfigError {
    EkfConfigError { table, key, reason }
}

fn positive(table: &'static str, key: &'static str, v: f64) -> Result<(), EkfConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(refuse(
            table,
            key,
            format!("must be finite and > 0, got {v}"),
        ))
    }
}

fn non_negative(table: &'static str, key: &'static str, v: f64) -> Result<(), EkfConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(refuse(
            table,
            key,
            format!("must be finite and ≥ 0, got {v}"),
        ))
    }
}

fn probability(table: &'static str, key: &'static str, v: f64) -> Result<(), EkfConfigError> {
    if v > 0.0 && v <= 1.0 {
        Ok(())
    } else {
        Err(refuse(
            table,
            key,
            format!("must be in (0, 1] (1 = no gate), got {v}"),
        ))
    }
}

/// Which rows of a six-row measurement `mask` selects, refusing components
/// outside `allowed` and repetitions.
pub fn mask_rows(
    table: &'static str,
    mask: &[Component],
    allowed: &[Component],
) -> Result<[bool; 6], EkfConfigError> {
    let mut rows = [false; 6];
    for c in mask {
        let Some(i) = allowed.iter().position(|a| a == c) else {
            return Err(refuse(
                table,
                "mask",
                format!("{c:?} is not measured by this input (it measures {allowed:?})"),
            ));
        };
        if rows[i] {
            return Err(refuse(table, "mask", format!("{c:?} listed twice")));
        }
        rows[i] = true;
    }
    Ok(rows)
}

/// Process noise of the IMU-driven prediction, continuous-time densities.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProcessNoiseConfig {
    /// Accelerometer white noise, m/s²/√Hz (velocity random walk).
    pub accel_noise_density: f64,
    /// Gyro white noise, rad/s/√Hz (angle random walk).
    pub gyro_noise_density: f64,
    /// Gyro bias random walk, rad/s²/√Hz.
    pub gyro_bias_random_walk: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_random_walk: f64,
    /// Velocity-scaled process noise (robot_localization's
    /// `dynamic_process_noise_covariance`): the velocity and attitude noise
    /// densities are multiplied by 1 + velocity_scaling · ‖v‖ / (1 m/s). 0 = off.
    pub velocity_scaling: f64,
    /// Noise densities while the IMU is silent (constant-velocity
    /// prediction): acceleration, m/s²/√Hz, and turn rate, rad/s/√Hz.
    pub silent_imu_accel_density: f64,
    /// See `silent_imu_accel_density`.
    pub silent_imu_rate_density: f64,
}

impl Default for ProcessNoiseConfig {
    fn default() -> Self {
        Self {
            // Twice the simulated MTi-class densities (hal_sim ImuConfig).
            accel_noise_density: 2.0e-3,
            gyro_noise_density: 1.0e-3,
            gyro_bias_random_walk: 2.0e-5,
            accel_bias_random_walk: 2.0e-4,
            velocity_scaling: 0.0,
            silent_imu_accel_density: 0.5,
            silent_imu_rate_density: 0.2,
        }
    }
}

/// Standard deviations of the state at the first fix.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialStdConfig {
    /// Position, m.
    pub position: f64,
    /// Velocity, m/s.
    pub velocity: f64,
    /// Roll and pitch, rad.
    pub roll_pitch: f64,
    /// Yaw, rad.
    pub yaw: f64,
    /// Gyro bias, rad/s.
    pub gyro_bias: f64,
    /// Accelerometer bias, m/s².
    pub accel_bias: f64,
}

impl Default for InitialStdConfig {
    fn default() -> Self {
        Self {
            position: 0.01,
            velocity: 0.05,
            roll_pitch: 0.02,
            yaw: 0.01,
            gyro_bias: 1.0e-3,
            accel_bias: 0.05,
        }
    }
}

/// `[estimator.imu]`: the prediction input, and the IMU's own attitude
/// (its AHRS roll and pitch: gravity keeps them from drifting) as an
/// absolute attitude measurement.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuInputConfig {
    /// An IMU silent for longer is timed out: the filter predicts with a
    /// constant-velocity model until it returns, s.
    pub timeout_s: f64,
    /// Attitude components the AHRS orientation feeds (roll, pitch, yaw);
    /// empty = none. The yaw of a magnetometer-free AHRS drifts: not by default.
    pub attitude_mask: Vec<Component>,
    /// Roll/pitch measurement noise, rad.
    pub roll_pitch_std: f64,
    /// Yaw measurement noise, rad.
    pub yaw_std: f64,
    /// Gate of the attitude update (chi-square probability).
    pub gate_probability: f64,
}

impl Default for ImuInputConfig {
    fn default() -> Self {
        Self {
            timeout_s: 0.05,
            attitude_mask: vec![Component::Roll, Component::Pitch],
            roll_pitch_std: 0.01,
            yaw_std: 0.02,
            gate_probability: 0.9999,
        }
    }
}

/// `[estimator.wheel_odometry]`: the (slip-aware) wheel-odometry body
/// velocity, measured in the plane of motion (Fig. 4.1: v_z = 0).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelOdometryInputConfig {
    /// Fuse it at all.
    pub enabled: bool,
    /// Update rate, Hz (divides 1000).
    pub rate_hz: u32,
    /// Components it feeds (vx, vy, vz).
    pub mask: Vec<Component>,
    /// Velocity noise floor per axis, m/s.
    pub velocity_std: f64,
    /// Velocity noise growing with the speed (unmodelled slip), –.
    ///
    /// Default 0.3. The WO error is slip: a bias that persists for seconds
    /// to minutes (loose soil, a slope), not white noise. Fused at 100 Hz as
    /// white noise, its σ has to stand for that correlation, so it is the
    /// true per-sample slip spread (a few % of the speed) times roughly
    /// √(rate × correlation time). Measured on the physics simulator's
    /// 95 m loop (`etna_long_range_short.toml`, plain WO off by 7.7 %), the
    /// final EKF error was 1.25 % of the distance at 0.05, 0.75 % at 0.15,
    /// 0.28 % at 0.3 and 0.15 % at 0.5; with WO off (VO + IMU only) 0.44 %.
    /// 0.3 keeps WO informative when VO drops out.
    pub velocity_std_per_speed: f64,
    /// Noise of the v_z = 0 pseudo-measurement, m/s.
    pub vz_std: f64,
    /// Gate (chi-square probability).
    pub gate_probability: f64,
    /// Timeout, s.
    pub timeout_s: f64,
}

impl Default for WheelOdometryInputConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rate_hz: 100,
            mask: vec![Component::Vx, Component::Vy, Component::Vz],
            velocity_std: 0.005,
            velocity_std_per_speed: 0.3,
            vz_std: 0.01,
            gate_probability: 0.9999,
            timeout_s: 0.1,
        }
    }
}

/// `[estimator.vo]`: visual-odometry pose deltas (14 Hz), fused as the
/// body twist over their interval.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoInputConfig {
    /// Fuse it at all.
    pub enabled: bool,
    /// Components it feeds (vx, vy, vz, vroll, vpitch, vyaw).
    pub mask: Vec<Component>,
    /// Factor on the standard deviations the VO reports, –.
    pub std_scale: f64,
    /// Floor of the translation standard deviation per delta, m.
    pub min_translation_std: f64,
    /// Floor of the rotation standard deviation per delta, rad.
    pub min_rotation_std: f64,
    /// Gate (chi-square probability).
    pub gate_probability: f64,
    /// Timeout, s.
    pub timeout_s: f64,
}

impl Default for VoInputConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            mask: TWIST_COMPONENTS.to_vec(),
            std_scale: 1.0,
            min_translation_std: 0.001,
            min_rotation_std: 0.001,
            gate_probability: 0.999,
            timeout_s: 0.5,
        }
    }
}

/// How absolute pose fixes (`etna/hal/ground_truth`: a tracking system or a
/// DGPS-like receiver) enter after the first one, which starts the filter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AbsolutePoseMode {
    /// Only the first fix is used (the start pose).
    #[default]
    Off,
    /// Each fix updates the masked pose components.
    Absolute,
    /// robot_localization's differential mode: consecutive fixes become the
    /// body twist between them (as a VO delta), so two absolute sources
    /// that disagree cannot pull the pose back and forth.
    Differential,
}

/// `[estimator.absolute_pose]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AbsolutePoseInputConfig {
    /// How fixes are fused.
    pub mode: AbsolutePoseMode,
    /// Pose components fed (x, y, z, roll, pitch, yaw); in differential
    /// mode, the components whose rates are fed.
    pub mask: Vec<Component>,
    /// Position noise, m.
    pub position_std: f64,
    /// Orientation noise, rad.
    pub orientation_std: f64,
    /// Gate (chi-square probability).
    pub gate_probability: f64,
    /// Timeout, s.
    pub timeout_s: f64,
}

impl Default for AbsolutePoseInputConfig {
    fn default() -> Self {
        Self {
            mode: AbsolutePoseMode::Off,
            mask: vec![Component::X, Component::Y, Component::Yaw],
            position_std: 0.02,
            orientation_std: 0.01,
            gate_probability: 0.999,
            timeout_s: 1.0,
        }
    }
}

/// Everything the pose EKF is configured with.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct EkfConfig {
    /// robot_localization's `two_d_mode`: z, roll, pitch, v_z and the
    /// out-of-plane biases are held at zero (flat ground).
    pub two_d_mode: bool,
    /// Process noise.
    pub process_noise: ProcessNoiseConfig,
    /// Uncertainty at the first fix.
    pub initial_std: InitialStdConfig,
    /// IMU.
    pub imu: ImuInputConfig,
    /// Wheel odometry.
    pub wheel_odometry: WheelOdometryInputConfig,
    /// Visual odometry.
    pub vo: VoInputConfig,
    /// Absolute pose fixes.
    pub absolute_pose: AbsolutePoseInputConfig,
}

impl EkfConfig {
    /// Refuses values the filter cannot run with, naming the table and key.
    pub fn validate(&self) -> Result<(), EkfConfigError> {
        let n = &self.process_noise;
        for (key, v) in [
            ("accel_noise_density", n.accel_noise_density),
            ("gyro_noise_density", n.gyro_noise_density),
            ("gyro_bias_random_walk", n.gyro_bias_random_walk),
            ("accel_bias_random_walk", n.accel_bias_random_walk),
            ("velocity_scaling", n.velocity_scaling),
            ("silent_imu_accel_density", n.silent_imu_accel_density),
            ("silent_imu_rate_density", n.silent_imu_rate_density),
        ] {
            non_negative("process_noise", key, v)?;
        }
        let i = &self.initial_std;
        for (key, v) in [
            ("position", i.position),
            ("velocity", i.velocity),
            ("roll_pitch", i.roll_pitch),
            ("yaw", i.yaw),
            ("gyro_bias", i.gyro_bias),
            ("accel_bias", i.accel_bias),
        ] {
            positive("initial_std", key, v)?;
        }
        let imu = &self.imu;
        positive("imu", "timeout_s", imu.timeout_s)?;
        positive("imu", "roll_pitch_std", imu.roll_pitch_std)?;
        positive("imu", "yaw_std", imu.yaw_std)?;
        probability("imu", "gate_probability", imu.gate_probability)?;
        let attitude = [Component::Roll, Component::Pitch, Component::Yaw];
        for c in &imu.attitude_mask {
            if !attitude.contains(c) {
                return Err(refuse(
                    "imu",
                    "attitude_mask",
                    format!("{c:?} is not an attitude component (roll, pitch, yaw)"),
                ));
            }
        }
        let wo = &self.wheel_odometry;
        mask_rows("wheel_odometry", &wo.mask, &WO_COMPONENTS)?;
        positive("wheel_odometry", "velocity_std", wo.velocity_std)?;
        non_negative(
            "wheel_odometry",
            "velocity_std_per_speed",
            wo.velocity_std_per_speed,
        )?;
        positive("wheel_odometry", "vz_std", wo.vz_std)?;
        probability("wheel_odometry", "gate_probability", wo.gate_probability)?;
        positive("wheel_odometry", "timeout_s", wo.timeout_s)?;
        let vo = &self.vo;
        mask_rows("vo", &vo.mask, &TWIST_COMPONENTS)?;
        positive("vo", "std_scale", vo.std_scale)?;
        positive("vo", "min_translation_std", vo.min_translation_std)?;
        positive("vo", "min_rotation_std", vo.min_rotation_std)?;
        probability("vo", "gate_probability", vo.gate_probability)?;
        positive("vo", "timeout_s", vo.timeout_s)?;
        let a = &self.absolute_pose;
        mask_rows("absolute_pose", &a.mask, &POSE_COMPONENTS)?;
        positive("absolute_pose", "position_std", a.position_std)?;
        positive("absolute_pose", "orientation_std", a.orientation_std)?;
        probability("absolute_pose", "gate_probability", a.gate_probability)?;
        positive("absolute_pose", "timeout_s", a.timeout_s)?;
        Ok(())
    }
}

/// What the wheel odometry can feed: the translational body velocity
/// (rows 0–2 of a twist measurement; Fig. 4.1 uses only these).
pub const WO_COMPONENTS: [Component; 3] = [Component::Vx, Component::Vy, Component::Vz];
