//! `[dnn_inference]` of the scenario.

use etna_scenario::Scenario;
use serde::Deserialize;
use std::path::PathBuf;
use std::time::Duration;

/// `[dnn_inference]`: which weights to serve and how often to look for new ones.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DnnInferenceConfig {
    /// The safetensors weights file (relative to the scenario file).
    pub weights: PathBuf,
    /// How often the file's modification time is polled, s; a change is
    /// loaded once the file stayed unchanged for one interval (so that a file
    /// still being written is not read).
    #[serde(default = "default_poll")]
    pub poll_interval_s: f64,
}

fn default_poll() -> f64 {
    0.5
}

/// The section as written; absent keys stay `None` so that a missing
/// `weights` is refused at the section, not defaulted.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Section {
    weights: Option<PathBuf>,
    #[serde(default = "default_poll")]
    poll_interval_s: f64,
}

impl DnnInferenceConfig {
    /// The section `[dnn_inference]` of `scenario`, the weights path resolved
    /// against the scenario file.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, String> {
        let section = scenario.section("dnn_inference");
        let raw: Section = section.parse().map_err(|e| e.to_string())?;
        let Some(weights) = raw.weights else {
            return Err(section
                .error_at(
                    "weights",
                    "`[dnn_inference] weights = \"FILE\"` is required (the safetensors file to serve)",
                )
                .to_string());
        };
        if !(raw.poll_interval_s.is_finite() && raw.poll_interval_s > 0.0) {
            return Err(section
                .error_at("poll_interval_s", "`poll_interval_s` must be > 0")
                .to_string());
        }
        Ok(Self {
            weights: section.resolve(&weights),
            poll_interval_s: raw.poll_interval_s,
        })
    }

    /// [`DnnInferenceConfig::poll_interval_s`] as a duration.
    pub fn poll_interval(&self) -> Duration {
        Duration::from_secs_f64(self.poll_interval_s)
    }
}
