//! The graph file as written (TOML), before validation. Every field that a
//! semantic check may refuse keeps its source span so the error can name the
//! line.

use serde::Deserialize;
use toml::Spanned;

/// The whole graph file: one `[graph]` table, the `[[host]]` entries (none:
/// one computer runs everything) and the `[[process]]` entries.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GraphFile {
    pub graph: GraphSection,
    #[serde(default, rename = "host")]
    pub hosts: Vec<HostEntry>,
    #[serde(default, rename = "process")]
    pub processes: Vec<ProcessEntry>,
}

/// `[graph]`: what runs for how long on which clock.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GraphSection {
    pub name: Spanned<String>,
    pub clock: ClockName,
    pub duration_s: Spanned<f64>,
    pub out_dir: Option<String>,
    /// Wall-time bound of the whole run; see [`crate::graph::Graph::wall_timeout`].
    pub wall_timeout_s: Option<Spanned<f64>>,
    pub scenario: Option<String>,
}

/// The clock every process of the graph runs on (architecture brief, "Two clocks").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockName {
    /// HAL ticks at 1 kHz on CLOCK_MONOTONIC; OBC services on wall time.
    Realtime,
    /// Every process on simulated time; the HAL advances when all outputs arrived.
    Lockstep,
}

impl ClockName {
    /// The value passed to a process as `--clock VALUE`.
    pub fn as_str(self) -> &'static str {
        match self {
            ClockName::Realtime => "realtime",
            ClockName::Lockstep => "lockstep",
        }
    }
}

impl std::str::FromStr for ClockName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "realtime" => Ok(ClockName::Realtime),
            "lockstep" => Ok(ClockName::Lockstep),
            other => Err(format!(
                "unknown clock `{other}` (expected `realtime` or `lockstep`)"
            )),
        }
    }
}

/// Which computer of the LRU a process belongs to; `hal` marks the process
/// whose normal exit ends the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Real-time computer (1 kHz loops).
    Rtc,
    /// On-board computer (best effort).
    Obc,
    /// The hardware (simulated or adapter); exactly the process that ends the run.
    Hal,
    /// Tools beside the control graph (recorder, monitors).
    Tool,
}

impl Side {
    /// Lower-case name as written in the graph file.
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Rtc => "rtc",
            Side::Obc => "obc",
            Side::Hal => "hal",
            Side::Tool => "tool",
        }
    }
}

/// One `[[host]]`: a computer of the robot (the LRU's RTC and OBC are two).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct HostEntry {
    pub name: Spanned<String>,
    /// Where this host's link listens for the other hosts' links, as a
    /// zenoh endpoint: `tcp/10.23.0.1:7447`.
    pub link_endpoint: Spanned<String>,
    /// Services published on this host that its link forwards to the
    /// other hosts (as bytes, unchanged).
    #[serde(default)]
    pub exports: Vec<Spanned<String>>,
}

/// `restart = "never" | "on-failure"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub(crate) enum RestartName {
    Never,
    OnFailure,
}

/// One `[[process]]` entry.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ProcessEntry {
    pub name: Spanned<String>,
    pub binary: Spanned<String>,
    #[serde(default)]
    pub args: Vec<String>,
    pub side: Spanned<Side>,
    /// The `[[host]]` (computer) it runs on; required once the graph has hosts.
    pub host: Option<Spanned<String>>,
    pub cpu: Option<Spanned<i64>>,
    pub priority: Option<Spanned<i64>>,
    #[serde(default)]
    pub depends_on: Vec<Spanned<String>>,
    pub readiness: Option<ReadinessEntry>,
    pub restart: Option<Spanned<RestartName>>,
    pub max_restarts: Option<Spanned<i64>>,
    pub restart_backoff_s: Option<Spanned<f64>>,
    pub stop_timeout_s: Option<Spanned<f64>>,
    /// The nodes this process hosts (several RTC loops in one process).
    pub hosts: Option<Spanned<Vec<String>>>,
    /// Inputs (service names) the process runs without when nothing in the
    /// graph produces them.
    #[serde(default)]
    pub optional_inputs: Vec<Spanned<String>>,
    /// Services a binary etna does not know reads (a hardware adapter).
    pub inputs: Option<Vec<Spanned<String>>>,
    /// Services a binary etna does not know publishes.
    pub outputs: Option<Vec<Spanned<String>>>,
    /// Start it with the graph's scenario (default: every side but tools).
    pub takes_scenario: Option<Spanned<bool>>,
}

/// `readiness = { service = "etna/…", timeout_s = 5.0 }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ReadinessEntry {
    pub service: Spanned<String>,
    pub timeout_s: Option<Spanned<f64>>,
}
