//! `[dnn_inference]` of the scenario.

use etna_scenario::Scenario;
use serde::Deserialize;
use std::path::PathBuf;
use std::time::Duration;

/// `[dnn_inference]`: which weights to serve and how often to look for new ones.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DnnInferenceConfig {
    /// The safetensors weights file (resolved; see [`Self::from_scenario`]).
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
/// `weights` falls back to lbmpc's, not to a default.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Section {
    weights: Option<PathBuf>,
    #[serde(default = "default_poll")]
    poll_interval_s: f64,
}

/// An absent section: the defaults of a present one.
impl Default for Section {
    fn default() -> Self {
        Self {
            weights: None,
            poll_interval_s: default_poll(),
        }
    }
}

/// `[controller.lbmpc] weights`, the file the in-process runner loads (the
/// rest of `[controller]` is lbmpc's to check).
#[derive(Debug, Default, Deserialize)]
struct ControllerWeights {
    #[serde(default)]
    lbmpc: LbmpcWeights,
}

#[derive(Debug, Default, Deserialize)]
struct LbmpcWeights {
    weights: Option<PathBuf>,
}

impl DnnInferenceConfig {
    /// The section `[dnn_inference]` of `scenario`. The weights are, first
    /// found: the file of `ETNA_LBMPC_WEIGHTS`
    /// ([`etna_learning::WEIGHTS_OVERRIDE_ENV`]), `[dnn_inference] weights`,
    /// `[controller.lbmpc] weights` (the file the in-process runner loads, so
    /// that a scenario names it once); scenario paths are relative to the
    /// scenario file.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, String> {
        let section = scenario.section("dnn_inference");
        let raw: Section = section.parse().map_err(|e| e.to_string())?;
        if !(raw.poll_interval_s.is_finite() && raw.poll_interval_s > 0.0) {
            return Err(section
                .error_at("poll_interval_s", "`poll_interval_s` must be > 0")
                .to_string());
        }
        let controller = scenario.section("controller");
        let weights = match (etna_learning::weights_override(), raw.weights) {
            (Some(w), _) => w,
            (None, Some(w)) => section.resolve(&w),
            (None, None) => {
                let c: ControllerWeights = controller.parse().map_err(|e| e.to_string())?;
                match c.lbmpc.weights {
                    Some(w) => controller.resolve(&w),
                    None => {
                        return Err(section
                            .error_at(
                                "weights",
                                format!(
                                    "no weights to serve: set `[dnn_inference] weights = \"FILE\"` \
                                     or `[controller.lbmpc] weights = \"FILE\"` (safetensors), \
                                     or {}=FILE",
                                    etna_learning::WEIGHTS_OVERRIDE_ENV
                                ),
                            )
                            .to_string())
                    }
                }
            }
        };
        Ok(Self {
            weights,
            poll_interval_s: raw.poll_interval_s,
        })
    }

    /// [`DnnInferenceConfig::poll_interval_s`] as a duration.
    pub fn poll_interval(&self) -> Duration {
        Duration::from_secs_f64(self.poll_interval_s)
    }
}
