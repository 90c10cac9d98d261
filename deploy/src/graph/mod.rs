//! The process graph: which processes run, how they are started, in which
//! order, and when each counts as ready. Loaded from a TOML graph file and
//! fully validated before anything starts (including its data flow, see
//! `wiring`); every refusal names the file, the line and the reason.

mod failure_policy;
mod hosts;
mod producers;
mod schema;
mod topology;
mod validate;
mod watchdogs;
mod wiring;

pub use hosts::HostSpec;
pub use producers::{command_producers_env, command_producers_of};
pub use schema::{ClockName, Side};

use etna_config::ConfigError;
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A validated process graph. `processes` is in start order (dependencies first).
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    /// The graph file it was loaded from.
    pub source: PathBuf,
    /// `[graph] name`.
    pub name: String,
    /// `[graph] clock`, or the clock the graph was loaded on
    /// ([`load_on_clock`]: a CLI `--clock` overrides it).
    pub clock: ClockName,
    /// `[graph] duration_s`: how long the HAL runs (simulated seconds in
    /// lockstep); at most [`MAX_SECONDS`].
    pub duration_s: f64,
    /// `[graph] out_dir`, default `out/<name>`; logs go to `<out_dir>/logs/`.
    pub out_dir: PathBuf,
    /// `[graph] wall_timeout_s`, if given.
    pub wall_timeout_s: Option<f64>,
    /// `[graph] scenario`: the scenario file every process is configured from
    /// (relative to the graph file); processes use the built-in default otherwise.
    pub scenario: Option<PathBuf>,
    /// `[[host]]`: the computers it runs on (empty: one computer runs everything).
    pub hosts: Vec<HostSpec>,
    /// Every `[[process]]`, in start order.
    pub processes: Vec<ProcessSpec>,
}

/// One process of the graph, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessSpec {
    /// Unique name; also the log file name `<out_dir>/logs/<name>.log`.
    pub name: String,
    /// Resolved executable path.
    pub binary: PathBuf,
    /// Arguments as written (placeholders not yet substituted, see
    /// [`crate::supervisor::command_line`]).
    pub args: Vec<String>,
    /// RTC, OBC, HAL or tool.
    pub side: Side,
    /// CPU the child pins itself to (`--cpu N`).
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority the child requests (`--priority P`), 1–99.
    pub priority: Option<u8>,
    /// Names of the processes that must be ready before this one starts.
    pub depends_on: Vec<String>,
    /// When the process counts as ready; `None`: as soon as it is started.
    pub readiness: Option<Readiness>,
    /// What to do when it dies unexpectedly.
    pub restart: RestartPolicy,
    /// Time between SIGTERM and SIGKILL when stopping.
    pub stop_timeout: Duration,
    /// `hosts`: the nodes this process runs (`rtc_loops` runs several RTC
    /// loops); `None`: the process is one node of its own name.
    pub hosts: Option<Vec<String>>,
    /// `host`: the `[[host]]` (computer) it runs on; `None` in a graph
    /// without hosts.
    pub host: Option<String>,
    /// It is started with the graph's `--scenario` (and `--trajectory`):
    /// every process but tools, and a tool whose entry sets
    /// `takes_scenario = true` (the EtherCAT emulator's simulator).
    pub takes_scenario: bool,
}

impl ProcessSpec {
    /// The nodes this process runs: each takes part in the lockstep
    /// handshake and publishes `etna/diag/<node>`.
    pub fn nodes(&self) -> Vec<&str> {
        match &self.hosts {
            Some(h) => h.iter().map(String::as_str).collect(),
            None => vec![self.name.as_str()],
        }
    }
}

/// Readiness probe: the process is ready once `service` exists in iceoryx2.
#[derive(Debug, Clone, PartialEq)]
pub struct Readiness {
    /// An iceoryx2 service name, e.g. `etna/diag/recorder`.
    pub service: String,
    /// How long to wait for it before the start is abandoned.
    pub timeout: Duration,
}

/// What the supervisor does when a process dies: `restart = "never" |
/// "on-failure"` with `max_restarts` and `restart_backoff_s`
/// ([`failure_policy`] has the defaults per side and what is refused).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RestartPolicy {
    /// An unexpected exit stops the graph.
    Never,
    /// A non-zero exit or a death by signal restarts the process, at most
    /// `max_restarts` times; after that the graph stops.
    OnFailure {
        /// Restarts allowed over the whole run.
        max_restarts: u32,
        /// Wait before the first restart; it doubles with every further
        /// restart, up to [`MAX_RESTART_BACKOFF`].
        backoff: Duration,
    },
}

impl RestartPolicy {
    /// The wait before restart number `restart` (1 = the first).
    pub fn backoff_before(&self, restart: u32) -> Duration {
        match self {
            RestartPolicy::Never => Duration::ZERO,
            RestartPolicy::OnFailure { backoff, .. } => backoff
                .saturating_mul(1 << restart.saturating_sub(1).min(16))
                .min(MAX_RESTART_BACKOFF.max(*backoff)),
        }
    }
}

/// Restarts allowed by `restart = "on-failure"` when `max_restarts` is omitted.
pub const DEFAULT_MAX_RESTARTS: u32 = 5;
/// `restart_backoff_s` when omitted.
pub const DEFAULT_RESTART_BACKOFF: Duration = Duration::from_millis(500);
/// The longest wait between restarts.
pub const MAX_RESTART_BACKOFF: Duration = Duration::from_secs(8);
/// `stop_timeout_s` when omitted.
pub const DEFAULT_STOP_TIMEOUT_S: f64 = 2.0;
/// The longest duration or timeout a graph file (or `--duration`) may give,
/// s: a year, far beyond any run, and small enough that every conversion to
/// a `Duration` or an `Instant` deadline (and lockstep's 20 × duration wall
/// bound) stays exact instead of panicking after the graph was started.
pub const MAX_SECONDS: f64 = etna_runtime::cli::MAX_SECONDS;
/// `readiness.timeout_s` when omitted.
pub const DEFAULT_READINESS_TIMEOUT_S: f64 = 10.0;

impl Graph {
    /// The process with side `hal`, whose exit with status 0 ends the run.
    pub fn hal(&self) -> Option<&ProcessSpec> {
        self.processes.iter().find(|p| p.side == Side::Hal)
    }

    /// Wall-time bound of a whole run once every process is started:
    /// `wall_timeout_s` if given, else `duration_s + 30 s` on the realtime
    /// clock and `20 · duration_s + 30 s` in lockstep (simulated time may run
    /// slower than wall time on a loaded machine).
    pub fn wall_timeout(&self) -> Duration {
        let s = self.wall_timeout_s.unwrap_or(match self.clock {
            ClockName::Realtime => self.duration_s + 30.0,
            ClockName::Lockstep => 20.0 * self.duration_s + 30.0,
        });
        // A loaded graph's seconds are bounded (`MAX_SECONDS`); one whose
        // fields were set in code may not be: no bound rather than a panic.
        Duration::try_from_secs_f64(s).unwrap_or(Duration::MAX)
    }

    /// The process called `name`.
    pub fn process(&self, name: &str) -> Option<&ProcessSpec> {
        self.processes.iter().find(|p| p.name == name)
    }

    /// The part of the graph that runs on host `name`: its processes, in
    /// the same start order. A dependency on a process of another host is
    /// dropped: that host's `etna-deploy` starts it, and what it publishes
    /// arrives through the link. Refused for a host the graph does not
    /// declare.
    pub fn part_on(&self, name: &str) -> Result<Graph, String> {
        if !self.hosts.iter().any(|h| h.name == name) {
            let declared: Vec<&str> = self.hosts.iter().map(|h| h.name.as_str()).collect();
            return Err(if declared.is_empty() {
                format!(
                    "--host {name}: graph `{}` declares no [[host]]; it runs on one computer",
                    self.name
                )
            } else {
                format!(
                    "--host {name}: graph `{}` has no host `{name}` (its hosts: {})",
                    self.name,
                    declared.join(", ")
                )
            });
        }
        let here: Vec<ProcessSpec> = self
            .processes
            .iter()
            .filter(|p| p.host.as_deref() == Some(name))
            .cloned()
            .collect();
        let local: Vec<String> = here.iter().map(|p| p.name.clone()).collect();
        let processes = here
            .into_iter()
            .map(|mut p| {
                p.depends_on.retain(|d| local.contains(d));
                p
            })
            .collect();
        Ok(Graph {
            processes,
            ..self.clone()
        })
    }
}

/// Machine facts the validation depends on.
#[derive(Debug, Clone)]
pub struct LoadOptions {
    /// Where bare binary names are looked up (next to `etna-deploy`).
    pub bin_dir: PathBuf,
    /// Number of CPUs; `cpu` must be below it.
    pub cpu_count: usize,
}

impl LoadOptions {
    /// Binaries next to the running executable, CPUs available to this process.
    pub fn for_this_machine() -> std::io::Result<Self> {
        let exe = std::env::current_exe()?;
        let bin_dir = exe
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let cpu_count = std::thread::available_parallelism()?.get();
        Ok(Self { bin_dir, cpu_count })
    }
}

/// Every problem found in a graph file (all of them, not just the first).
#[derive(Debug, Clone, PartialEq)]
pub struct GraphError {
    /// One entry per problem, each with file, line and reason.
    pub errors: Vec<ConfigError>,
}

impl fmt::Display for GraphError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for GraphError {}

impl From<ConfigError> for GraphError {
    fn from(e: ConfigError) -> Self {
        Self { errors: vec![e] }
    }
}

/// Reads, parses and validates the graph file at `path`.
pub fn load(path: &Path, options: &LoadOptions) -> Result<Graph, GraphError> {
    load_on_clock(path, options, None)
}

/// [`load`], with `clock` (a command line's `--clock`) in place of the
/// file's `[graph] clock` when given. The restart policies depend on the
/// clock (defaults and refusals, see `failure_policy`), so the graph is
/// validated and defaulted as if the file said that clock: overriding
/// `Graph::clock` after loading would keep restarts a lockstep run cannot
/// have, or drop the realtime defaults.
pub fn load_on_clock(
    path: &Path,
    options: &LoadOptions,
    clock: Option<ClockName>,
) -> Result<Graph, GraphError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(path, format!("cannot read graph file: {e}")))?;
    parse_on_clock(path, &text, options, clock)
}

/// Parses and validates graph `text` (named `path` in errors; relative
/// binary paths are resolved against `path`'s directory).
pub fn parse(path: &Path, text: &str, options: &LoadOptions) -> Result<Graph, GraphError> {
    parse_on_clock(path, text, options, None)
}

/// [`parse`] on `clock` instead of the file's clock when given (see
/// [`load_on_clock`]).
pub fn parse_on_clock(
    path: &Path,
    text: &str,
    options: &LoadOptions,
    clock: Option<ClockName>,
) -> Result<Graph, GraphError> {
    let file: schema::GraphFile = etna_config::parse_toml(path, text)?;
    validate::validate(path, text, file, options, clock)
}
