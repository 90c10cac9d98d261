//! Configuration of the simulated hardware (`config/sim/*.toml`).
//!
//! Every key has a documented default ([`SimConfig::default`]); a file only
//! needs the keys it changes. Unknown keys are refused with file:line:column,
//! semantic errors (negative time constants, rates above the tick rate, …)
//! with the line of the offending key. All values are SI (rad, s, m); the
//! comments give the familiar units next to them.
//!
//! Values that the thesis does not give (drive inertia, motor constant, IMU
//! noise) are placeholders, marked as such where they are defined.

use crate::simulator::MAX_ARM_JOINTS;
use etna_config::ConfigError;
use etna_scenario::Scenario;
use serde::Deserialize;
use std::path::Path;

/// Which simulation core runs behind [`crate::RobotSimulator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SimulatorKind {
    /// Kinematic platform (hal_sim v1, [`crate::kinematic::KinematicSim`]).
    #[default]
    Kinematic,
    /// Dynamic wheeled-mobile-manipulator core (`crate::physics`); its
    /// parameters live in the `[physics]` table, see [`SimConfig::physics`].
    Physics,
}

/// Initial pose ξ(0) = (x, y, θ) of the platform centre, Eq. (2.1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialPose {
    /// x in the world frame, m.
    pub x: f64,
    /// y in the world frame, m.
    pub y: f64,
    /// Heading θ, rad.
    pub theta: f64,
}

impl Default for InitialPose {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
        }
    }
}

/// Behaviour of the Elmo drives and the wheel load as the kinematic core sees it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveConfig {
    /// Proportional gain of the drives' steering position loop, 1/s. The
    /// commanded rate K_p (φ_cmd − φ) saturates at the ±80 °/s limit of
    /// Table 2.2; 20 1/s gives a 50 ms small-signal time constant (placeholder:
    /// the Elmo gains are not public).
    pub steering_gain: f64,
    /// Time constant τ of the first-order lag with which the drives' velocity
    /// loop tracks a wheel-speed setpoint, s (placeholder, 20 ms).
    pub wheel_speed_time_constant: f64,
    /// Inertia of the wheel plus the gear-reflected rotor about the wheel
    /// axis, kg m² (placeholder). The equivalent inertia the drive accelerates
    /// adds the platform mass share: J_eq = J_w + (m / n_w) r_w².
    pub wheel_inertia: f64,
    /// Viscous damping of the wheel drive train, N m s/rad (placeholder).
    pub wheel_damping: f64,
    /// Rolling resistance coefficient C_rr; the rolling friction torque is
    /// C_rr (m g / n_w) r_w (placeholder; loose soil is 0.05–0.3).
    pub rolling_resistance_coefficient: f64,
    /// Wheel speed over which the rolling friction is smoothed (tanh), rad/s:
    /// keeps the friction continuous through standstill.
    pub rolling_friction_smoothing_speed: f64,
    /// Output-side torque constant of a propulsion drive (motor constant
    /// times the 100:1 Harmonic Drive ratio and efficiency), N m/A
    /// (placeholder). The drives report current = torque / this.
    pub motor_torque_constant: f64,
}

impl Default for DriveConfig {
    fn default() -> Self {
        Self {
            steering_gain: 20.0,
            wheel_speed_time_constant: 0.02,
            wheel_inertia: 0.03,
            wheel_damping: 0.05,
            rolling_resistance_coefficient: 0.05,
            rolling_friction_smoothing_speed: 0.05,
            motor_torque_constant: 3.0,
        }
    }
}

/// IMU model (Xsens MTi class, §2.1.2), mounted at the platform centre,
/// axes aligned with the body frame.
///
/// Noise densities are continuous-time; the per-sample standard deviation
/// at rate f is density · √f. Default values are of the order of an MTi-10
/// data sheet (placeholders; the LRU calibration is not public).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Sample rate, Hz (the `etna/hal/imu` service runs at 100 Hz).
    pub rate_hz: u32,
    /// Gyro white-noise density, rad/s/√Hz (5e-4 ≈ 0.03 °/s/√Hz).
    pub gyro_noise_density: f64,
    /// Constant gyro bias (x, y, z), rad/s.
    pub gyro_bias: [f64; 3],
    /// Gyro bias random walk, rad/s²/√Hz (the bias changes by this · √Δt · n per sample).
    pub gyro_bias_random_walk: f64,
    /// Accelerometer white-noise density, m/s²/√Hz (8e-4 ≈ 80 µg/√Hz).
    pub accel_noise_density: f64,
    /// Constant accelerometer bias (x, y, z), m/s².
    pub accel_bias: [f64; 3],
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_random_walk: f64,
    /// White noise on the reported roll and pitch, rad (3.5e-3 ≈ 0.2°).
    pub roll_pitch_noise: f64,
    /// White noise on the reported yaw, rad (8.7e-3 ≈ 0.5°).
    pub yaw_noise: f64,
    /// Constant drift rate of the reported yaw (a magnetometer-free AHRS
    /// integrates the gyro bias), rad/s (5e-6 ≈ 1 °/h).
    pub yaw_drift_rate: f64,
}

impl Default for ImuConfig {
    fn default() -> Self {
        Self {
            rate_hz: 100,
            gyro_noise_density: 5.0e-4,
            gyro_bias: [2.0e-4, -1.5e-4, 1.0e-4],
            gyro_bias_random_walk: 1.0e-5,
            accel_noise_density: 8.0e-4,
            accel_bias: [0.02, -0.01, 0.015],
            accel_bias_random_walk: 1.0e-4,
            roll_pitch_noise: 3.5e-3,
            yaw_noise: 8.7e-3,
            yaw_drift_rate: 5.0e-6,
        }
    }
}

/// Ground-truth pose output.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GroundTruthConfig {
    /// Sample rate, Hz (60 Hz like a motion-capture system).
    pub rate_hz: u32,
    /// White noise on each position coordinate, m: 0 is the exact oracle
    /// (motion capture), 0.1 a DGPS-like receiver.
    pub position_noise: f64,
}

impl Default for GroundTruthConfig {
    fn default() -> Self {
        Self {
            rate_hz: 60,
            position_noise: 0.0,
        }
    }
}

/// Visual odometry (stereo VO of the LRU, §2.1.2), see
/// [`crate::sensors::VisualOdometry`]. Noise and dropout values are
/// placeholders of the order of a stereo VO on rough terrain.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoConfig {
    /// Publish VO at all.
    pub enabled: bool,
    /// Frame rate, Hz (14 Hz on the LRU).
    pub rate_hz: u32,
    /// Translation noise floor per delta and axis, m (1σ).
    pub translation_noise: f64,
    /// Translation noise growing with the distance of the delta, m per m (1σ).
    pub translation_noise_per_metre: f64,
    /// Rotation noise per delta and axis, rad (1σ).
    pub rotation_noise: f64,
    /// Probability that a frame loses tracking, –.
    pub dropout_probability: f64,
    /// Fault injection: time windows [t0, t1) (s) in which every frame loses
    /// tracking (the next delta after the window spans it).
    pub dropouts: Vec<[f64; 2]>,
    /// Fault injection: outlier deltas.
    pub outliers: Vec<VoOutlier>,
}

/// An injected VO outlier: the first valid delta at or after `t` (s) is
/// off by `jump_m` (m) along the body x axis of its interval start.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VoOutlier {
    /// Time, s.
    pub t: f64,
    /// Jump, m.
    pub jump_m: f64,
}

impl Default for VoConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            rate_hz: 14,
            translation_noise: 0.002,
            translation_noise_per_metre: 0.02,
            rotation_noise: 0.002,
            dropout_probability: 0.03,
            dropouts: Vec::new(),
            outliers: Vec::new(),
        }
    }
}

/// Encoder resolutions of the drives.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    /// Wheel encoder counts per wheel revolution (2^17, output side).
    pub wheel_counts_per_rev: u64,
    /// Steering encoder counts per steering revolution (2^17, output side).
    pub steering_counts_per_rev: u64,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            wheel_counts_per_rev: 1 << 17,
            steering_counts_per_rev: 1 << 17,
        }
    }
}

/// Arm joints as the simulator holds them.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Initial joint angles η(0), rad; the number of entries is the number of
    /// simulated joints (empty: no arm, LRU1). Default: the Jaco2 j2n6 "Home"
    /// (transport) pose of Kinova's public `j2n6s300.srdf`.
    pub initial_q: Vec<f64>,
    /// Peak joint torques, N m, Table 2.2: ±(29, 55, 29, 15.7, 15.7, 15.7).
    pub torque_limits: Vec<f64>,
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self {
            initial_q: vec![4.8046852, 2.92482, 1.002, 4.2031852, 1.4458, 1.3233],
            torque_limits: vec![29.0, 55.0, 29.0, 15.7, 15.7, 15.7],
        }
    }
}

/// The terrain names that are built in (`Terrain::pel()`, `etna()`, `flat`);
/// anything else is a terrain file.
pub const BUILT_IN_TERRAINS: [&str; 3] = ["pel", "etna", "flat"];

/// `[simulator.kinematic]`: what the kinematic core adds to flat ground.
#[derive(Debug, Clone, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KinematicConfig {
    /// Terrain under the rover: a built-in name (`pel`, `etna`, `flat`) or a
    /// terrain file (`config/terrain/*.toml`, relative to the scenario). The
    /// planar motion stays horizontal; the terrain gives the attitude (roll,
    /// pitch) and the height of the body. `None`: flat ground at z = 0.
    pub terrain: Option<String>,
}

/// `[simulator.body_slip]`: the kinematic core moves the body exactly with
/// the slip of Eq. (4.2), v = v̄ − v_slip(v̄, p, F) (Eq. 4.1), so that a
/// calibration can be checked against known parameters.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodySlipConfig {
    /// p1 … p6 of Eq. (4.2): p1, p2, p3 (–), p4, p5 (rad/m), p6 (–).
    pub p: [f64; 6],
}

/// Everything `hal_sim` needs besides the platform model.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Simulation core.
    pub kind: SimulatorKind,
    /// Seed of every random number stream (sensor noise); same seed, same run.
    pub seed: u64,
    /// Rate at which [`crate::RobotSimulator::step`] is called, Hz. Must
    /// equal the graph's tick rate, `etna_contracts::TICK_RATE_HZ` (1 kHz
    /// EtherCAT cycle); the key only documents it in the file.
    pub tick_rate_hz: u32,
    /// Initial platform pose.
    pub initial_pose: InitialPose,
    /// Drive behaviour.
    pub drives: DriveConfig,
    /// IMU model.
    pub imu: ImuConfig,
    /// Ground-truth output.
    pub ground_truth: GroundTruthConfig,
    /// Visual odometry.
    pub vo: VoConfig,
    /// Encoder resolutions.
    pub encoders: EncoderConfig,
    /// Arm joints.
    pub arm: ArmConfig,
    /// Terrain of the kinematic core.
    pub kinematic: KinematicConfig,
    /// Exact Eq. (4.2) body slip of the kinematic core (none if absent).
    pub body_slip: Option<BodySlipConfig>,
    /// Extension point: the `[physics]` table, passed through unparsed to the
    /// physics core (which parses it with its own `deny_unknown_fields`
    /// struct). Ignored by the kinematic core.
    pub physics: Option<toml::Table>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            kind: SimulatorKind::Kinematic,
            seed: 1,
            tick_rate_hz: etna_contracts::TICK_RATE_HZ,
            initial_pose: InitialPose::default(),
            drives: DriveConfig::default(),
            imu: ImuConfig::default(),
            ground_truth: GroundTruthConfig::default(),
            vo: VoConfig::default(),
            encoders: EncoderConfig::default(),
            arm: ArmConfig::default(),
            kinematic: KinematicConfig::default(),
            body_slip: None,
            physics: None,
        }
    }
}

impl SimConfig {
    /// Loads and validates a simulator configuration file.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let (config, text): (Self, String) = etna_config::load_toml_with_text(path)?;
        config.validate(path, &text)?;
        Ok(config)
    }

    /// Parses and validates a configuration (`file` names it in errors).
    pub fn from_toml_str(file: &Path, text: &str) -> Result<Self, ConfigError> {
        let config: Self = etna_config::parse_toml(file, text)?;
        config.validate(file, text)?;
        Ok(config)
    }

    /// The `[simulator]` section of a scenario, validated, with the terrain
    /// path resolved against the scenario file. With `[scenario]
    /// start_on_trajectory` (the default) the rover starts at the
    /// trajectory's start pose, whatever `[simulator.initial_pose]` says.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, ConfigError> {
        let section = scenario.section("simulator");
        let mut config: Self = section.parse()?;
        if config.physics.is_some() {
            crate::physics::PhysicsParams::from_scenario_text(&scenario.file, scenario.text())?;
        }
        if let Some(toml::Value::String(terrain)) = config
            .physics
            .as_mut()
            .and_then(|table| table.get_mut("terrain"))
        {
            // A terrain file is relative to the scenario, built-ins stay names.
            if !BUILT_IN_TERRAINS.contains(&terrain.as_str()) {
                *terrain = section
                    .resolve(Path::new(terrain.as_str()))
                    .display()
                    .to_string();
            }
        }
        if let Some(terrain) = config.kinematic.terrain.as_mut() {
            if !BUILT_IN_TERRAINS.contains(&terrain.as_str()) {
                *terrain = section
                    .resolve(Path::new(terrain.as_str()))
                    .display()
                    .to_string();
            }
        }
        config.check(&|key, reason| section.error_at(key, reason))?;
        if scenario.run.start_on_trajectory {
            let start = scenario.trajectory_start();
            config.initial_pose = InitialPose {
                x: start.x,
                y: start.y,
                theta: start.theta,
            };
        }
        Ok(config)
    }

    /// Semantic checks; errors point at the key's line in `text`.
    pub fn validate(&self, file: &Path, text: &str) -> Result<(), ConfigError> {
        self.check(&|key, reason| ConfigError::at_key(file, text, key, reason))
    }

    /// Semantic checks; `at` places an error at its key.
    fn check(&self, at: &dyn Fn(&str, String) -> ConfigError) -> Result<(), ConfigError> {
        let err = |key: &str, reason: String| Err(at(key, reason));
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                err(key, format!("`{key}` must be finite and > 0, got {v}"))
            }
        };
        let non_negative = |key: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                err(key, format!("`{key}` must be finite and ≥ 0, got {v}"))
            }
        };
        let finite = |key: &str, values: &[f64]| match values.iter().find(|v| !v.is_finite()) {
            None => Ok(()),
            Some(v) => err(key, format!("`{key}` must be finite, got {v}")),
        };
        if self.tick_rate_hz != etna_contracts::TICK_RATE_HZ {
            return err(
                "tick_rate_hz",
                format!(
                    "`tick_rate_hz` = {} but the HAL ticks at {} Hz (etna_contracts::TICK_NS); \
                     set it to {1} or leave it out",
                    self.tick_rate_hz,
                    etna_contracts::TICK_RATE_HZ
                ),
            );
        }
        for (key, rate) in [
            ("imu.rate_hz", self.imu.rate_hz),
            ("ground_truth.rate_hz", self.ground_truth.rate_hz),
            ("vo.rate_hz", self.vo.rate_hz),
        ] {
            if rate == 0 || rate > self.tick_rate_hz {
                return err(
                    key,
                    format!(
                        "`{key}` = {rate} must be in 1..={} (the tick rate)",
                        self.tick_rate_hz
                    ),
                );
            }
        }
        let p = &self.initial_pose;
        finite("initial_pose", &[p.x, p.y, p.theta])?;
        let d = &self.drives;
        positive("steering_gain", d.steering_gain)?;
        positive("wheel_speed_time_constant", d.wheel_speed_time_constant)?;
        positive("wheel_inertia", d.wheel_inertia)?;
        non_negative("wheel_damping", d.wheel_damping)?;
        non_negative(
            "rolling_resistance_coefficient",
            d.rolling_resistance_coefficient,
        )?;
        positive(
            "rolling_friction_smoothing_speed",
            d.rolling_friction_smoothing_speed,
        )?;
        positive("motor_torque_constant", d.motor_torque_constant)?;
        let i = &self.imu;
        for (key, v) in [
            ("gyro_noise_density", i.gyro_noise_density),
            ("gyro_bias_random_walk", i.gyro_bias_random_walk),
            ("accel_noise_density", i.accel_noise_density),
            ("accel_bias_random_walk", i.accel_bias_random_walk),
            ("roll_pitch_noise", i.roll_pitch_noise),
            ("yaw_noise", i.yaw_noise),
        ] {
            non_negative(key, v)?;
        }
        for (key, v) in [
            ("position_noise", self.ground_truth.position_noise),
            ("translation_noise", self.vo.translation_noise),
            (
                "translation_noise_per_metre",
                self.vo.translation_noise_per_metre,
            ),
            ("rotation_noise", self.vo.rotation_noise),
        ] {
            non_negative(key, v)?;
        }
        let p = self.vo.dropout_probability;
        if !(0.0..1.0).contains(&p) {
            return err(
                "dropout_probability",
                format!("`vo.dropout_probability` must be in [0, 1), got {p}"),
            );
        }
        for w in &self.vo.dropouts {
            if !(w[0].is_finite() && w[1].is_finite() && 0.0 <= w[0] && w[0] < w[1]) {
                return err(
                    "dropouts",
                    format!("`vo.dropouts` windows must be [t0, t1] with 0 ≤ t0 < t1, got {w:?}"),
                );
            }
        }
        for o in &self.vo.outliers {
            if !(o.t.is_finite() && o.t >= 0.0 && o.jump_m.is_finite()) {
                return err(
                    "outliers",
                    format!("`vo.outliers` need a finite t ≥ 0 and jump_m, got {o:?}"),
                );
            }
        }
        finite("gyro_bias", &i.gyro_bias)?;
        finite("accel_bias", &i.accel_bias)?;
        finite("yaw_drift_rate", &[i.yaw_drift_rate])?;
        for (key, counts) in [
            ("wheel_counts_per_rev", self.encoders.wheel_counts_per_rev),
            (
                "steering_counts_per_rev",
                self.encoders.steering_counts_per_rev,
            ),
        ] {
            if counts == 0 {
                return err(key, format!("`{key}` must be ≥ 1"));
            }
        }
        let a = &self.arm;
        if a.initial_q.len() > MAX_ARM_JOINTS {
            return err(
                "initial_q",
                format!(
                    "`arm.initial_q` has {} joints, at most {MAX_ARM_JOINTS} are supported",
                    a.initial_q.len()
                ),
            );
        }
        finite("initial_q", &a.initial_q)?;
        if a.torque_limits.len() != a.initial_q.len() {
            return err(
                "torque_limits",
                format!(
                    "`arm.torque_limits` has {} entries but `arm.initial_q` has {}: one limit per joint",
                    a.torque_limits.len(),
                    a.initial_q.len()
                ),
            );
        }
        for &limit in &a.torque_limits {
            positive("torque_limits", limit)?;
        }
        let kinematic_only = |key: &str, what: &str| {
            err(
                key,
                format!(
                    "`{key}` ({what}) is a key of the kinematic simulator; the physics \
                     simulator has its own contact-model slip and `physics.terrain`"
                ),
            )
        };
        if let Some(slip) = &self.body_slip {
            if self.kind == SimulatorKind::Physics {
                return kinematic_only("body_slip", "exact Eq. (4.2) slip");
            }
            finite("body_slip", &slip.p)?;
        }
        if let Some(terrain) = &self.kinematic.terrain {
            if self.kind == SimulatorKind::Physics {
                return kinematic_only("kinematic", "its terrain");
            }
            if !BUILT_IN_TERRAINS.contains(&terrain.as_str()) && !Path::new(terrain).exists() {
                return err(
                    "terrain",
                    format!(
                        "`kinematic.terrain` = {terrain:?} is neither a built-in ({}) nor an existing file",
                        BUILT_IN_TERRAINS.join(", ")
                    ),
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../../config/sim/kinematic.toml");

    #[test]
    fn shipped_kinematic_file_is_the_documented_default() {
        let parsed = SimConfig::from_toml_str(Path::new("kinematic.toml"), SHIPPED).unwrap();
        assert_eq!(parsed, SimConfig::default());
    }

    #[test]
    fn empty_file_gives_defaults_and_defaults_validate() {
        let parsed = SimConfig::from_toml_str(Path::new("empty.toml"), "").unwrap();
        assert_eq!(parsed, SimConfig::default());
    }

    #[test]
    fn unknown_key_is_refused_with_its_line() {
        let text = "seed = 3\n[imu]\nrate_hz = 100\ngyro_noise = 0.1\n";
        let err = SimConfig::from_toml_str(Path::new("s.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(4), "{err}");
        assert!(err.reason.contains("gyro_noise"), "{err}");
    }

    #[test]
    fn negative_time_constant_is_refused_naming_the_key() {
        let text = "[drives]\nsteering_gain = 20.0\nwheel_speed_time_constant = -0.02\n";
        let err = SimConfig::from_toml_str(Path::new("s.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(3), "{err}");
        assert!(err.reason.contains("wheel_speed_time_constant"), "{err}");
    }

    #[test]
    fn sensor_rate_above_tick_rate_is_refused() {
        let text = "tick_rate_hz = 1000\n[ground_truth]\nrate_hz = 2000\n";
        let err = SimConfig::from_toml_str(Path::new("s.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(3), "{err}");
        assert!(err.reason.contains("ground_truth.rate_hz"), "{err}");
    }

    #[test]
    fn tick_rate_other_than_the_contract_rate_is_refused() {
        let text = "seed = 1\ntick_rate_hz = 500\n";
        let err = SimConfig::from_toml_str(Path::new("s.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(2), "{err}");
        assert!(err.reason.contains("1000 Hz"), "{err}");
    }

    #[test]
    fn arm_limits_must_match_joint_count() {
        let text = "[arm]\ninitial_q = [0.0, 1.0]\ntorque_limits = [10.0]\n";
        let err = SimConfig::from_toml_str(Path::new("s.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(3), "{err}");
    }

    #[test]
    fn physics_kind_carries_its_table_through() {
        let text = "kind = \"physics\"\n[physics]\ncontact_stiffness = 1.0e5\n[physics.soil]\nname = \"etna\"\n";
        let parsed = SimConfig::from_toml_str(Path::new("s.toml"), text).unwrap();
        assert_eq!(parsed.kind, SimulatorKind::Physics);
        let table = parsed.physics.unwrap();
        assert_eq!(table["contact_stiffness"].as_float(), Some(1.0e5));
        assert_eq!(table["soil"]["name"].as_str(), Some("etna"));
    }

    #[test]
    fn body_slip_and_kinematic_terrain_parse_and_are_refused_on_the_physics_core() {
        let text =
            "[kinematic]\nterrain = \"etna\"\n[body_slip]\np = [0.6, 0.1, 0.2, 0.0, 0.0, 0.07]\n";
        let parsed = SimConfig::from_toml_str(Path::new("s.toml"), text).unwrap();
        assert_eq!(parsed.kinematic.terrain.as_deref(), Some("etna"));
        assert_eq!(parsed.body_slip.unwrap().p[5], 0.07);
        let physics = format!("kind = \"physics\"\n{text}");
        let err = SimConfig::from_toml_str(Path::new("s.toml"), &physics).unwrap_err();
        assert_eq!(err.line, Some(4), "{err}");
        assert!(err.reason.contains("contact-model slip"), "{err}");
        let err = SimConfig::from_toml_str(Path::new("s.toml"), "[body_slip]\np = [0.6, 0.1]\n")
            .unwrap_err();
        assert_eq!(err.line, Some(2), "{err}");
        let err =
            SimConfig::from_toml_str(Path::new("s.toml"), "[kinematic]\nterrain = \"mars\"\n")
                .unwrap_err();
        assert_eq!(err.line, Some(2), "{err}");
        assert!(err.reason.contains("built-in"), "{err}");
    }

    #[test]
    fn unknown_kind_is_refused() {
        let err = SimConfig::from_toml_str(Path::new("s.toml"), "kind = \"ode\"\n").unwrap_err();
        assert_eq!(err.line, Some(1), "{err}");
    }
}
