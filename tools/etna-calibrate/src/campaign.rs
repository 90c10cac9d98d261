//! Campaign files: the calibration drives of §4.1.3 (Fig. 4.2) on the
//! simulator, with the node sections every drive shares.
//!
//! ```toml
//! [campaign]
//! name = "calibration_campaign"
//! seed = 7                   # endpoint measurement noise
//! position_noise = 0.02      # m, 1σ of each measured coordinate
//! heading_noise_deg = 0.5    # deg, 1σ of a measured heading
//! settle_s = 3.0             # standstill before the end point is measured
//!
//! [simulator]                # as in a scenario (kinematic + terrain + body_slip)
//! [controller]               # as in a scenario; kind and profile are set per drive
//!
//! [[drive]]
//! name = "b_uphill"
//! profile = "../trajectories/calibration/b_uphill.csv"   # t,v_x,v_y,omega
//! start = [20.0, 30.0, 45.0]                             # x, y (m), θ (deg)
//! weight = 1.0
//! ```
//!
//! Refused with file:line: fewer drives than the six parameters need (3
//! constraints per drive), a drive whose nominal path closes a loop
//! (footnote 3: its scaling is undefined), bad numbers, unknown keys.

use etna_config::ConfigError;
use etna_control::velocity_profile::VelocityProfile;
use etna_model::slip::N_SLIP_PARAMS;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Constraints one drive gives: its end pose (x, y, θ).
pub const CONSTRAINTS_PER_DRIVE: usize = 3;

/// A drive whose end point is closer to its start than this fraction of its
/// length closes a loop (footnote 3 of §4.1.3).
pub const LOOP_CLOSURE_RATIO: f64 = 0.2;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CampaignSection {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default = "default_seed")]
    seed: u64,
    position_noise: f64,
    heading_noise_deg: f64,
    #[serde(default = "default_settle")]
    settle_s: f64,
}

fn default_seed() -> u64 {
    1
}

fn default_settle() -> f64 {
    3.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DriveEntry {
    name: String,
    profile: PathBuf,
    start: [f64; 3],
    #[serde(default = "default_weight")]
    weight: f64,
}

fn default_weight() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
struct CampaignFile {
    campaign: CampaignSection,
    #[serde(default)]
    drive: Vec<DriveEntry>,
    #[serde(flatten)]
    nodes: toml::Table,
}

/// One calibration drive of a campaign.
#[derive(Debug, Clone)]
pub struct CampaignDrive {
    /// Name (output folder, plots, endpoints.csv).
    pub name: String,
    /// The velocity profile file (absolute).
    pub profile_path: PathBuf,
    /// The profile, validated.
    pub profile: VelocityProfile,
    /// Start pose (x, y, θ), m, m, rad.
    pub start: [f64; 3],
    /// Weight of the drive in (4.17).
    pub weight: f64,
    /// Line of its `[[drive]]` in the campaign file.
    pub line: usize,
}

/// A loaded and validated campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The campaign file.
    pub file: PathBuf,
    /// Name.
    pub name: String,
    /// What it is.
    pub description: String,
    /// Seed of the endpoint measurement noise.
    pub seed: u64,
    /// 1σ of a measured coordinate, m.
    pub position_noise: f64,
    /// 1σ of a measured heading, rad.
    pub heading_noise: f64,
    /// Standstill after each profile before the end point is measured, s.
    pub settle_s: f64,
    /// The drives.
    pub drives: Vec<CampaignDrive>,
    /// The node sections (`[simulator]`, `[controller]`, …) every drive shares.
    pub nodes: toml::Table,
}

/// 1-based lines of the `[[drive]]` headers of `text`.
fn drive_lines(text: &str) -> Vec<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim_start().starts_with("[[drive]]"))
        .map(|(i, _)| i + 1)
        .collect()
}

impl Campaign {
    /// Loads and validates a campaign file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path, format!("cannot read campaign: {e}")))?;
        Self::parse(path, &text)
    }

    /// Parses a campaign (`file` anchors relative paths and names errors).
    pub fn parse(file: &Path, text: &str) -> Result<Self, ConfigError> {
        let raw: CampaignFile = etna_config::parse_toml(file, text)?;
        let at = |line: usize, reason: String| ConfigError {
            file: file.to_path_buf(),
            line: Some(line),
            column: Some(1),
            reason,
        };
        let key = |k: &str, reason: String| ConfigError::at_key(file, text, k, reason);
        for name in raw.nodes.keys() {
            if !etna_scenario::NODE_SECTIONS.contains(&name.as_str()) {
                return Err(key(
                    name,
                    format!(
                        "unknown section `{name}`, expected `campaign`, `drive` or one of `{}`",
                        etna_scenario::NODE_SECTIONS.join("`, `")
                    ),
                ));
            }
        }
        let c = &raw.campaign;
        for (k, v) in [
            ("position_noise", c.position_noise),
            ("heading_noise_deg", c.heading_noise_deg),
            ("settle_s", c.settle_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(key(k, format!("`{k}` must be finite and ≥ 0, got {v}")));
            }
        }
        let lines = drive_lines(text);
        let needed = N_SLIP_PARAMS.div_ceil(CONSTRAINTS_PER_DRIVE);
        if raw.drive.len() < needed {
            let line = lines
                .first()
                .copied()
                .or_else(|| etna_config::find_key_line(text, "campaign"))
                .unwrap_or(1);
            return Err(at(
                line,
                format!(
                    "{} drive(s) give {} constraints, fewer than the {N_SLIP_PARAMS} slip parameters: \
                     a campaign needs at least {needed} drives ([[drive]] entries), and many more \
                     for a well-determined fit (§4.1.2: n_ξ n_t ≫ n_p)",
                    raw.drive.len(),
                    CONSTRAINTS_PER_DRIVE * raw.drive.len()
                ),
            ));
        }
        let base = file.parent().unwrap_or(Path::new("."));
        let mut drives: Vec<CampaignDrive> = Vec::with_capacity(raw.drive.len());
        for (i, d) in raw.drive.iter().enumerate() {
            let line = lines.get(i).copied().unwrap_or(1);
            if d.name.is_empty() || d.name.contains(['/', '\\', ',']) || d.name.starts_with('.') {
                return Err(at(
                    line,
                    format!(
                        "drive name {:?} must be a plain file name (no '/', ',')",
                        d.name
                    ),
                ));
            }
            if drives.iter().any(|o| o.name == d.name) {
                return Err(at(line, format!("drive `{}` appears twice", d.name)));
            }
            if !d.start.iter().all(|v| v.is_finite()) {
                return Err(at(
                    line,
                    format!("drive `{}`: `start` = {:?} must be finite", d.name, d.start),
                ));
            }
            if !(d.weight.is_finite() && d.weight > 0.0) {
                return Err(at(
                    line,
                    format!("drive `{}`: `weight` must be > 0, got {}", d.name, d.weight),
                ));
            }
            let resolved = base.join(&d.profile);
            let profile_path = std::path::absolute(&resolved).unwrap_or(resolved);
            let profile = VelocityProfile::load(&profile_path)
                .map_err(|e| at(line, format!("drive `{}`: profile {e}", d.name)))?;
            let start = [d.start[0], d.start[1], d.start[2].to_radians()];
            let path = profile.nominal_path(start, 0.01);
            let end = path[path.len() - 1];
            let length = profile.path_length();
            let distance = (end[0] - start[0]).hypot(end[1] - start[1]);
            if distance < LOOP_CLOSURE_RATIO * length {
                return Err(at(
                    line,
                    format!(
                        "drive `{}` closes a loop: its nominal end is {distance:.2} m from its start \
                         after {length:.1} m (< {:.0} % of the length); a loop leaves the scaling \
                         of the slip undetermined (§4.1.3, footnote 3)",
                        d.name,
                        100.0 * LOOP_CLOSURE_RATIO
                    ),
                ));
            }
            drives.push(CampaignDrive {
                name: d.name.clone(),
                profile_path,
                profile,
                start,
                weight: d.weight,
                line,
            });
        }
        Ok(Self {
            file: file.to_path_buf(),
            name: c.name.clone(),
            description: c.description.clone(),
            seed: c.seed,
            position_noise: c.position_noise,
            heading_noise: c.heading_noise_deg.to_radians(),
            settle_s: c.settle_s,
            drives,
            nodes: raw.nodes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn write_profile(dir: &Path, name: &str, rows: &[(f64, [f64; 3])]) {
        let mut f = std::fs::File::create(dir.join(name)).unwrap();
        f.write_all(VelocityProfile::csv_of(rows).as_bytes())
            .unwrap();
    }

    const HEAD: &str = "[campaign]\nname = \"t\"\nposition_noise = 0.02\nheading_noise_deg = 0.5\n";

    fn setup() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        write_profile(
            dir.path(),
            "line.csv",
            &[(0.0, [0.3, 0.0, 0.0]), (20.0, [0.3, 0.0, 0.0])],
        );
        // A full circle of radius 1 m: ends where it started.
        let t = std::f64::consts::TAU / 0.3;
        write_profile(
            dir.path(),
            "circle.csv",
            &[(0.0, [0.3, 0.0, 0.3]), (t, [0.3, 0.0, 0.3])],
        );
        dir
    }

    fn drive(name: &str, profile: &str) -> String {
        format!(
            "\n[[drive]]\nname = \"{name}\"\nprofile = \"{profile}\"\nstart = [1.0, 2.0, 90.0]\n"
        )
    }

    #[test]
    fn a_campaign_loads_its_drives_with_their_lines_and_node_sections() {
        let dir = setup();
        let text = format!(
            "{HEAD}\n[simulator]\nseed = 3\n{}{}",
            drive("a", "line.csv"),
            drive("b", "line.csv")
        );
        let c = Campaign::parse(&dir.path().join("c.toml"), &text).unwrap();
        assert_eq!(c.drives.len(), 2);
        assert_eq!(c.drives[1].line, 14);
        assert!((c.drives[0].start[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((c.heading_noise - 0.5f64.to_radians()).abs() < 1e-15);
        assert_eq!(c.nodes["simulator"]["seed"].as_integer(), Some(3));
    }

    #[test]
    fn too_few_drives_a_loop_and_an_unknown_section_are_refused_at_their_line() {
        let dir = setup();
        let file = dir.path().join("c.toml");
        let e = Campaign::parse(&file, &format!("{HEAD}{}", drive("a", "line.csv"))).unwrap_err();
        assert_eq!(e.line, Some(6), "{e}");
        assert!(e.reason.contains("fewer than the 6 slip parameters"), "{e}");
        let text = format!(
            "{HEAD}{}{}",
            drive("a", "line.csv"),
            drive("o", "circle.csv")
        );
        let e = Campaign::parse(&file, &text).unwrap_err();
        assert_eq!(e.line, Some(11), "{e}");
        assert!(e.reason.contains("closes a loop"), "{e}");
        assert!(
            e.to_string()
                .starts_with(&format!("{}:11:", file.display())),
            "{e}"
        );
        let text = format!(
            "{HEAD}[planer]\nx = 1\n{}{}",
            drive("a", "line.csv"),
            drive("b", "line.csv")
        );
        let e = Campaign::parse(&file, &text).unwrap_err();
        assert_eq!(e.line, Some(5), "{e}");
    }

    #[test]
    fn a_bad_profile_is_named_with_its_own_line() {
        let dir = setup();
        std::fs::write(
            dir.path().join("bad.csv"),
            "t,v_x,v_y,omega\n0,0,0,0\n1,NaN,0,0\n",
        )
        .unwrap();
        let text = format!("{HEAD}{}{}", drive("a", "line.csv"), drive("b", "bad.csv"));
        let e = Campaign::parse(&dir.path().join("c.toml"), &text).unwrap_err();
        assert_eq!(e.line, Some(11), "{e}");
        assert!(e.reason.contains("bad.csv:3:"), "{e}");
    }
}
