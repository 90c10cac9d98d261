//! What happened to each process and to the run as a whole.

use crate::cyclictest::MachineFloor;
use crate::iceoryx::NodeSweep;
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// How a process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitKind {
    /// Exited with this status code.
    Code(i32),
    /// Killed by this signal number.
    Signal(i32),
    /// Could not be reaped even after SIGKILL (uninterruptible sleep).
    NotReaped,
}

impl ExitKind {
    /// Exit status 0.
    pub fn is_success(self) -> bool {
        self == ExitKind::Code(0)
    }
}

fn signal_name(sig: i32) -> String {
    nix::sys::signal::Signal::try_from(sig)
        .map_or_else(|_| format!("signal {sig}"), |s| s.as_str().to_string())
}

impl fmt::Display for ExitKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ExitKind::Code(c) => write!(f, "exit code {c}"),
            ExitKind::Signal(s) => write!(f, "killed by {}", signal_name(*s)),
            ExitKind::NotReaped => write!(f, "not reaped after SIGKILL"),
        }
    }
}

/// Who ended a process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitCause {
    /// It exited by itself while the graph ran (the HAL at the end of its
    /// duration, a tool that finished, or a crash).
    OnItsOwn,
    /// etna-deploy stopped it with SIGTERM.
    Terminated,
    /// It ignored SIGTERM for its `stop_timeout_s`; etna-deploy sent SIGKILL.
    KilledAfterTimeout,
}

/// One run of one process (a restarted process has one report per run).
#[derive(Debug, Clone, PartialEq)]
pub struct ExitReport {
    /// Process name from the graph.
    pub name: String,
    /// Its pid.
    pub pid: i32,
    /// 0 for the first start, n for the n-th restart.
    pub run: u32,
    /// Exit code or signal.
    pub exit: ExitKind,
    /// Time from start to exit.
    pub runtime: Duration,
    /// Who ended it.
    pub cause: ExitCause,
    /// It ended on its own when it should not have (crash or early exit).
    pub unexpected: bool,
}

impl fmt::Display for ExitReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let how = match (self.cause, self.unexpected) {
            (ExitCause::OnItsOwn, true) => "died unexpectedly",
            (ExitCause::OnItsOwn, false) => "exited on its own",
            (ExitCause::Terminated, _) => "stopped with SIGTERM",
            (ExitCause::KilledAfterTimeout, _) => "SIGKILL after stop timeout",
        };
        let run = if self.run > 0 {
            format!(" (restart {})", self.run)
        } else {
            String::new()
        };
        write!(
            f,
            "{:<24} pid {:>7}  {:<22} runtime {:>8.3} s  {how}{run}",
            self.name,
            self.pid,
            self.exit.to_string(),
            self.runtime.as_secs_f64()
        )
    }
}

/// One start of one process.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StartRecord {
    /// Process name from the graph.
    pub name: String,
    /// Its pid.
    pub pid: i32,
    /// 0 for the first start, n for the n-th restart.
    pub run: u32,
}

/// Why the run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum EndReason {
    /// The HAL exited 0 after its duration (or, in a graph without a HAL,
    /// `duration_s` elapsed).
    Completed,
    /// A stop signal (SIGINT, SIGTERM, SIGHUP) arrived.
    Interrupted {
        /// The signal number.
        signal: i32,
    },
    /// A process died (or exited early) and was not restarted.
    ProcessFailed {
        /// Process name.
        name: String,
        /// How it ended.
        exit: ExitKind,
        /// Its log file.
        log: PathBuf,
    },
    /// A readiness service did not appear in time.
    NotReady {
        /// Process name.
        name: String,
        /// The awaited iceoryx2 service.
        service: String,
        /// The readiness timeout.
        timeout: Duration,
        /// Its log file.
        log: PathBuf,
    },
    /// A process could not be started at all.
    SpawnFailed {
        /// Process name.
        name: String,
        /// The OS error.
        error: String,
    },
    /// The run exceeded the graph's wall-time bound.
    WallTimeout {
        /// The bound.
        after: Duration,
    },
    /// The output directory or another precondition failed.
    Setup(String),
}

impl fmt::Display for EndReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EndReason::Completed => write!(f, "completed"),
            EndReason::Interrupted { signal } => {
                write!(f, "interrupted by {}", signal_name(*signal))
            }
            EndReason::ProcessFailed { name, exit, log } => write!(
                f,
                "process `{name}` ended unexpectedly ({exit}); see {}",
                log.display()
            ),
            EndReason::NotReady {
                name,
                service,
                timeout,
                log,
            } => write!(
                f,
                "process `{name}` not ready: service `{service}` did not appear within {:.1} s; see {}",
                timeout.as_secs_f64(),
                log.display()
            ),
            EndReason::SpawnFailed { name, error } => {
                write!(f, "process `{name}` could not be started: {error}")
            }
            EndReason::WallTimeout { after } => write!(
                f,
                "the run did not end within its wall-time bound of {:.1} s",
                after.as_secs_f64()
            ),
            EndReason::Setup(reason) => write!(f, "setup failed: {reason}"),
        }
    }
}

/// iceoryx2 state around the run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct IpcReport {
    /// Dead nodes (of earlier runs) cleaned before the start.
    pub before: NodeSweep,
    /// Sweep after the stop; `alive_of_interest` lists nodes of the graph's
    /// processes that still exist (should be none).
    pub after: NodeSweep,
    /// Services under `etna/` that still exist after the stop, once the
    /// graph's nodes are gone and etna-deploy dropped its own ports
    /// ([`super::Hooks::on_graph_stopped`]): another graph on the machine owns them.
    pub remaining_services: Vec<String>,
    /// Errors from iceoryx2 while sweeping.
    pub errors: Vec<String>,
}

impl IpcReport {
    /// No node of the graph's processes is left, alive or as stale resources.
    pub fn graph_clean(&self) -> bool {
        self.after.alive_of_interest.is_empty()
            && self.after.failed.is_empty()
            && self.errors.is_empty()
    }
}

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Why it ended.
    pub end: EndReason,
    /// Every start of every process, in the order they happened.
    pub started: Vec<StartRecord>,
    /// Every exit of every process, in the order they happened.
    pub statuses: Vec<ExitReport>,
    /// The machine floor measured beside the graph.
    pub cyclictest: MachineFloor,
    /// iceoryx2 cleanup before and verification after the run.
    pub ipc: IpcReport,
    /// Wall time from the HAL start (or the last start) to the stop request.
    pub run_time: Duration,
    /// What happened to the graph while it ran (deaths, restarts), in order.
    pub incidents: Vec<Incident>,
}

/// One event of the failure policy while the graph ran.
#[derive(Debug, Clone, PartialEq)]
pub struct Incident {
    /// Wall time since the HAL started.
    pub at: Duration,
    /// The process concerned.
    pub name: String,
    /// What happened.
    pub what: Transition,
}

/// A change of a process' state that the failure policy made or saw.
#[derive(Debug, Clone, PartialEq)]
pub enum Transition {
    /// It died on its own; `restart_in`: when it will be restarted, or
    /// `None` when the graph stops for it.
    Died {
        /// Its pid.
        pid: i32,
        /// How it ended.
        exit: ExitKind,
        /// The backoff before its restart (`None`: no restart).
        restart_in: Option<Duration>,
    },
    /// It was started again after a death.
    Restarted {
        /// The new pid.
        pid: i32,
        /// The restart number (1 = first).
        run: u32,
    },
}

impl fmt::Display for Incident {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let at = self.at.as_secs_f64();
        match &self.what {
            Transition::Died {
                pid,
                exit,
                restart_in: Some(wait),
            } => write!(
                f,
                "{at:.2} s: {} (pid {pid}) died ({exit}); restart in {:.2} s",
                self.name,
                wait.as_secs_f64()
            ),
            Transition::Died {
                pid,
                exit,
                restart_in: None,
            } => write!(
                f,
                "{at:.2} s: {} (pid {pid}) died ({exit}); no restart: the graph stops",
                self.name
            ),
            Transition::Restarted { pid, run } => {
                write!(
                    f,
                    "{at:.2} s: {} restarted (pid {pid}, restart {run})",
                    self.name
                )
            }
        }
    }
}

impl RunOutcome {
    /// The graph ran to its end.
    pub fn success(&self) -> bool {
        self.end == EndReason::Completed
    }

    /// Process exit code for etna-deploy: 0 completed, 128 + signal when
    /// interrupted, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match &self.end {
            EndReason::Completed => 0,
            EndReason::Interrupted { signal } => 128 + signal,
            _ => 1,
        }
    }
}

impl fmt::Display for RunOutcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "run {}", self.end)?;
        for s in &self.statuses {
            writeln!(f, "  {s}")?;
        }
        for i in &self.incidents {
            writeln!(f, "incident: {i}")?;
        }
        let after = &self.ipc.after;
        if self.ipc.graph_clean() {
            writeln!(
                f,
                "iceoryx2: no resources of the graph's nodes remain ({} dead nodes cleaned after the stop)",
                after.removed.len()
            )?;
        } else {
            for n in &after.alive_of_interest {
                writeln!(f, "iceoryx2: node of the graph still alive: {n}")?;
            }
            for (n, e) in &after.failed {
                writeln!(f, "iceoryx2: stale node could not be cleaned: {n}: {e}")?;
            }
            for e in &self.ipc.errors {
                writeln!(f, "iceoryx2: {e}")?;
            }
        }
        if !self.ipc.remaining_services.is_empty() {
            writeln!(
                f,
                "iceoryx2: services still present after the stop, not held by the graph's processes: {}",
                self.ipc.remaining_services.join(", ")
            )?;
        }
        write!(f, "{}", self.cyclictest.summary_line())
    }
}
