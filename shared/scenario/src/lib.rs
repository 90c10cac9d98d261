//! Scenario files. A scenario names the trajectory, platform, seed and
//! duration of a run and carries one section per node (`[steering]`,
//! `[wheels]`, `[arm]`, `[controller]`, `[planner]`, `[estimator]`,
//! `[simulator]`). This crate reads what every node shares (`[scenario]`,
//! the platform, `[trajectory]`) and hands each node its own section
//! ([`Scenario::section`]), which the node parses into its own configuration
//! type. The process graph hands the same file to every process
//! (`--scenario FILE`) and the in-process runner reads it once, so both
//! compose identical cores.

use etna_config::ConfigError;
use etna_control::trajectory::{PlatformTrajectory, Reference, Trajectory, TrajectoryConfig};
use etna_model::PlatformModel;
use serde::Deserialize;
use std::path::{Path, PathBuf};

mod section;
mod trajectory_window;
pub use section::Section;
pub use trajectory_window::window_reference;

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

/// The sections a scenario may have besides `[scenario]` and `[trajectory]`,
/// one per node (the simulator's is `[simulator]`).
pub const NODE_SECTIONS: [&str; 8] = [
    "steering",
    "wheels",
    "arm",
    "controller",
    "planner",
    "estimator",
    "simulator",
    "dnn_inference",
];

/// A loaded scenario: the shared sections validated, the node sections
/// handed out on request.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file it came from.
    pub file: PathBuf,
    text: String,
    /// `[scenario]`.
    pub run: RunSection,
    /// The platform model.
    pub platform: PlatformModel,
    /// `[trajectory]` as written.
    pub trajectory_config: TrajectoryConfig,
    /// The trajectory, built.
    pub trajectory: Trajectory,
}

/// The trajectory of `[trajectory]` in the scenario `file` with `text`. A
/// refusal without a line (an unreadable CSV file, an impossible circle)
/// is placed at `[trajectory]` of the scenario; the CSV's own errors keep
/// their file:line. Without `text` (a `--trajectory` CSV), as refused.
fn build_trajectory(
    config: &TrajectoryConfig,
    file: &Path,
    text: Option<&str>,
) -> Result<Trajectory, ConfigError> {
    config.build(file).map_err(|e| match (e.line, text) {
        (Some(_), _) | (None, None) => ConfigError {
            file: e.file.clone(),
            line: e.line,
            column: None,
            reason: e.reason.clone(),
        },
        (None, Some(text)) => {
            let key = if matches!(config, TrajectoryConfig::Csv { .. }) {
                "path"
            } else {
                "kind"
            };
            let reason = if e.file == file {
                e.reason.clone()
            } else {
                format!("`trajectory.{key}`: {}: {}", e.file.display(), e.reason)
            };
            Section::new(file, text, "trajectory").error_at(key, reason)
        }
    })
}

impl Scenario {
    /// Loads a scenario. Relative paths inside it are relative to the
    /// scenario file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path, format!("cannot read scenario: {e}")))?;
        Self::parse(path, &text)
    }

    /// Parses a scenario (`file` names it in errors and anchors relative
    /// paths): `[scenario]` and `[trajectory]` are validated, an unknown
    /// top-level table is refused at its line.
    pub fn parse(file: &Path, text: &str) -> Result<Self, ConfigError> {
        let tables: toml::Table = etna_config::parse_toml(file, text)?;
        for name in tables.keys() {
            let known = matches!(name.as_str(), "scenario" | "trajectory")
                || NODE_SECTIONS.contains(&name.as_str());
            if !known {
                return Err(ConfigError::at_key(
                    file,
                    text,
                    name,
                    format!(
                        "unknown section `{name}`, expected `scenario`, `trajectory` or one of `{}`",
                        NODE_SECTIONS.join("`, `")
                    ),
                ));
            }
        }
        let scenario = Section::new(file, text, "scenario").parse::<Option<RunSection>>()?;
        let Some(run) = scenario else {
            return Err(ConfigError::new(file, "missing section `[scenario]`"));
        };
        let trajectory =
            Section::new(file, text, "trajectory").parse::<Option<TrajectoryConfig>>()?;
        let Some(raw_trajectory) = trajectory else {
            return Err(ConfigError::new(file, "missing section `[trajectory]`"));
        };
        let run_section = Section::new(file, text, "scenario");
        if !(run.duration_s.is_finite() && run.duration_s > 0.0) {
            return Err(run_section.error_at("duration_s", "`duration_s` must be > 0"));
        }
        if !(run.settle_s.is_finite() && run.settle_s >= 0.0) {
            return Err(run_section.error_at("settle_s", "`settle_s` must be ≥ 0"));
        }
        let platform = match &run.platform {
            Some(p) => PlatformModel::from_file(&section::resolve(file, p)).map_err(|e| {
                if e.line.is_some() {
                    e
                } else {
                    // The platform file could not be read: say which key named it.
                    run_section.error_at("platform", format!("`scenario.platform`: {e}"))
                }
            })?,
            None => PlatformModel::lru(),
        };
        let mut trajectory_config = raw_trajectory;
        if let TrajectoryConfig::Csv { path, .. } = &mut trajectory_config {
            // Absolute, so that `build` (which resolves relative paths
            // against the file's directory again) does not join it twice.
            let resolved = section::resolve(file, path);
            *path = std::path::absolute(&resolved).unwrap_or(resolved);
        }
        let trajectory = build_trajectory(&trajectory_config, file, Some(text))?;
        Ok(Self {
            file: file.to_path_buf(),
            text: text.to_string(),
            run,
            platform,
            trajectory_config,
            trajectory,
        })
    }

    /// The node section `name` (one of [`NODE_SECTIONS`]) for its node to
    /// parse; an absent section parses to the node's defaults.
    pub fn section<'a>(&'a self, name: &'a str) -> Section<'a> {
        debug_assert!(NODE_SECTIONS.contains(&name), "not a node section: {name}");
        Section::new(&self.file, &self.text, name)
    }

    /// Replaces the trajectory by the CSV file `path` (the `--trajectory` option).
    pub fn with_trajectory_file(mut self, path: &Path) -> Result<Self, ConfigError> {
        // Absolute, since `build` resolves a relative CSV path against the
        // directory of the file it is given (here the CSV itself).
        let path = &std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
        let config = TrajectoryConfig::Csv {
            path: path.to_path_buf(),
            max_speed: etna_control::trajectory::CsvLimits::default().max_speed,
            max_yaw_rate: etna_control::trajectory::CsvLimits::default().max_yaw_rate,
        };
        self.trajectory = build_trajectory(&config, path, None)?;
        self.trajectory_config = config;
        Ok(self)
    }

    /// A node's refusal of its configuration (`[controller.mpc] \`q\`: …`,
    /// as the nodes word them) placed in this scenario: `file:line: …` at
    /// the named key of the named table, else at the table's header, else
    /// naming the file. A refusal that already names the file is returned
    /// as it is.
    pub fn locate(&self, refusal: &str) -> String {
        let file = self.file.display().to_string();
        if refusal.contains(&file) {
            return refusal.to_string();
        }
        self.locate_error(refusal).to_string()
    }

    /// [`Scenario::locate`] as a [`ConfigError`] (file, line and reason
    /// apart), for a caller that collects errors of several files.
    pub fn locate_error(&self, refusal: &str) -> ConfigError {
        let table = refusal
            .strip_prefix('[')
            .and_then(|r| r.split_once(']'))
            .map(|(t, _)| t);
        let key = refusal
            .split('`')
            .nth(1)
            .filter(|k| !k.is_empty() && !k.contains(char::is_whitespace));
        let header_line = |t: &str| {
            let header = format!("[{t}]");
            self.text
                .lines()
                .position(|l| l.trim() == header)
                .map(|i| i + 1)
        };
        let located = match (table, key) {
            (Some(t), None) if header_line(t).is_some() => ConfigError {
                file: self.file.clone(),
                line: header_line(t),
                column: Some(1),
                reason: refusal.to_string(),
            },
            (Some(t), key) => {
                let (section, sub) = t.split_once('.').unwrap_or((t, ""));
                let key = match (sub, key) {
                    ("", Some(k)) => k.to_string(),
                    (sub, Some(k)) => format!("{sub}.{k}"),
                    ("", None) => section.to_string(),
                    (sub, None) => sub.to_string(),
                };
                Section::new(&self.file, &self.text, section).error_at(&key, refusal)
            }
            (None, Some(k)) => ConfigError::at_key(&self.file, &self.text, k, refusal),
            (None, None) => ConfigError::new(&self.file, refusal),
        };
        located
    }

    /// The scenario text as read (a recording stores it for replays).
    pub fn text(&self) -> &str {
        &self.text
    }

    /// The reference at t = 0: where `start_on_trajectory` places the rover.
    pub fn trajectory_start(&self) -> Reference {
        self.trajectory.sample(0.0)
    }

    /// Number of HAL ticks of the run.
    pub fn ticks(&self) -> u64 {
        etna_contracts::ticks_from_seconds(self.run.duration_s)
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

/// A node section's rate must divide the HAL tick rate
/// ([`etna_contracts::TICK_RATE_HZ`]); returns the period in ticks.
pub fn period_ticks(section: &Section, key: &str, hz: u32) -> Result<u64, ConfigError> {
    if !etna_contracts::rate_divides_tick_rate(hz) {
        return Err(section.error_at(
            key,
            format!(
                "[{}] `{key}` = {hz} must divide the tick rate, {} Hz",
                section.name(),
                etna_contracts::TICK_RATE_HZ
            ),
        ));
    }
    Ok(etna_contracts::period_ticks(hz))
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "[scenario]\nname = \"t\"\nduration_s = 1.0\n\n\
                        [trajectory]\nkind = \"figure_eight\"\n";

    #[derive(Debug, Default, PartialEq, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Gains {
        rate_hz: u32,
        kx: f64,
    }

    fn parse(extra: &str) -> Result<Scenario, ConfigError> {
        Scenario::parse(Path::new("s.toml"), &format!("{HEAD}{extra}"))
    }

    #[test]
    fn the_default_scenario_loads() {
        let s = load_or_default(None, None).unwrap();
        assert!(s.ticks() > 0);
    }

    #[test]
    fn a_node_section_parses_into_the_nodes_type_and_defaults_when_absent() {
        let s = parse("[controller]\nkx = 0.5\n").unwrap();
        let g: Gains = s.section("controller").parse().unwrap();
        assert_eq!(
            g,
            Gains {
                rate_hz: 0,
                kx: 0.5
            }
        );
        assert_eq!(
            s.section("planner").parse::<Gains>().unwrap(),
            Gains::default()
        );
    }

    #[test]
    fn an_unknown_key_of_a_section_is_refused_at_its_line() {
        // HEAD has 6 lines: the header is on line 7, the key on line 8.
        let s = parse("[controller]\nkz = 1.0\n").unwrap();
        let e = s.section("controller").parse::<Gains>().unwrap_err();
        assert_eq!(e.line, Some(8), "{e}");
        assert!(e.reason.contains("kz"), "{e}");
        assert!(e.to_string().starts_with("s.toml:8:"), "{e}");
    }

    #[test]
    fn an_unknown_section_is_refused_at_its_line() {
        let e = parse("[wheel]\nmode = \"torque\"\n").unwrap_err();
        assert_eq!(e.line, Some(7), "{e}");
        assert!(e.reason.contains("unknown section `wheel`"), "{e}");
    }

    #[test]
    fn a_section_error_names_the_key_inside_that_section() {
        // `rate_hz` appears in two sections; the error is at the planner's.
        let s = parse("[controller]\nrate_hz = 50\n[planner]\nkx = 1.0\nrate_hz = 7\n").unwrap();
        let section = s.section("planner");
        let e = period_ticks(&section, "rate_hz", 7).unwrap_err();
        assert_eq!(e.line, Some(11), "{e}");
        assert!(e.reason.contains("[planner] `rate_hz` = 7"), "{e}");
        assert_eq!(
            period_ticks(&s.section("controller"), "rate_hz", 50).unwrap(),
            20
        );
    }

    #[test]
    fn a_missing_shared_section_and_a_bad_duration_are_refused() {
        let e = Scenario::parse(
            Path::new("s.toml"),
            "[trajectory]\nkind = \"figure_eight\"\n",
        )
        .unwrap_err();
        assert!(e.reason.contains("[scenario]"), "{e}");
        let e = Scenario::parse(
            Path::new("s.toml"),
            &HEAD.replace("duration_s = 1.0", "duration_s = -1.0"),
        )
        .unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
    }
    #[test]
    fn a_node_refusal_is_placed_at_its_key_its_table_or_the_file() {
        let text = format!(
            "{HEAD}\n[controller]\nkind = \"mpc\"\n\n[controller.mpc]\nq = [1.0]\nnominal_reference = [0.1, 0.0]\n"
        );
        let s = Scenario::parse(Path::new("s.toml"), &text).unwrap();
        // Lines: [controller] 8, [controller.mpc] 11, nominal_reference 13.
        let at = s.locate("[controller.mpc] `nominal_reference`: no stabilising DARE solution");
        assert!(at.starts_with("s.toml:13:"), "{at}");
        assert!(at.ends_with("[controller.mpc] `nominal_reference`: no stabilising DARE solution"));
        assert!(s
            .locate("[controller.mpc] weights disagree")
            .starts_with("s.toml:11:"));
        assert!(s
            .locate("[controller] `kind` wants an MPC")
            .starts_with("s.toml:9:"));
        assert!(s.locate("`kind`: unknown").starts_with("s.toml:6:"));
        assert_eq!(s.locate("no config at all"), "s.toml: no config at all");
        // Already placed: unchanged.
        assert_eq!(s.locate("s.toml:3: bad"), "s.toml:3: bad");
    }
}
