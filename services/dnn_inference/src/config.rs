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
    /// still being written is not read). Within [0.001, 3600] s
    /// ([`Self::from_scenario`] refuses others, see `MAX_POLL_INTERVAL_S`).
    #[serde(default = "default_poll")]
    pub poll_interval_s: f64,
}

/// `poll_interval_s` when not given.
const DEFAULT_POLL_INTERVAL: Duration = Duration::from_millis(500);

fn default_poll() -> f64 {
    DEFAULT_POLL_INTERVAL.as_secs_f64()
}

/// Shortest `poll_interval_s`, s: the loader thread reads the file's
/// metadata every interval, and more often than once a millisecond it would
/// all but spin on a core that the OBC's control loops share (an interval
/// that rounds to 0 ns would not wait at all).
const MIN_POLL_INTERVAL_S: f64 = 1e-3;

/// Longest `poll_interval_s`, s: a new file is served up to two intervals
/// after it is written, and beyond an hour that is no hot reload within a
/// run (`dnn_inference --send-reload` loads it at once instead). The bound
/// also keeps the interval a [`Duration`] (1e300 s is none).
const MAX_POLL_INTERVAL_S: f64 = 3600.0;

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
        let poll = raw.poll_interval_s;
        if !(MIN_POLL_INTERVAL_S..=MAX_POLL_INTERVAL_S).contains(&poll) {
            return Err(section
                .error_at(
                    "poll_interval_s",
                    format!(
                        "[dnn_inference] `poll_interval_s`: must be within \
                         [{MIN_POLL_INTERVAL_S}, {MAX_POLL_INTERVAL_S}] s, got {poll}"
                    ),
                )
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

    /// [`DnnInferenceConfig::poll_interval_s`] as a duration. A config built
    /// in code rather than by [`Self::from_scenario`] may hold any value:
    /// it is clamped to the bounds the scenario check enforces (NaN: the
    /// default), so that this never panics.
    pub fn poll_interval(&self) -> Duration {
        let s = self
            .poll_interval_s
            .clamp(MIN_POLL_INTERVAL_S, MAX_POLL_INTERVAL_S);
        Duration::try_from_secs_f64(s).unwrap_or(DEFAULT_POLL_INTERVAL)
    }
}
