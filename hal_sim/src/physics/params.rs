//! Parameters of the physics core: the `[physics]` table of a
//! `config/sim/physics_*.toml` file. Every key has a documented default; the
//! values the thesis does not give (inertias, gains, spoke stiffness, current
//! loop) are placeholders, marked as such.

use super::terrain::Terrain;
use super::terrain_file::named_terrain;
use super::wrench_schedule::{ScheduledWrench, WrenchSchedule, WrenchTarget};
use etna_config::ConfigError;
use etna_model::arm::{ArmModel, Pose};
use etna_model::wmm::WmmModel;
use serde::Deserialize;

/// The shipped Jaco2 description, built in so that the default needs no file lookup.
const LRU2_URDF: &str = include_str!("../../../config/robots/j2n6s300.urdf");
use std::path::Path;

/// Platform body beyond [`etna_model::PlatformModel`] (mass, yaw inertia, wheel layout come from there).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BodyParams {
    /// Height of the centre of mass above the wheel-contact plane, m (placeholder).
    pub com_height: f64,
    /// Centre-of-mass offset (x, y) from the platform centre in the body frame, m.
    pub com_offset: [f64; 2],
    /// Height of the reported platform centre above the wheel-contact plane, m (placeholder).
    pub ride_height: f64,
}

impl Default for BodyParams {
    fn default() -> Self {
        Self {
            com_height: 0.25,
            com_offset: [0.0, 0.0],
            ride_height: 0.3,
        }
    }
}

/// Regularisation of the wheel–ground contact at low speed.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactParams {
    /// Lower bound of the slip normalisation speed, m/s: below it the slip
    /// law becomes viscous (creep ≈ this · slip on a slope at standstill).
    pub slip_regularization_speed: f64,
    /// Speed over which the rolling resistance is smoothed (tanh) through zero, m/s.
    pub rolling_regularization_speed: f64,
    /// Replace every soil by a frictionless one (passivity checks).
    pub frictionless: bool,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            slip_regularization_speed: 0.005,
            rolling_regularization_speed: 0.005,
            frictionless: false,
        }
    }
}

/// Steering drives and elastic spokes (Fig. 4.5 b).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteeringParams {
    /// Proportional gain of the drive's position loop, 1/s (placeholder); the
    /// rate it commands saturates at the Table 2.2 limit (±80 °/s).
    pub position_gain: f64,
    /// Torsional stiffness of the elastic spokes, N m/rad (placeholder:
    /// 1.5 N m per degree).
    pub spoke_stiffness: f64,
    /// Saturation of the spoke offset |Δφ|, rad (placeholder: 3°).
    pub spoke_saturation: f64,
    /// Time constant with which the spoke offset follows the steering torque, s (placeholder).
    pub spoke_time_constant: f64,
    /// Trail of the lateral contact force behind the steering axis, m: the
    /// aligning torque is −trail · F_lat (placeholder).
    pub aligning_trail: f64,
    /// Effective radius of the bore (scrub) friction of the contact patch while
    /// steering, m: bore torque μ N r_b (placeholder).
    pub bore_radius: f64,
    /// Steering rate over which the bore friction is smoothed (tanh), rad/s.
    pub bore_regularization_rate: f64,
}

impl Default for SteeringParams {
    fn default() -> Self {
        Self {
            position_gain: 20.0,
            spoke_stiffness: 1.5_f64.to_degrees(),
            spoke_saturation: 3f64.to_radians(),
            spoke_time_constant: 0.05,
            aligning_trail: 0.02,
            bore_radius: 0.03,
            bore_regularization_rate: 0.05,
        }
    }
}

/// Propulsion drives (ILM38 + HFUC11-100, Elmo current/velocity loops, §2.1.1).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelParams {
    /// Wheel plus gear-reflected rotor inertia about the wheel axis, kg m² (placeholder).
    pub inertia: f64,
    /// Coulomb friction of the gear at the output, N m (placeholder).
    pub gear_coulomb: f64,
    /// Viscous friction of the gear at the output, N m s/rad (placeholder).
    pub gear_viscous: f64,
    /// Wheel speed over which the Coulomb friction is smoothed (tanh), rad/s.
    pub gear_regularization_speed: f64,
    /// Drive velocity loop: proportional gain, N m s/rad (placeholder).
    pub velocity_kp: f64,
    /// Drive velocity loop: integral gain, N m/rad (placeholder).
    pub velocity_ki: f64,
    /// Nominal output-side torque constant, N m/A (placeholder, as the kinematic core).
    pub torque_constant: f64,
    /// Current loop time constant (first-order lag of the realised current), s (placeholder).
    pub current_time_constant: f64,
    /// Relative error of the real torque constant against the nominal one the
    /// drive uses to convert torque to current (e.g. 0.08: 8 % more torque than commanded).
    pub torque_scale_error: f64,
    /// Standard deviation of the current ripple / measurement noise, A.
    pub current_noise: f64,
    /// Relative error of each wheel's effective rolling radius against the
    /// nominal radius (FL, FR, RL, RR). The default ±0.2 % (left larger)
    /// reproduces the wheel-asymmetry term p5 = 0.0061 rad/m of Table 4.1:
    /// ε_L − ε_R = 2 l_y p5.
    pub rolling_radius_error: [f64; 4],
}

impl Default for WheelParams {
    fn default() -> Self {
        // 2 l_y p5 / 2 with l_y = 0.33 m, p5 = 0.0061 rad/m.
        let e = 0.002013;
        Self {
            inertia: 0.05,
            gear_coulomb: 0.4,
            gear_viscous: 0.05,
            gear_regularization_speed: 0.02,
            velocity_kp: 6.0,
            velocity_ki: 60.0,
            torque_constant: 3.0,
            current_time_constant: 0.002,
            torque_scale_error: 0.08,
            current_noise: 0.02,
            rolling_radius_error: [e, -e, e, -e],
        }
    }
}

/// One entry of `[[physics.external_wrench]]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalWrenchEntry {
    /// Start time, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// Wrench (f_x, f_y, f_z, m_x, m_y, m_z), N and N m: at the platform
    /// centre in the body frame (`at = "platform"`), or at the end-effector
    /// frame origin with world-aligned axes (`at = "end_effector"`); or the
    /// external torques of arm joints 1–6, N m (`at = "joints"`).
    pub wrench: [f64; 6],
    /// Where the wrench acts (default the platform).
    #[serde(default)]
    pub at: WrenchTarget,
}

/// How the arm is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmCouplingKind {
    /// Joints integrated with the platform through the combined mass matrix
    /// M̄(q) of Eq. (2.26) (see `arm_dynamics`).
    #[default]
    Dynamic,
    /// Joints held rigid at `arm.initial_q`, the arm's mass lumped into the platform.
    Held,
}

/// The arm on the platform (`[physics.arm]`); used when `arm.initial_q` is non-empty.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmParams {
    /// `"dynamic"` or `"held"`.
    pub coupling: ArmCouplingKind,
    /// WMM description: `"lru2"` (built-in: `config/robots/j2n6s300.urdf` at
    /// the mount of `config/robots/lru2.toml`) or a path to a
    /// `config/robots/*.toml` WMM file (relative to the working directory).
    pub wmm: String,
    /// Reflected rotor inertia ("armature") of each joint drive, added to
    /// the diagonal of M̄ at the joints, kg m² (placeholder: rotor inertia
    /// times the squared gear ratio of the Jaco2 actuators, ≈ 0.02 kg m²;
    /// it dominates the wrist links' own inertia).
    pub joint_armature: f64,
    /// Viscous joint friction, N m s/rad (placeholder: Jaco2 harmonic drives).
    pub joint_viscous: f64,
    /// Coulomb joint friction, N m (placeholder).
    pub joint_coulomb: f64,
    /// Joint speed over which the Coulomb friction is smoothed (tanh), rad/s.
    pub friction_regularization_speed: f64,
    /// Stiffness of the end stops beyond the URDF position limits, N m/rad (placeholder).
    pub limit_stiffness: f64,
    /// Damping of the end stops while beyond a limit, N m s/rad (placeholder).
    pub limit_damping: f64,
}

impl Default for ArmParams {
    fn default() -> Self {
        Self {
            coupling: ArmCouplingKind::Dynamic,
            wmm: "lru2".into(),
            joint_armature: 0.02,
            joint_viscous: 0.3,
            joint_coulomb: 0.2,
            friction_regularization_speed: 0.01,
            limit_stiffness: 500.0,
            limit_damping: 10.0,
        }
    }
}

/// The `[physics]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsParams {
    /// Terrain: `"pel"`, `"etna"`, `"flat"` (built-ins) or a path to a
    /// `config/terrain/*.toml` file (relative to the working directory).
    pub terrain: String,
    /// Body.
    pub body: BodyParams,
    /// Contact regularisation.
    pub contact: ContactParams,
    /// Steering drives.
    pub steering: SteeringParams,
    /// Propulsion drives.
    pub wheel: WheelParams,
    /// The arm.
    pub arm: ArmParams,
    /// Scripted external wrenches on the platform or the end effector.
    pub external_wrench: Vec<ExternalWrenchEntry>,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        Self {
            terrain: "pel".into(),
            body: BodyParams::default(),
            contact: ContactParams::default(),
            steering: SteeringParams::default(),
            wheel: WheelParams::default(),
            arm: ArmParams::default(),
            external_wrench: Vec::new(),
        }
    }
}

/// A whole `config/sim/*.toml` file as far as the physics core reads it.
#[derive(Debug, Deserialize)]
struct PhysicsSection {
    #[serde(default)]
    physics: PhysicsParams,
}

impl PhysicsParams {
    /// Reads the `[physics]` table of a simulator configuration text (other
    /// tables are left to [`crate::config::SimConfig`]); unknown keys inside
    /// `[physics]` and invalid values are refused with `file:line`.
    pub fn from_toml_str(file: &Path, text: &str) -> Result<Self, ConfigError> {
        let section: PhysicsSection = etna_config::parse_toml(file, text)?;
        section.physics.validate(file, text)?;
        Ok(section.physics)
    }

    /// Checks the `[simulator.physics]` table of a scenario text with its
    /// spans, so that an unknown key or a bad value is refused at its
    /// `file:line` (the table [`crate::config::SimConfig`] passes on has
    /// lost them). `None` if the scenario has no such table.
    pub fn from_scenario_text(file: &Path, text: &str) -> Result<Option<Self>, ConfigError> {
        /// The scenario as far as `[simulator.physics]` (the rest is others').
        #[derive(Deserialize)]
        struct Scenario {
            #[serde(default)]
            simulator: Simulator,
        }
        #[derive(Deserialize, Default)]
        struct Simulator {
            physics: Option<PhysicsParams>,
        }
        let scenario: Scenario = etna_config::parse_toml(file, text)?;
        match scenario.simulator.physics {
            Some(mut params) => {
                // A terrain file is relative to the scenario, as
                // `SimConfig::from_scenario` resolves it.
                if !crate::config::BUILT_IN_TERRAINS.contains(&params.terrain.as_str()) {
                    let path = Path::new(&params.terrain);
                    if path.is_relative() {
                        let dir = file.parent().unwrap_or(Path::new("."));
                        params.terrain = dir.join(path).display().to_string();
                    }
                }
                params.validate(file, text)?;
                Ok(Some(params))
            }
            None => Ok(None),
        }
    }

    /// Reads the `[physics]` table already split off by [`crate::config::SimConfig`]
    /// (errors name `file` but carry no line: the table has lost its spans).
    pub fn from_table(file: &Path, table: &toml::Table) -> Result<Self, ConfigError> {
        let params: PhysicsParams = toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e| ConfigError::new(file, format!("[physics]: {e}")))?;
        params.validate(file, "")?;
        Ok(params)
    }

    fn validate(&self, file: &Path, text: &str) -> Result<(), ConfigError> {
        let err = |key: &str, what: &str, v: f64| {
            Err(ConfigError::at_key(
                file,
                text,
                key,
                format!("`physics.{key}` must be {what}, got {v}"),
            ))
        };
        let positive = [
            (
                "slip_regularization_speed",
                self.contact.slip_regularization_speed,
            ),
            (
                "rolling_regularization_speed",
                self.contact.rolling_regularization_speed,
            ),
            ("position_gain", self.steering.position_gain),
            ("spoke_stiffness", self.steering.spoke_stiffness),
            ("spoke_time_constant", self.steering.spoke_time_constant),
            (
                "bore_regularization_rate",
                self.steering.bore_regularization_rate,
            ),
            ("inertia", self.wheel.inertia),
            (
                "gear_regularization_speed",
                self.wheel.gear_regularization_speed,
            ),
            ("torque_constant", self.wheel.torque_constant),
            ("current_time_constant", self.wheel.current_time_constant),
            (
                "friction_regularization_speed",
                self.arm.friction_regularization_speed,
            ),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return err(key, "finite and > 0", v);
            }
        }
        let non_negative = [
            ("com_height", self.body.com_height),
            ("ride_height", self.body.ride_height),
            ("spoke_saturation", self.steering.spoke_saturation),
            ("aligning_trail", self.steering.aligning_trail),
            ("bore_radius", self.steering.bore_radius),
            ("gear_coulomb", self.wheel.gear_coulomb),
            ("gear_viscous", self.wheel.gear_viscous),
            ("velocity_kp", self.wheel.velocity_kp),
            ("velocity_ki", self.wheel.velocity_ki),
            ("current_noise", self.wheel.current_noise),
            ("joint_armature", self.arm.joint_armature),
            ("joint_viscous", self.arm.joint_viscous),
            ("joint_coulomb", self.arm.joint_coulomb),
            ("limit_stiffness", self.arm.limit_stiffness),
            ("limit_damping", self.arm.limit_damping),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return err(key, "finite and ≥ 0", v);
            }
        }
        if !(self.wheel.torque_scale_error.is_finite() && self.wheel.torque_scale_error.abs() < 0.5)
        {
            return err(
                "torque_scale_error",
                "finite with |·| < 0.5",
                self.wheel.torque_scale_error,
            );
        }
        for &e in &self.wheel.rolling_radius_error {
            if !(e.is_finite() && e.abs() < 0.1) {
                return err("rolling_radius_error", "finite with |·| < 0.1 each", e);
            }
        }
        for w in &self.external_wrench {
            let valid = w.start.is_finite()
                && w.start >= 0.0
                && w.duration.is_finite()
                && w.duration > 0.0
                && w.wrench.iter().all(|v| v.is_finite());
            if !valid {
                return Err(ConfigError::at_key(
                    file,
                    text,
                    "physics.external_wrench",
                    format!(
                        "`physics.external_wrench` entry {w:?} needs start ≥ 0, duration > 0 and a finite wrench"
                    ),
                ));
            }
        }
        if !crate::config::BUILT_IN_TERRAINS.contains(&self.terrain.as_str())
            && !Path::new(&self.terrain).exists()
        {
            return Err(ConfigError::at_key(
                file,
                text,
                "terrain",
                format!(
                    "`physics.terrain` = {:?} is neither a built-in (pel, etna, flat) nor an existing file",
                    self.terrain
                ),
            ));
        }
        if self.arm.wmm != "lru2" && !Path::new(&self.arm.wmm).exists() {
            return Err(ConfigError::at_key(
                file,
                text,
                "wmm",
                format!(
                    "`physics.arm.wmm` = {:?} is neither the built-in \"lru2\" nor an existing file",
                    self.arm.wmm
                ),
            ));
        }
        Ok(())
    }

    /// The arm and its mount in the platform body frame that `arm.wmm` names.
    pub fn build_arm(&self) -> Result<(ArmModel, Pose), ConfigError> {
        if self.arm.wmm == "lru2" {
            let arm = ArmModel::from_urdf_str(
                Path::new("config/robots/j2n6s300.urdf"),
                LRU2_URDF,
                Some("ee"),
            )?;
            return Ok((arm, WmmModel::default_mount()));
        }
        let wmm = WmmModel::from_file(Path::new(&self.arm.wmm))?;
        Ok((wmm.arm, wmm.mount))
    }

    /// The terrain this configuration names (built-in or loaded from its file).
    pub fn build_terrain(&self) -> Result<Terrain, ConfigError> {
        named_terrain(&self.terrain)
    }

    /// The scripted wrench schedule.
    pub fn wrench_schedule(&self) -> WrenchSchedule {
        WrenchSchedule::new(
            self.external_wrench
                .iter()
                .map(|w| ScheduledWrench {
                    start: w.start,
                    duration: w.duration,
                    wrench: w.wrench,
                    target: w.at,
                })
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::terrain_file::parse_terrain;

    #[test]
    fn shipped_physics_files_hold_the_defaults_and_parse_for_sim_config() {
        let text = include_str!("../../../config/sim/physics_pel.toml");
        let p = PhysicsParams::from_toml_str(Path::new("physics_pel.toml"), text).unwrap();
        assert_eq!(p, PhysicsParams::default());
        let text = include_str!("../../../config/sim/physics_etna.toml");
        let p = PhysicsParams::from_toml_str(Path::new("physics_etna.toml"), text).unwrap();
        assert_eq!(p.terrain, "etna");
        assert_eq!(
            p.wrench_schedule().wrench_at(21.0, WrenchTarget::Platform)[1],
            40.0
        );
        let sim: crate::config::SimConfig =
            etna_config::parse_toml(Path::new("physics_etna.toml"), text).unwrap();
        assert_eq!(sim.kind, crate::config::SimulatorKind::Physics);
        let from_table =
            PhysicsParams::from_table(Path::new("x"), sim.physics.as_ref().unwrap()).unwrap();
        assert_eq!(from_table, p);
    }

    #[test]
    fn unknown_physics_key_and_bad_value_are_refused_with_their_line() {
        let text = "kind = \"physics\"\n[physics]\nterrain = \"pel\"\n[physics.wheel]\ninertia = 0.05\nstiffnes = 3.0\n";
        let err = PhysicsParams::from_toml_str(Path::new("bad.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(6), "{err}");
        assert!(err.reason.contains("stiffnes"), "{err}");
        let text = "[physics.wheel]\ninertia = -1.0\n";
        let err = PhysicsParams::from_toml_str(Path::new("bad.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(2), "{err}");
        assert!(err.reason.contains("inertia"), "{err}");
        let text = "[physics]\nterrain = \"mars\"\n";
        let err = PhysicsParams::from_toml_str(Path::new("bad.toml"), text).unwrap_err();
        assert!(err.reason.contains("mars"), "{err}");
    }

    #[test]
    fn shipped_terrain_files_match_the_built_ins() {
        let cases = [
            (
                include_str!("../../../config/terrain/pel.toml"),
                Terrain::pel(),
            ),
            (
                include_str!("../../../config/terrain/etna.toml"),
                Terrain::etna(),
            ),
        ];
        for (text, built_in) in cases {
            let t = parse_terrain(Path::new("terrain.toml"), text).unwrap();
            assert_eq!(t.name, built_in.name);
            assert_eq!(t.bounds, built_in.bounds);
            for i in 0..40 {
                let p = [
                    built_in.bounds[0]
                        + (built_in.bounds[1] - built_in.bounds[0]) * (i as f64 * 0.173) % 1.0,
                    built_in.bounds[2]
                        + (built_in.bounds[3] - built_in.bounds[2]) * ((i as f64 * 0.311) % 1.0),
                ];
                let (a, b) = (t.sample(p), built_in.sample(p));
                assert!((a.height - b.height).abs() < 1e-9, "{} at {p:?}", t.name);
                let (sa, sb) = (t.soil(p), built_in.soil(p));
                assert!((sa.rolling_resistance - sb.rolling_resistance).abs() < 1e-12);
                assert!((sa.slip_stiffness - sb.slip_stiffness).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn terrain_patch_without_shape_is_refused_with_its_line() {
        let text = "name = \"t\"\nbounds = [0.0, 1.0, 0.0, 1.0]\n[[patch]]\nname = \"p\"\n";
        let err = parse_terrain(Path::new("t.toml"), text).unwrap_err();
        assert_eq!(err.line, Some(3), "{err}");
        assert!(err.reason.contains("rect"), "{err}");
    }
}
