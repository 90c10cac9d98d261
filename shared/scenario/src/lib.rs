//! Scenario files. A scenario names the trajectory, controller, simulator
//! settings, seed and duration of a run, and carries the configuration of
//! every node (thesis values as defaults). The process graph hands the same
//! file to every process (`--scenario FILE`) and the in-process runner reads
//! it once, so both compose identical cores.

use etna_config::ConfigError;
use etna_control::arm_pd::JointPdConfig;
use etna_control::nlc::NlcConfig;
use etna_control::platform_impedance::PlatformImpedanceConfig;
use etna_control::platform_tracking::PassivityTrackingConfig;
use etna_control::steering::SteeringLoopConfig;
use etna_control::trajectory::{Trajectory, TrajectoryConfig};
use etna_estimation::odometry_pose::OdometryPoseConfig;
use etna_hal_sim::config::SimConfig;
use etna_model::PlatformModel;
use serde::Deserialize;
use std::path::{Path, PathBuf};

mod trajectory_window;
mod wheels;
pub use trajectory_window::window_reference;
pub use wheels::WheelSection;

/// `[scenario]`: what the run is.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// Name (used for output folders).
    pub name: String,
    /// What the scenario reproduces (e.g. "Exp. 4.1, NLC on the figure-eight").
    #[serde(default)]
    pub description: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Tracking metrics ignore the first `settle_s` seconds (thesis: 20 s, §4.2.2).
    #[serde(default = "default_settle")]
    pub settle_s: f64,
    /// Platform description (TOML); the built-in LRU placeholder geometry otherwise.
    #[serde(default)]
    pub platform: Option<PathBuf>,
    /// Place the rover at the trajectory's start pose (overrides
    /// `[simulator.initial_pose]`). Default true.
    #[serde(default = "default_true")]
    pub start_on_trajectory: bool,
}

fn default_true() -> bool {
    true
}

fn default_settle() -> f64 {
    20.0
}

/// Where the tracking controller takes its pose feedback from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The tracking system (as in the thesis' PEL experiments, §4.2.2).
    #[default]
    GroundTruth,
    /// The on-board estimator (`etna/obc/pose`).
    Estimator,
}

/// Which platform tracking controller runs, and where.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// Kanayama nonlinear controller alone, Eq. (4.44), in `lbmpc` (OBC),
    /// wheels in velocity mode.
    #[default]
    Nlc,
    /// Passivity-based tracking with the platform torque interface, Eq.
    /// (3.35) with (3.83)–(3.85), at 1 kHz in the whole-body controller
    /// (`arm_torque_loop`): steering reference to the steering loop, reduced
    /// wrench to the wheel interface (torque mode).
    PassivityTorque,
    /// The velocity-interface variant (Assumption 7, Eq. 3.54) in `lbmpc`:
    /// v_plf,ref = Σ(φ_ref) ν_ref to the wheels in velocity mode.
    PassivityVelocity,
    /// Platform impedance (3.15) without feed-forward on the torque
    /// interface, in the whole-body controller: body wrench to the wheel
    /// interface, fixed steering (Exp. 3.1, 3.2).
    PlatformImpedance,
}

impl ControllerKind {
    /// Whether the whole-body controller (`arm_torque_loop`) drives the
    /// platform (and `lbmpc` stays silent).
    pub fn in_whole_body_controller(self) -> bool {
        matches!(self, Self::PassivityTorque | Self::PlatformImpedance)
    }
}

/// `[controller]`: the OBC tracking controller.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    /// Controller kind.
    pub kind: ControllerKind,
    /// Pose feedback.
    pub pose_source: PoseSource,
    /// Controller rate, Hz (divides 1000).
    pub rate_hz: u32,
    /// Gains of the NLC (§4.2.2 defaults).
    pub nlc: NlcConfig,
    /// Gains of the passivity-based tracking controller (Exp. 3.6 defaults).
    pub passivity: PassivityTrackingConfig,
    /// Gains of the platform impedance (Exp. 3.1, 3.2).
    pub impedance: PlatformImpedanceConfig,
    /// Feedback older than this is stale (zero command, fault counted), s.
    pub pose_timeout_s: f64,
    /// Start the reference clock τ only once the steering is consistent
    /// with the first reference (departure from the thesis, see
    /// `etna_control::trajectory::ReferenceClock`). Default on.
    pub pre_steering: bool,
    /// Hold τ while Remark 1 holds the wheels (departure from the thesis).
    /// Default on.
    pub reference_time_scaling: bool,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self {
            kind: ControllerKind::Nlc,
            pose_source: PoseSource::GroundTruth,
            rate_hz: 50,
            nlc: NlcConfig::default(),
            passivity: PassivityTrackingConfig::default(),
            impedance: PlatformImpedanceConfig::default(),
            pose_timeout_s: 0.2,
            pre_steering: true,
            reference_time_scaling: true,
        }
    }
}

/// `[planner]`: how the trajectory is published.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSection {
    /// Publication rate, Hz (divides 1000).
    pub rate_hz: u32,
    /// Spacing of the window points, s.
    pub window_dt_s: f64,
}

impl Default for PlannerSection {
    fn default() -> Self {
        Self {
            rate_hz: 10,
            window_dt_s: 0.02,
        }
    }
}

/// `[estimator]`: the pose estimator.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSection {
    /// Publication rate of the pose, Hz (divides 1000).
    pub rate_hz: u32,
    /// Use the IMU yaw rate when one is fresh.
    pub use_gyro: bool,
    /// Noise model of the odometry integration.
    pub odometry: OdometryPoseConfig,
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            rate_hz: 100,
            use_gyro: true,
            odometry: OdometryPoseConfig::default(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    scenario: RunSection,
    trajectory: TrajectoryConfig,
    #[serde(default)]
    controller: ControllerSection,
    #[serde(default)]
    planner: PlannerSection,
    #[serde(default)]
    steering: SteeringLoopConfig,
    #[serde(default)]
    wheels: WheelSection,
    #[serde(default)]
    arm: JointPdConfig,
    #[serde(default)]
    estimator: EstimatorSection,
    #[serde(default)]
    simulator: SimConfig,
}

fn place_at_start(simulator: &mut SimConfig, trajectory: &Trajectory) {
    use etna_control::trajectory::PlatformTrajectory;
    let r = trajectory.sample(0.0);
    simulator.initial_pose.x = r.x;
    simulator.initial_pose.y = r.y;
    simulator.initial_pose.theta = r.theta;
}

/// A terrain file named in `[simulator.physics] terrain` is relative to the
/// scenario file, like every other path in it (built-ins stay names).
fn resolve_terrain_path(simulator: &mut SimConfig, resolve: &dyn Fn(&Path) -> PathBuf) {
    let Some(table) = simulator.physics.as_mut() else {
        return;
    };
    if let Some(toml::Value::String(terrain)) = table.get_mut("terrain") {
        if !matches!(terrain.as_str(), "pel" | "etna" | "flat") {
            *terrain = resolve(Path::new(terrain.as_str())).display().to_string();
        }
    }
}

/// A loaded, validated scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file it came from.
    pub file: PathBuf,
    /// `[scenario]`.
    pub run: RunSection,
    /// The platform model.
    pub platform: PlatformModel,
    /// `[trajectory]` as written.
    pub trajectory_config: TrajectoryConfig,
    /// The trajectory, built.
    pub trajectory: Trajectory,
    /// `[controller]`.
    pub controller: ControllerSection,
    /// `[planner]`.
    pub planner: PlannerSection,
    /// `[steering]`.
    pub steering: SteeringLoopConfig,
    /// `[wheels]`.
    pub wheels: WheelSection,
    /// `[arm]`.
    pub arm: JointPdConfig,
    /// `[estimator]`.
    pub estimator: EstimatorSection,
    /// `[simulator]`.
    pub simulator: SimConfig,
}

fn rate_divides(file: &Path, text: &str, key: &str, hz: u32) -> Result<(), ConfigError> {
    if hz == 0 || 1000 % hz != 0 {
        return Err(ConfigError::at_key(
            file,
            text,
            key,
            format!("`{key}` = {hz} must divide 1000 Hz"),
        ));
    }
    Ok(())
}

impl Scenario {
    /// Loads and validates a scenario. Relative paths inside it are relative
    /// to the scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path, format!("cannot read scenario: {e}")))?;
        Self::parse(path, &text)
    }

    /// Parses a scenario (`file` names it in errors and anchors relative paths).
    pub fn parse(file: &Path, text: &str) -> Result<Self, ConfigError> {
        let mut raw: ScenarioFile = etna_config::parse_toml(file, text)?;
        let base = file.parent().unwrap_or(Path::new("."));
        let resolve = |p: &Path| {
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            }
        };

        if !(raw.scenario.duration_s.is_finite() && raw.scenario.duration_s > 0.0) {
            return Err(ConfigError::at_key(
                file,
                text,
                "duration_s",
                "`duration_s` must be > 0",
            ));
        }
        if !(raw.scenario.settle_s.is_finite() && raw.scenario.settle_s >= 0.0) {
            return Err(ConfigError::at_key(
                file,
                text,
                "settle_s",
                "`settle_s` must be ≥ 0",
            ));
        }
        rate_divides(file, text, "rate_hz", raw.controller.rate_hz)?;
        rate_divides(file, text, "rate_hz", raw.planner.rate_hz)?;
        rate_divides(file, text, "rate_hz", raw.estimator.rate_hz)?;
        if raw.planner.window_dt_s.is_nan() || raw.planner.window_dt_s <= 0.0 {
            return Err(ConfigError::at_key(
                file,
                text,
                "window_dt_s",
                "`window_dt_s` must be > 0",
            ));
        }
        let platform = match &raw.scenario.platform {
            Some(p) => PlatformModel::from_file(&resolve(p))?,
            None => PlatformModel::lru(),
        };
        raw.controller
            .nlc
            .validate()
            .map_err(|e| e.into_config_error(file, text))?;
        raw.controller
            .passivity
            .validate()
            .map_err(|e| e.into_config_error(file, text))?;
        raw.controller
            .impedance
            .validate()
            .map_err(|e| e.into_config_error(file, text))?;
        raw.steering
            .validate()
            .map_err(|e| e.into_config_error(file, text))?;
        raw.arm
            .validate()
            .map_err(|e| e.into_config_error(file, text))?;
        raw.estimator
            .odometry
            .validate()
            .map_err(|(key, reason)| ConfigError::at_key(file, text, key, reason))?;
        resolve_terrain_path(&mut raw.simulator, &resolve);
        raw.simulator.validate(file, text)?;

        let mut trajectory_config = raw.trajectory.clone();
        if let TrajectoryConfig::Csv { path, .. } = &mut trajectory_config {
            // Absolute, so that `build` (which resolves relative paths
            // against the file's directory again) does not join it twice.
            let resolved = resolve(path);
            *path = std::path::absolute(&resolved).unwrap_or(resolved);
        }
        let trajectory = trajectory_config.build(file).map_err(|e| ConfigError {
            file: e.file.clone(),
            line: e.line,
            column: None,
            reason: e.reason.clone(),
        })?;
        let mut simulator = raw.simulator;
        if raw.scenario.start_on_trajectory {
            place_at_start(&mut simulator, &trajectory);
        }
        Ok(Self {
            file: file.to_path_buf(),
            run: raw.scenario,
            platform,
            trajectory_config,
            trajectory,
            controller: raw.controller,
            planner: raw.planner,
            steering: raw.steering,
            wheels: raw.wheels,
            arm: raw.arm,
            estimator: raw.estimator,
            simulator,
        })
    }

    /// Replaces the trajectory by the CSV file `path` (the `--trajectory` option).
    pub fn with_trajectory_file(mut self, path: &Path) -> Result<Self, ConfigError> {
        let config = TrajectoryConfig::Csv {
            path: path.to_path_buf(),
            max_speed: etna_control::trajectory::CsvLimits::default().max_speed,
            max_yaw_rate: etna_control::trajectory::CsvLimits::default().max_yaw_rate,
        };
        self.trajectory = config.build(path).map_err(|e| ConfigError {
            file: e.file.clone(),
            line: e.line,
            column: None,
            reason: e.reason.clone(),
        })?;
        self.trajectory_config = config;
        if self.run.start_on_trajectory {
            place_at_start(&mut self.simulator, &self.trajectory);
        }
        Ok(self)
    }

    /// Number of HAL ticks of the run.
    pub fn ticks(&self) -> u64 {
        (self.run.duration_s * 1000.0).round() as u64
    }
}

/// Text of the default scenario (`deploy/scenarios/figure_eight.toml`).
pub const DEFAULT_SCENARIO: &str = include_str!("../../../deploy/scenarios/figure_eight.toml");

/// Loads `path`, or the built-in default scenario, and applies a trajectory override.
pub fn load_or_default(
    path: Option<&Path>,
    trajectory: Option<&Path>,
) -> Result<Scenario, ConfigError> {
    let scenario = match path {
        Some(p) => Scenario::load(p)?,
        None => Scenario::parse(Path::new("<built-in figure_eight.toml>"), DEFAULT_SCENARIO)?,
    };
    match trajectory {
        Some(t) => scenario.with_trajectory_file(t),
        None => Ok(scenario),
    }
}

/// An etna service process, configured from a scenario file.
#[derive(Debug, clap::Parser)]
pub struct ServiceArgs {
    /// Options every etna process takes.
    #[command(flatten)]
    pub common: etna_runtime::CommonArgs,
    /// Replace the scenario's trajectory by this CSV file (t,x,y,theta[,v,omega]).
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
}

/// The scenario a service process runs with: `--scenario` (or the default)
/// with `--trajectory` applied. Bad input is printed with the process name
/// and gives exit code 2.
pub fn service_scenario(
    process: &str,
    args: &ServiceArgs,
) -> Result<Scenario, std::process::ExitCode> {
    load_or_default(args.common.scenario.as_deref(), args.trajectory.as_deref()).map_err(|e| {
        eprintln!("{process}: {e}");
        std::process::ExitCode::from(2)
    })
}

/// The `main` of a service process: parse the command line, load the
/// scenario, build the node with `build` and run it in its IPC shell.
/// Bad input (scenario, trajectory, configuration) exits with 2.
pub fn service_main<N: etna_runtime::Node>(
    process: &str,
    build: impl FnOnce(&Scenario) -> Result<N, String>,
) -> std::process::ExitCode {
    use clap::Parser;
    let args = ServiceArgs::parse();
    let scenario = match service_scenario(process, &args) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let mut node = match build(&scenario) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("{process}: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let exit = etna_runtime::run_node(&mut node, &args.common);
    etna_runtime::exit_code(process, exit)
}
