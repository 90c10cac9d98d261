//! Selecting a trajectory by configuration.

use super::{
    Circle, CsvLimits, CsvTrajectory, FigureEight, FigureEightConfig, FigureEightStart, Peanut,
    PeanutConfig, PlatformTrajectory, Reference, Sinusoid, SinusoidConfig, StrangeEight,
    StrangeEightConfig, TrajectoryError, XProfile,
};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Any of the trajectories of this module.
#[derive(Debug, Clone, PartialEq)]
pub enum Trajectory {
    /// Constant-speed lemniscate (§4.2.2).
    FigureEight(FigureEight),
    /// Exp. 3.6 sinusoid.
    Sinusoid(Sinusoid),
    /// Constant-curvature circle.
    Circle(Circle),
    /// From a CSV file.
    Csv(CsvTrajectory),
    /// Trapezoidal x profile (Exp. 3.1, 3.2).
    XProfile(XProfile),
    /// Peanut (Exp. 4.1).
    Peanut(Peanut),
    /// Strange eight (Exp. 4.2).
    StrangeEight(StrangeEight),
}

impl PlatformTrajectory for Trajectory {
    fn sample(&self, t: f64) -> Reference {
        match self {
            Self::FigureEight(x) => x.sample(t),
            Self::Sinusoid(x) => x.sample(t),
            Self::Circle(x) => x.sample(t),
            Self::Csv(x) => x.sample(t),
            Self::XProfile(x) => x.sample(t),
            Self::Peanut(x) => x.sample(t),
            Self::StrangeEight(x) => x.sample(t),
        }
    }

    fn duration(&self) -> f64 {
        match self {
            Self::FigureEight(x) => x.duration(),
            Self::Sinusoid(x) => x.duration(),
            Self::Circle(x) => x.duration(),
            Self::Csv(x) => x.duration(),
            Self::XProfile(x) => x.duration(),
            Self::Peanut(x) => x.duration(),
            Self::StrangeEight(x) => x.duration(),
        }
    }
}

/// TOML selection of a trajectory, e.g. `kind = "figure_eight"` plus the
/// fields of that kind's configuration.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectoryConfig {
    /// [`FigureEightConfig`] fields.
    FigureEight {
        /// Extent along x, m.
        #[serde(default = "default_eight_length")]
        length: f64,
        /// Extent along y, m.
        #[serde(default = "default_eight_width")]
        width: f64,
        /// Speed, m/s.
        #[serde(default = "default_eight_speed")]
        speed: f64,
        /// Laps.
        #[serde(default = "default_eight_laps")]
        laps: u32,
        /// Start point: `lobe` (tangent +x) or `crossing` (zero curvature).
        #[serde(default)]
        start: FigureEightStart,
        /// Place the crossing here, m (default: the start point at the origin).
        #[serde(default)]
        center: Option<[f64; 2]>,
    },
    /// [`PeanutConfig`] fields (defaults: the PEL sand box).
    Peanut(PeanutConfig),
    /// [`StrangeEightConfig`] fields (defaults: the PEL sand box).
    StrangeEight(StrangeEightConfig),
    /// [`SinusoidConfig`] fields.
    Sinusoid {
        /// x velocity, m/s.
        #[serde(default = "default_sin_speed")]
        speed_x: f64,
        /// Amplitude, m.
        #[serde(default = "default_sin_amplitude")]
        amplitude: f64,
        /// Wavelength, m.
        #[serde(default = "default_sin_wavelength")]
        wavelength: f64,
        /// Periods.
        #[serde(default = "default_sin_periods")]
        periods: f64,
    },
    /// A circle.
    Circle {
        /// Radius, m.
        radius: f64,
        /// Speed, m/s.
        speed: f64,
        /// Laps.
        laps: u32,
    },
    /// Trapezoidal position profile along x with heading 0 ([`XProfile`]).
    XProfile {
        /// `[t, x]` points, s and m; the first at t = 0.
        waypoints: Vec<[f64; 2]>,
    },
    /// A CSV file; a relative `path` is resolved against the configuration file's directory.
    Csv {
        /// The file.
        path: PathBuf,
        /// Largest speed, m/s.
        #[serde(default = "default_csv_speed")]
        max_speed: f64,
        /// Largest yaw rate, rad/s.
        #[serde(default = "default_csv_yaw_rate")]
        max_yaw_rate: f64,
    },
}

fn default_eight_length() -> f64 {
    FigureEightConfig::default().length
}
fn default_eight_width() -> f64 {
    FigureEightConfig::default().width
}
fn default_eight_speed() -> f64 {
    FigureEightConfig::default().speed
}
fn default_eight_laps() -> u32 {
    FigureEightConfig::default().laps
}
fn default_sin_speed() -> f64 {
    SinusoidConfig::default().speed_x
}
fn default_sin_amplitude() -> f64 {
    SinusoidConfig::default().amplitude
}
fn default_sin_wavelength() -> f64 {
    SinusoidConfig::default().wavelength
}
fn default_sin_periods() -> f64 {
    SinusoidConfig::default().periods
}
fn default_csv_speed() -> f64 {
    CsvLimits::default().max_speed
}
fn default_csv_yaw_rate() -> f64 {
    CsvLimits::default().max_yaw_rate
}

impl TrajectoryConfig {
    /// Builds the trajectory; `config_file` names the configuration in errors
    /// and anchors relative CSV paths.
    pub fn build(&self, config_file: &Path) -> Result<Trajectory, TrajectoryError> {
        let invalid = |e: crate::parameter::InvalidParameter| TrajectoryError {
            file: config_file.to_path_buf(),
            line: None,
            reason: e.to_string(),
        };
        Ok(match self {
            Self::FigureEight {
                length,
                width,
                speed,
                laps,
                start,
                center,
            } => Trajectory::FigureEight(
                FigureEight::new(&FigureEightConfig {
                    length: *length,
                    width: *width,
                    speed: *speed,
                    laps: *laps,
                    start: *start,
                    center: *center,
                })
                .map_err(invalid)?,
            ),
            Self::Peanut(c) => Trajectory::Peanut(Peanut::new(c).map_err(invalid)?),
            Self::StrangeEight(c) => {
                Trajectory::StrangeEight(StrangeEight::new(c).map_err(invalid)?)
            }
            Self::Sinusoid {
                speed_x,
                amplitude,
                wavelength,
                periods,
            } => Trajectory::Sinusoid(
                Sinusoid::new(&SinusoidConfig {
                    speed_x: *speed_x,
                    amplitude: *amplitude,
                    wavelength: *wavelength,
                    periods: *periods,
                })
                .map_err(invalid)?,
            ),
            Self::XProfile { waypoints } => {
                Trajectory::XProfile(XProfile::new(waypoints).map_err(invalid)?)
            }
            Self::Circle {
                radius,
                speed,
                laps,
            } => {
                if !(radius.is_finite() && *radius > 0.0 && speed.is_finite() && *speed > 0.0) {
                    return Err(TrajectoryError {
                        file: config_file.to_path_buf(),
                        line: None,
                        reason: format!(
                            "circle needs radius > 0 and speed > 0, got {radius}, {speed}"
                        ),
                    });
                }
                Trajectory::Circle(Circle::new(*radius, *speed, *laps))
            }
            Self::Csv {
                path,
                max_speed,
                max_yaw_rate,
            } => {
                let resolved = if path.is_relative() {
                    config_file.parent().unwrap_or(Path::new(".")).join(path)
                } else {
                    path.clone()
                };
                Trajectory::Csv(CsvTrajectory::load_with_limits(
                    &resolved,
                    &CsvLimits {
                        max_speed: *max_speed,
                        max_yaw_rate: *max_yaw_rate,
                    },
                )?)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_parse_with_defaults_and_unknown_keys_are_refused() {
        let f = Path::new("planner.toml");
        let c: TrajectoryConfig =
            etna_config::parse_toml(f, "kind = \"figure_eight\"\nlaps = 1\n").unwrap();
        let t = c.build(f).unwrap();
        assert!(matches!(t, Trajectory::FigureEight(_)));
        assert!(t.duration() > 0.0);
        let e =
            etna_config::parse_toml::<TrajectoryConfig>(f, "kind = \"sinusoid\"\namplitud = 1.0\n")
                .unwrap_err();
        assert!(e.reason.contains("amplitud"), "{e}");
        for (text, key) in [
            ("kind = \"peanut\"\npinch = 0.5\n", None),
            ("kind = \"strange_eight\"\nlaps = 1\n", None),
            ("kind = \"peanut\"\npinchh = 0.5\n", Some("pinchh")),
            (
                "kind = \"strange_eight\"\nasymmetry = 0.6\n",
                Some("asymmetry"),
            ),
        ] {
            let built = etna_config::parse_toml::<TrajectoryConfig>(f, text)
                .map_err(|e| e.reason)
                .and_then(|c| c.build(f).map_err(|e| e.reason));
            match (built, key) {
                (Ok(t), None) => assert!(t.duration() > 0.0),
                (Err(e), Some(k)) => assert!(e.contains(k), "{text}: {e}"),
                (r, k) => panic!("{text}: {r:?}, expected error on {k:?}"),
            }
        }
        let e = etna_config::parse_toml::<TrajectoryConfig>(f, "kind = \"spiral\"\n").unwrap_err();
        assert!(e.reason.contains("spiral"), "{e}");
    }

    #[test]
    fn shipped_sample_file_loads_relative_to_the_config() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/trajectories");
        let cfg = TrajectoryConfig::Csv {
            path: "rounded_square.csv".into(),
            max_speed: default_csv_speed(),
            max_yaw_rate: default_csv_yaw_rate(),
        };
        let t = cfg.build(&dir.join("planner.toml")).unwrap();
        assert!(t.duration() > 10.0);
        // It is a closed loop: start and end coincide.
        let (a, b) = (t.sample(0.0), t.sample(t.duration()));
        assert!((a.x - b.x).hypot(a.y - b.y) < 1e-9);
    }
}
