//! The supervisor: cleans stale iceoryx2 resources, starts the graph in
//! dependency order (each process once its dependencies are ready), watches
//! it, restarts or stops on failures, stops it in reverse order at the end
//! (SIGTERM, `stop_timeout_s`, SIGKILL) and reports every exit.

mod child;
mod command_line;
mod report;
mod stop_signal;

pub use command_line::command_line;
pub use report::{
    EndReason, ExitCause, ExitKind, ExitReport, Incident, IpcReport, RunOutcome, StartRecord,
    Transition,
};
pub use stop_signal::StopSignal;

use crate::cyclictest::{self, CyclictestRun, CyclictestSettings, MachineFloor};
use crate::graph::{ClockName, Graph, RestartPolicy, Side};
use crate::iceoryx;
use crate::progress::{Progress, ProgressMode};
use child::{Launch, StopResult, Supervised};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Environment variable telling a process which start it is: `0`, then
/// `n` for its n-th restart.
pub const RESTART_ENV: &str = "ETNA_RESTART";

/// Callbacks into the caller while the graph runs.
pub trait Hooks {
    /// Called about every 200 ms with the wall time since the HAL started;
    /// the returned text (e.g. a diagnostics summary) is appended to the
    /// progress line.
    fn on_progress(&mut self, elapsed: Duration) -> Option<String> {
        let _ = elapsed;
        None
    }

    /// Called at every death and restart while the graph runs (publish it
    /// on diagnostics, so that the recording has it too).
    fn on_transition(&mut self, incident: &Incident) {
        let _ = incident;
    }

    /// Called once every process has stopped, before the iceoryx2 check of
    /// what remains: drop every iceoryx2 port the caller holds here (e.g.
    /// diagnostics subscriptions), or the check reports its services as left over.
    fn on_graph_stopped(&mut self) {}
}

/// Hooks that add nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoHooks;
impl Hooks for NoHooks {}

/// Whether and how cyclictest runs beside the graph.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CyclictestMode {
    /// Not run.
    Off,
    /// Run if on `PATH`.
    IfInstalled {
        /// SCHED_FIFO priority; `None`: the highest priority of the graph's
        /// RTC processes, or 80.
        priority: Option<u8>,
        /// Histogram limit in µs (`-h`).
        histogram_max_us: u32,
    },
}

/// Why cyclictest does not run beside a graph on `clock`, if it does not:
/// switched off, or a lockstep graph (simulated time has no wake-up latency
/// to hold against the machine floor, and cyclictest would only compete for
/// the CPU).
pub fn cyclictest_not_run(clock: ClockName, mode: CyclictestMode) -> Option<MachineFloor> {
    match (mode, clock) {
        (CyclictestMode::Off, _) => Some(MachineFloor::Skipped),
        (_, ClockName::Lockstep) => Some(MachineFloor::NotApplicable(cyclictest::LOCKSTEP_REASON)),
        (CyclictestMode::IfInstalled { .. }, ClockName::Realtime) => None,
    }
}

/// Run-time options (graph overrides are applied to the [`Graph`] itself).
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Forwarded as `--trajectory FILE` to every process but tools.
    pub trajectory: Option<PathBuf>,
    /// Stop request (signal handlers or the caller).
    pub stop: StopSignal,
    /// cyclictest beside the graph.
    pub cyclictest: CyclictestMode,
    /// Progress display.
    pub progress: ProgressMode,
    /// Supervision poll interval.
    pub poll_interval: Duration,
    /// The value of [`etna_runtime::ipc::PRODUCERS_ENV`] for every child
    /// (who produces each command service in this graph); `None` leaves
    /// the children on the contract's producers.
    pub command_producers: Option<String>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            trajectory: None,
            stop: StopSignal::new(),
            cyclictest: CyclictestMode::IfInstalled {
                priority: None,
                histogram_max_us: 1000,
            },
            progress: ProgressMode::Auto,
            poll_interval: Duration::from_millis(20),
            command_producers: None,
        }
    }
}

/// Runs `graph` to its end and reports. Never leaves a child running: every
/// path out of this function stops all started processes.
pub fn run(graph: &Graph, options: &RunOptions, hooks: &mut dyn Hooks) -> RunOutcome {
    let mut supervisor = Supervisor::new(graph, options);
    supervisor.run(hooks)
}

/// The log file of process `name`.
pub fn log_path(graph: &Graph, name: &str) -> PathBuf {
    graph.out_dir.join("logs").join(format!("{name}.log"))
}

/// Slot of one process: its current run, if any.
struct Slot {
    current: Option<Supervised>,
    runs: u32,
    /// It died and is restarted at this time (the backoff of its policy).
    restart_at: Option<Instant>,
}

struct Supervisor<'a> {
    graph: &'a Graph,
    options: &'a RunOptions,
    slots: Vec<Slot>,
    statuses: Vec<ExitReport>,
    started: Vec<StartRecord>,
    pids: Vec<i32>,
    progress: Progress,
    /// When the HAL started (incident times count from it).
    hal_started: Option<Instant>,
    incidents: Vec<Incident>,
}

impl<'a> Supervisor<'a> {
    fn new(graph: &'a Graph, options: &'a RunOptions) -> Self {
        Self {
            graph,
            options,
            slots: graph
                .processes
                .iter()
                .map(|_| Slot {
                    current: None,
                    runs: 0,
                    restart_at: None,
                })
                .collect(),
            statuses: Vec::new(),
            started: Vec::new(),
            pids: Vec::new(),
            progress: Progress::new(options.progress, graph.duration_s),
            hal_started: None,
            incidents: Vec::new(),
        }
    }

    fn say(&self, message: &str) {
        self.progress.println(&format!("[etna-deploy] {message}"));
    }

    fn run(&mut self, hooks: &mut dyn Hooks) -> RunOutcome {
        let mut ipc = IpcReport::default();
        match iceoryx::remove_dead_nodes(|_| false) {
            Ok(sweep) => {
                if !sweep.removed.is_empty() {
                    self.say(&format!(
                        "iceoryx2: removed stale resources of {} dead nodes",
                        sweep.removed.len()
                    ));
                }
                for (n, e) in &sweep.failed {
                    self.say(&format!("iceoryx2: cannot clean dead node {n}: {e}"));
                }
                ipc.before = sweep;
            }
            Err(e) => {
                self.say(&format!("iceoryx2: {e}"));
                ipc.errors.push(e);
            }
        }
        if let Some(refused) = crate::running_graph::refusal(&ipc) {
            return refused;
        }

        let logs = self.graph.out_dir.join("logs");
        let mut started_at = Instant::now();
        let mut cyclictest_run = None;
        let mut cyclictest_floor = MachineFloor::Skipped;
        let end = match std::fs::create_dir_all(&logs) {
            Err(e) => EndReason::Setup(format!("cannot create {}: {e}", logs.display())),
            Ok(()) => match self.start_all() {
                Some(end) => end,
                None => {
                    started_at = self
                        .graph
                        .processes
                        .iter()
                        .position(|p| p.side == Side::Hal)
                        .and_then(|i| self.slots[i].current.as_ref())
                        .map_or_else(Instant::now, |s| s.started);
                    self.hal_started = Some(started_at);
                    match self.start_cyclictest() {
                        Ok(run) => cyclictest_run = run,
                        Err(floor) => cyclictest_floor = floor,
                    }
                    self.watch(hooks, started_at)
                }
            },
        };
        let run_time = started_at.elapsed();
        self.progress.finish();
        if end != EndReason::Completed {
            self.say(&format!("stopping the graph: {end}"));
        }
        self.stop_all();

        if let Some(run) = cyclictest_run {
            cyclictest_floor = run.finish(Duration::from_secs(2));
        }
        hooks.on_graph_stopped();
        if cyclictest_floor == MachineFloor::NotInstalled {
            println!("{}", cyclictest::NOT_INSTALLED_LINE);
        }

        let pids = self.pids.clone();
        match iceoryx::remove_dead_nodes(|pid| pids.contains(&pid)) {
            Ok(sweep) => ipc.after = sweep,
            Err(e) => ipc.errors.push(e),
        }
        match iceoryx::services_with_prefix("etna/") {
            Ok(names) => ipc.remaining_services = names,
            Err(e) => ipc.errors.push(e),
        }
        RunOutcome {
            end,
            started: std::mem::take(&mut self.started),
            statuses: std::mem::take(&mut self.statuses),
            cyclictest: cyclictest_floor,
            ipc,
            run_time,
            incidents: std::mem::take(&mut self.incidents),
        }
    }

    /// Starts every process in start order; returns why starting stopped
    /// early, if it did.
    fn start_all(&mut self) -> Option<EndReason> {
        for i in 0..self.graph.processes.len() {
            if let Some(signal) = self.options.stop.take() {
                return Some(EndReason::Interrupted { signal });
            }
            if let Err(end) = self.spawn(i) {
                return Some(end);
            }
            if let Some(end) = self.await_ready(i) {
                return Some(end);
            }
        }
        None
    }

    fn spawn(&mut self, i: usize) -> Result<(), EndReason> {
        let graph = self.graph;
        let spec = &graph.processes[i];
        let args = command_line(self.graph, spec, self.options.trajectory.as_deref());
        let log = log_path(self.graph, &spec.name);
        let run = self.slots[i].runs;
        let mut env = vec![
            ("ETNA_GRAPH", self.graph.name.clone()),
            ("ETNA_PROCESS", spec.name.clone()),
            ("ETNA_OUT_DIR", self.graph.out_dir.display().to_string()),
            // 0 at the first start, n at the n-th restart (the recorder
            // writes a restart into a new segment).
            (RESTART_ENV, run.to_string()),
        ];
        if let Some(p) = &self.options.command_producers {
            env.push((etna_runtime::ipc::PRODUCERS_ENV, p.clone()));
        }
        let header = format!(
            "== etna-deploy: {} run {run}: {} {}",
            spec.name,
            spec.binary.display(),
            args.join(" ")
        );
        let launch = Launch {
            binary: &spec.binary,
            args: &args,
            log: &log,
            truncate_log: run == 0,
            env: &env,
            header,
        };
        match Supervised::spawn(&launch) {
            Ok(child) => {
                self.say(&format!(
                    "started {} (pid {}){}",
                    spec.name,
                    child.pid,
                    if run > 0 {
                        format!(", restart {run}")
                    } else {
                        String::new()
                    }
                ));
                self.pids.push(child.pid);
                self.started.push(StartRecord {
                    name: spec.name.clone(),
                    pid: child.pid,
                    run,
                });
                self.slots[i].current = Some(child);
                self.slots[i].runs += 1;
                Ok(())
            }
            Err(e) => Err(EndReason::SpawnFailed {
                name: spec.name.clone(),
                error: format!("{}: {e}", spec.binary.display()),
            }),
        }
    }

    /// Waits until process `i`'s readiness service exists, watching the
    /// already started processes and the stop request meanwhile.
    fn await_ready(&mut self, i: usize) -> Option<EndReason> {
        let graph = self.graph;
        let spec = &graph.processes[i];
        let readiness = spec.readiness.as_ref()?;
        let deadline = Instant::now() + readiness.timeout;
        loop {
            if let Some(end) = self.reap_exits() {
                return Some(end);
            }
            if self.slots[i].current.is_none() && self.slots[i].restart_at.is_none() {
                // It exited cleanly on its own (a tool) before its service
                // appeared (a crash with a restart left waits for the restart).
                return Some(EndReason::NotReady {
                    name: spec.name.clone(),
                    service: readiness.service.clone(),
                    timeout: readiness.timeout,
                    log: log_path(self.graph, &spec.name),
                });
            }
            if let Some(signal) = self.options.stop.take() {
                return Some(EndReason::Interrupted { signal });
            }
            match iceoryx::service_exists(&readiness.service) {
                Ok(true) => {
                    self.say(&format!("{} ready ({})", spec.name, readiness.service));
                    return None;
                }
                Ok(false) => {}
                Err(e) => self.say(&e),
            }
            if Instant::now() >= deadline {
                return Some(EndReason::NotReady {
                    name: spec.name.clone(),
                    service: readiness.service.clone(),
                    timeout: readiness.timeout,
                    log: log_path(self.graph, &spec.name),
                });
            }
            std::thread::sleep(self.options.poll_interval);
        }
    }

    /// Reaps every exited process; restarts it per policy, or returns why the
    /// graph must stop (including the normal end: the HAL exiting 0).
    fn reap_exits(&mut self) -> Option<EndReason> {
        for i in 0..self.slots.len() {
            let Some(current) = self.slots[i].current.as_mut() else {
                continue;
            };
            let Some(exit) = current.try_reap() else {
                continue;
            };
            let graph = self.graph;
            let spec = &graph.processes[i];
            let (pid, runtime, log) = (current.pid, current.runtime(), current.log.clone());
            self.slots[i].current = None;
            let normal = exit.is_success() && matches!(spec.side, Side::Hal | Side::Tool);
            self.statuses.push(ExitReport {
                name: spec.name.clone(),
                pid,
                run: self.slots[i].runs - 1,
                exit,
                runtime,
                cause: ExitCause::OnItsOwn,
                unexpected: !normal,
            });
            if normal {
                self.say(&format!("{} exited with status 0", spec.name));
                if spec.side == Side::Hal {
                    return Some(EndReason::Completed);
                }
                continue;
            }
            self.say(&format!(
                "{} (pid {pid}) ended unexpectedly: {exit}; see {}",
                spec.name,
                log.display()
            ));
            let restarts_used = self.slots[i].runs - 1;
            let restart = match spec.restart {
                RestartPolicy::OnFailure { max_restarts, .. } => {
                    !exit.is_success() && restarts_used < max_restarts
                }
                RestartPolicy::Never => false,
            };
            let restart_in = restart.then(|| spec.restart.backoff_before(restarts_used + 1));
            self.incident(
                i,
                Transition::Died {
                    pid,
                    exit,
                    restart_in,
                },
            );
            let Some(wait) = restart_in else {
                return Some(EndReason::ProcessFailed {
                    name: spec.name.clone(),
                    exit,
                    log,
                });
            };
            self.say(&format!(
                "{}: restart {} in {:.2} s",
                spec.name,
                restarts_used + 1,
                wait.as_secs_f64()
            ));
            self.slots[i].restart_at = Some(Instant::now() + wait);
        }
        self.restart_due()
    }

    /// Restarts every process whose backoff has passed. Before the start,
    /// the stale iceoryx2 resources of dead nodes (the dead run's ports)
    /// are removed, so that the new run finds its services' port slots free.
    fn restart_due(&mut self) -> Option<EndReason> {
        let now = Instant::now();
        for i in 0..self.slots.len() {
            if self.slots[i].restart_at.is_none_or(|t| t > now) {
                continue;
            }
            self.slots[i].restart_at = None;
            match iceoryx::remove_dead_nodes(|_| false) {
                Ok(sweep) => {
                    for (n, e) in &sweep.failed {
                        self.say(&format!("iceoryx2: cannot clean dead node {n}: {e}"));
                    }
                }
                Err(e) => self.say(&format!("iceoryx2: {e}")),
            }
            if let Err(end) = self.spawn(i) {
                return Some(end);
            }
            let (pid, run) = match &self.slots[i].current {
                Some(c) => (c.pid, self.slots[i].runs - 1),
                None => continue,
            };
            self.incident(i, Transition::Restarted { pid, run });
        }
        None
    }

    fn incident(&mut self, i: usize, what: Transition) {
        let at = self.hal_started.map_or(Duration::ZERO, |t| t.elapsed());
        self.incidents.push(Incident {
            at,
            name: self.graph.processes[i].name.clone(),
            what,
        });
    }

    fn start_cyclictest(&self) -> Result<Option<CyclictestRun>, MachineFloor> {
        if let Some(floor) = cyclictest_not_run(self.graph.clock, self.options.cyclictest) {
            return Err(floor);
        }
        let CyclictestMode::IfInstalled {
            priority,
            histogram_max_us,
        } = self.options.cyclictest
        else {
            return Err(MachineFloor::Skipped);
        };
        let Some(binary) = cyclictest::find_on_path() else {
            return Err(MachineFloor::NotInstalled);
        };
        let priority = priority
            .or_else(|| {
                self.graph
                    .processes
                    .iter()
                    .filter(|p| p.side == Side::Rtc)
                    .filter_map(|p| p.priority)
                    .max()
            })
            .unwrap_or(80);
        let settings = CyclictestSettings {
            priority,
            interval_us: 1000,
            duration_s: self.graph.duration_s.ceil().max(1.0) as u64,
            histogram_max_us,
        };
        let log = self.graph.out_dir.join("logs").join("cyclictest.log");
        match CyclictestRun::start(&binary, settings, &log) {
            Ok(run) => {
                self.say(&format!(
                    "cyclictest running beside the graph (prio {priority}, {} s)",
                    settings.duration_s
                ));
                Ok(Some(run))
            }
            Err(e) => Err(MachineFloor::Failed(format!(
                "cannot start {}: {e}",
                binary.display()
            ))),
        }
    }

    /// Watches the running graph until it ends.
    fn watch(&mut self, hooks: &mut dyn Hooks, started_at: Instant) -> EndReason {
        let has_hal = self.graph.hal().is_some();
        // Bounded at load (`graph::MAX_SECONDS`); a graph whose fields were
        // set in code is not: no bound rather than a panic mid-run.
        let duration = Duration::try_from_secs_f64(self.graph.duration_s).unwrap_or(Duration::MAX);
        let wall_timeout = self.graph.wall_timeout();
        let mut last_hook: Option<Instant> = None;
        let mut extra: Option<String> = None;
        let mut delivered = self.incidents.len();
        loop {
            if let Some(signal) = self.options.stop.take() {
                return EndReason::Interrupted { signal };
            }
            let end = self.reap_exits();
            for incident in &self.incidents[delivered..] {
                hooks.on_transition(incident);
            }
            delivered = self.incidents.len();
            if let Some(end) = end {
                return end;
            }
            let elapsed = started_at.elapsed();
            if !has_hal && elapsed >= duration {
                return EndReason::Completed;
            }
            if elapsed >= wall_timeout {
                return EndReason::WallTimeout {
                    after: wall_timeout,
                };
            }
            if last_hook.is_none_or(|t| t.elapsed() >= Duration::from_millis(200)) {
                extra = hooks.on_progress(elapsed).or(extra);
                last_hook = Some(Instant::now());
            }
            self.progress.update(elapsed, extra.as_deref());
            std::thread::sleep(self.options.poll_interval);
        }
    }

    /// Stops every running process in reverse start order. A further stop
    /// signal during the stop skips the remaining SIGTERM grace periods.
    fn stop_all(&mut self) {
        let mut hurry = false;
        for i in (0..self.slots.len()).rev() {
            let Some(mut current) = self.slots[i].current.take() else {
                continue;
            };
            let graph = self.graph;
            let spec = &graph.processes[i];
            let timeout = if hurry {
                Duration::ZERO
            } else {
                spec.stop_timeout
            };
            let stop = &self.options.stop;
            let result = current.stop(timeout, || stop.raised().is_some());
            if let Some(signal) = stop.take() {
                if !hurry {
                    self.say(&format!(
                        "second stop signal ({signal}): killing the remaining processes"
                    ));
                }
                hurry = true;
            }
            let (exit, cause) = match result {
                StopResult::AlreadyExited(e) => (e, ExitCause::OnItsOwn),
                StopResult::Terminated(e) => (e, ExitCause::Terminated),
                StopResult::Killed(e) => (e, ExitCause::KilledAfterTimeout),
                StopResult::Unreaped => (ExitKind::NotReaped, ExitCause::KilledAfterTimeout),
            };
            if cause == ExitCause::KilledAfterTimeout && !hurry {
                self.say(&format!(
                    "{} ignored SIGTERM for {:.1} s: sent SIGKILL",
                    spec.name,
                    spec.stop_timeout.as_secs_f64()
                ));
            }
            self.statuses.push(ExitReport {
                name: spec.name.clone(),
                pid: current.pid,
                run: self.slots[i].runs - 1,
                exit,
                runtime: current.runtime(),
                cause,
                unexpected: false,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyclictest_runs_only_beside_a_realtime_graph() {
        let on = CyclictestMode::IfInstalled {
            priority: None,
            histogram_max_us: 1000,
        };
        assert_eq!(cyclictest_not_run(ClockName::Realtime, on), None);
        assert_eq!(
            cyclictest_not_run(ClockName::Lockstep, on),
            Some(MachineFloor::NotApplicable(cyclictest::LOCKSTEP_REASON))
        );
        for clock in [ClockName::Realtime, ClockName::Lockstep] {
            assert_eq!(
                cyclictest_not_run(clock, CyclictestMode::Off),
                Some(MachineFloor::Skipped)
            );
        }
        assert!(MachineFloor::NotApplicable(cyclictest::LOCKSTEP_REASON)
            .summary_line()
            .starts_with("cyclictest: not run (lockstep clock"));
    }
}
