//! Terrain descriptions in TOML (`config/terrain/*.toml`).
//!
//! ```toml
//! name = "pel"
//! bounds = [0.0, 10.0, 0.0, 5.0]      # x_min, x_max, y_min, y_max, m
//! base_height = 0.0
//! [soil]                              # default soil, see SoilSpec
//! peak_friction = 0.75
//! slope_slip = 0.6367                 # p1 of Eq. (4.2) at the reference
//! rolling_slip = 0.1089               # p2
//! lateral_slip = 0.2465               # p3
//! [[ramp]]
//! start = [7.0, 0.0]
//! direction_deg = 0.0                 # uphill direction
//! slope_deg = 15.0
//! transition = 0.3                    # blend width, m; `length` omitted: no top
//! [[wave]]
//! amplitude = 0.6
//! wavelength = 30.0
//! direction_deg = 17.0
//! [[patch]]
//! name = "loosened"
//! rect = [15.0, 25.0, 16.0, 24.0]     # or disc = [cx, cy, r]
//! [patch.soil]
//! rolling_slip = 0.1089
//! ```

use super::soil::{Soil, SoilReference, SoilSpec};
use super::terrain::{Ramp, Region, SoilPatch, Terrain, Wave};
use etna_config::ConfigError;
use serde::Deserialize;
use std::path::Path;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct SoilFile {
    peak_friction: f64,
    slope_slip: f64,
    rolling_slip: f64,
    lateral_slip: f64,
    load_exponent: f64,
    speed_coefficient: f64,
    slip_sinkage: f64,
}

impl Default for SoilFile {
    fn default() -> Self {
        let s = SoilSpec::table_4_1();
        Self {
            peak_friction: s.peak_friction,
            slope_slip: s.slope_slip,
            rolling_slip: s.rolling_slip,
            lateral_slip: s.lateral_slip,
            load_exponent: s.load_exponent,
            speed_coefficient: s.speed_coefficient,
            slip_sinkage: s.slip_sinkage,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RampFile {
    start: [f64; 2],
    direction_deg: f64,
    slope_deg: f64,
    #[serde(default)]
    length: Option<f64>,
    transition: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WaveFile {
    amplitude: f64,
    wavelength: f64,
    direction_deg: f64,
    #[serde(default)]
    phase_deg: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PatchFile {
    name: String,
    #[serde(default)]
    rect: Option<[f64; 4]>,
    #[serde(default)]
    disc: Option<[f64; 3]>,
    #[serde(default)]
    soil: SoilFile,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TerrainFile {
    name: String,
    bounds: [f64; 4],
    #[serde(default)]
    base_height: f64,
    #[serde(default)]
    soil: SoilFile,
    #[serde(default)]
    ramp: Vec<RampFile>,
    #[serde(default)]
    wave: Vec<WaveFile>,
    #[serde(default)]
    patch: Vec<PatchFile>,
}

fn build_soil(file: &Path, text: &str, key: &str, s: &SoilFile) -> Result<Soil, ConfigError> {
    let spec = SoilSpec {
        peak_friction: s.peak_friction,
        slope_slip: s.slope_slip,
        rolling_slip: s.rolling_slip,
        lateral_slip: s.lateral_slip,
        load_exponent: s.load_exponent,
        speed_coefficient: s.speed_coefficient,
        slip_sinkage: s.slip_sinkage,
    };
    Soil::from_spec(&spec, SoilReference::default())
        .map_err(|e| ConfigError::at_key(file, text, key, format!("soil `{key}`: {e}")))
}

/// Shortest wave a terrain may have, m: shorter ones are narrower than a
/// wheel's contact patch and their slopes are not ground the wheel rolls on.
const MIN_WAVELENGTH_M: f64 = 0.1;
/// Parses and validates a terrain description (`file` names it in errors).
pub fn parse_terrain(file: &Path, text: &str) -> Result<Terrain, ConfigError> {
    let raw: TerrainFile = etna_config::parse_toml(file, text)?;
    let b = raw.bounds;
    if !b.iter().all(|v| v.is_finite()) || b[1] <= b[0] || b[3] <= b[2] {
        return Err(ConfigError::at_key(
            file,
            text,
            "bounds",
            format!("`bounds` = {b:?} must be finite with x_max > x_min and y_max > y_min"),
        ));
    }
    if !raw.base_height.is_finite() {
        return Err(ConfigError::at_key(
            file,
            text,
            "base_height",
            format!("`base_height` = {} must be finite", raw.base_height),
        ));
    }
    let default_soil = build_soil(file, text, "soil", &raw.soil)?;
    let mut ramps = Vec::with_capacity(raw.ramp.len());
    for (i, r) in raw.ramp.iter().enumerate() {
        let length = r.length.unwrap_or(f64::INFINITY);
        let valid = r.slope_deg.is_finite()
            && r.slope_deg.abs() < 60.0
            && r.transition.is_finite()
            && r.transition > 0.0
            && length > 0.0
            && r.direction_deg.is_finite()
            && r.start.iter().all(|v| v.is_finite());
        if !valid {
            return Err(ConfigError::at_key(
                file,
                text,
                "ramp",
                format!("`ramp[{i}]` needs |slope_deg| < 60, transition > 0, length > 0, a finite direction and a finite start"),
            ));
        }
        let d = r.direction_deg.to_radians();
        ramps.push(Ramp {
            start: r.start,
            direction: [d.cos(), d.sin()],
            slope: r.slope_deg.to_radians(),
            length,
            transition: r.transition,
        });
    }
    let mut waves = Vec::with_capacity(raw.wave.len());
    for (i, w) in raw.wave.iter().enumerate() {
        let valid = w.amplitude.is_finite()
            && w.wavelength.is_finite()
            && w.wavelength >= MIN_WAVELENGTH_M
            && w.direction_deg.is_finite()
            && w.phase_deg.is_finite();
        if !valid {
            return Err(ConfigError::at_key(
                file,
                text,
                "wave",
                format!(
                    "`wave[{i}]` needs a finite amplitude, direction and phase and a wavelength ≥ {MIN_WAVELENGTH_M} m"
                ),
            ));
        }
        let wave = Wave::new(
            w.amplitude,
            w.wavelength,
            w.direction_deg.to_radians(),
            w.phase_deg.to_radians(),
        );
        // The same bound as a ramp's: steeper ground than 60° is a wall.
        if wave.max_gradient() >= 60f64.to_radians().tan() {
            return Err(ConfigError::at_key(
                file,
                text,
                "wave",
                format!(
                    "`wave[{i}]` is steeper than 60° (amplitude × 2π / wavelength = {:.3})",
                    wave.max_gradient()
                ),
            ));
        }
        waves.push(wave);
    }
    let mut patches = Vec::with_capacity(raw.patch.len());
    for (i, p) in raw.patch.iter().enumerate() {
        let region = match (p.rect, p.disc) {
            (Some(bounds), None) if bounds[1] > bounds[0] && bounds[3] > bounds[2] => {
                Region::Rect { bounds }
            }
            (None, Some([cx, cy, r])) if r > 0.0 => Region::Disc {
                centre: [cx, cy],
                radius: r,
            },
            _ => {
                return Err(ConfigError::at_key(
                    file,
                    text,
                    "patch",
                    format!(
                    "`patch[{i}]` ({}) needs exactly one of rect = [x_min, x_max, y_min, y_max] \
                         (non-empty) or disc = [cx, cy, r > 0]",
                    p.name
                ),
                ))
            }
        };
        patches.push(SoilPatch {
            region,
            soil: build_soil(file, text, "patch", &p.soil)?,
            name: p.name.clone(),
        });
    }
    Ok(Terrain {
        name: raw.name,
        bounds: b,
        base_height: raw.base_height,
        ramps,
        waves,
        default_soil,
        patches,
    })
}

/// The terrain `name` names: a built-in (`pel`, `etna`, `flat` on the PEL
/// soil) or a terrain file.
pub fn named_terrain(name: &str) -> Result<Terrain, ConfigError> {
    match name {
        "pel" => Ok(Terrain::pel()),
        "etna" => Ok(Terrain::etna()),
        "flat" => Ok(Terrain::flat(Terrain::pel().default_soil)),
        path => load_terrain(Path::new(path)),
    }
}

/// Loads a terrain description from a file.
pub fn load_terrain(path: &Path) -> Result<Terrain, ConfigError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(path, format!("cannot read file: {e}")))?;
    parse_terrain(path, &text)
}
