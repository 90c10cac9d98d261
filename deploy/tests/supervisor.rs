//! The supervisor against tiny fake children (`/bin/sh -c …`): start order,
//! readiness, crashes, restarts, SIGTERM → SIGKILL escalation, and Ctrl-C of
//! the etna-deploy binary. Every child writes its pid to `<dir>/<name>.pid`;
//! a guard SIGKILLs those pids when a test ends, also when it fails.

use etna_deploy::graph::{self, Graph, LoadOptions};
use etna_deploy::progress::ProgressMode;
use etna_deploy::supervisor::{
    self, CyclictestMode, EndReason, ExitCause, ExitKind, NoHooks, RunOptions, RunOutcome,
    Transition,
};
use nix::errno::Errno;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Kills every pid recorded under `dir` (and an optional child) on drop.
struct KillGuard {
    dir: PathBuf,
    child: Option<Child>,
}

impl Drop for KillGuard {
    fn drop(&mut self) {
        if let Some(c) = self.child.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
        for pid in recorded_pids(&self.dir) {
            let _ = kill(Pid::from_raw(pid), Signal::SIGKILL);
        }
    }
}

fn recorded_pids(dir: &Path) -> Vec<i32> {
    let mut pids = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.path().extension().is_some_and(|x| x == "pid") {
                if let Ok(s) = std::fs::read_to_string(e.path()) {
                    pids.extend(s.lines().filter_map(|l| l.trim().parse::<i32>().ok()));
                }
            }
        }
    }
    pids
}

fn pid_of(dir: &Path, name: &str) -> i32 {
    std::fs::read_to_string(dir.join(format!("{name}.pid")))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .trim()
        .parse()
        .unwrap()
}

fn is_gone(pid: i32) -> bool {
    kill(Pid::from_raw(pid), None) == Err(Errno::ESRCH)
}

/// Waits (bounded) for `path` to exist.
fn wait_for_file(path: &Path, timeout: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if path.exists() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

/// A `[[process]]` running `script` under `/bin/sh`, which first records its pid.
fn process(name: &str, side: &str, script: &str, extra: &str) -> String {
    format!(
        "[[process]]\nname = \"{name}\"\nbinary = \"/bin/sh\"\nside = \"{side}\"\n\
         args = [\"-c\", '''echo $$ >> \"$D/{name}.pid\"; {script}''']\n{extra}\n"
    )
}

struct Setup {
    dir: tempfile::TempDir,
    _guard: KillGuard,
}

impl Setup {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let guard = KillGuard {
            dir: dir.path().to_path_buf(),
            child: None,
        };
        Self { dir, _guard: guard }
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Writes the graph; `$D` in scripts is the test directory.
    fn graph(&self, duration_s: f64, processes: &[String]) -> (PathBuf, Graph) {
        let d = self.path().display().to_string();
        let mut text = format!(
            "[graph]\nname = \"t\"\nclock = \"realtime\"\nduration_s = {duration_s:?}\n\
             out_dir = \"{d}/out\"\nwall_timeout_s = 60.0\n\n"
        );
        for p in processes {
            text.push_str(&p.replace("$D", &d));
        }
        let path = self.path().join("graph.toml");
        std::fs::write(&path, &text).unwrap();
        let options = LoadOptions {
            bin_dir: self.path().to_path_buf(),
            cpu_count: 1,
        };
        let g = graph::load(&path, &options).unwrap_or_else(|e| panic!("{e}\n{text}"));
        (path, g)
    }
}

fn options() -> RunOptions {
    RunOptions {
        cyclictest: CyclictestMode::Off,
        progress: ProgressMode::Off,
        ..RunOptions::default()
    }
}

fn status<'a>(outcome: &'a RunOutcome, name: &str) -> Vec<&'a supervisor::ExitReport> {
    outcome.statuses.iter().filter(|s| s.name == name).collect()
}

#[test]
fn starts_in_dependency_order_waits_for_readiness_and_stops_in_reverse() {
    let s = Setup::new();
    let service = format!("etna/test/deploy/{}/a_ready", std::process::id());
    let order = s.path().join("order");
    let (_, g) = s.graph(
        0.2,
        &[
            // File order differs from the dependency order on purpose.
            process(
                "hal",
                "hal",
                "echo hal >> \"$D/order\"; sleep 0.2; exit 0",
                "depends_on = [\"b\"]",
            ),
            process(
                "b",
                "rtc",
                "echo b >> \"$D/order\"; exec sleep 30",
                "depends_on = [\"a\"]",
            ),
            process(
                "a",
                "obc",
                "echo a >> \"$D/order\"; touch \"$D/a_started\"; exec sleep 30",
                &format!("readiness = {{ service = \"{service}\", timeout_s = 30.0 }}"),
            ),
        ],
    );
    // Plays a's role of creating its service, once a is running; b must not
    // start before.
    let dir = s.path().to_path_buf();
    let svc = service.clone();
    let creator = std::thread::spawn(move || {
        use iceoryx2::prelude::*;
        assert!(wait_for_file(
            &dir.join("a_started"),
            Duration::from_secs(30)
        ));
        std::fs::OpenOptions::new()
            .append(true)
            .open(dir.join("order"))
            .and_then(|mut f| std::io::Write::write_all(&mut f, b"service\n"))
            .unwrap();
        let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
        let service = node
            .service_builder(&ServiceName::new(&svc).unwrap())
            .event()
            .create()
            .unwrap();
        assert!(wait_for_file(&dir.join("hal.pid"), Duration::from_secs(30)));
        drop(service);
        drop(node);
    });
    let outcome = supervisor::run(&g, &options(), &mut NoHooks);
    creator.join().unwrap();

    assert_eq!(outcome.end, EndReason::Completed, "{outcome}");
    assert_eq!(outcome.exit_code(), 0);
    let started: Vec<&str> = outcome.started.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(started, ["a", "b", "hal"]);
    // b waited for a's readiness; b and the HAL start back to back, so only
    // `started` orders those two.
    let order = std::fs::read_to_string(order).unwrap();
    let mut lines: Vec<&str> = order.lines().collect();
    assert_eq!(lines[..2], ["a", "service"]);
    lines[2..].sort_unstable();
    assert_eq!(lines[2..], ["b", "hal"]);

    // The HAL ends the run on its own; the rest are stopped in reverse order.
    let exits: Vec<(&str, ExitCause)> = outcome
        .statuses
        .iter()
        .map(|r| (r.name.as_str(), r.cause))
        .collect();
    assert_eq!(
        exits,
        [
            ("hal", ExitCause::OnItsOwn),
            ("b", ExitCause::Terminated),
            ("a", ExitCause::Terminated)
        ]
    );
    assert_eq!(status(&outcome, "hal")[0].exit, ExitKind::Code(0));
    assert!(!status(&outcome, "hal")[0].unexpected);
    assert_eq!(status(&outcome, "b")[0].exit, ExitKind::Signal(15));
    for name in ["a", "b", "hal"] {
        let pid = pid_of(s.path(), name);
        assert!(is_gone(pid), "{name} (pid {pid}) still exists");
        assert!(s.path().join(format!("out/logs/{name}.log")).is_file());
    }
    assert!(outcome.ipc.graph_clean(), "{outcome}");
}

#[test]
fn a_crash_stops_the_graph_with_failure_and_reports_every_status() {
    let s = Setup::new();
    let (_, g) = s.graph(
        30.0,
        &[
            process("hal", "hal", "exec sleep 30", ""),
            process(
                "wheel",
                "rtc",
                "echo 'wheel: simulated fault' >&2; exit 3",
                "depends_on = [\"hal\"]",
            ),
            process("ekf", "obc", "exec sleep 30", "depends_on = [\"hal\"]"),
        ],
    );
    let outcome = supervisor::run(&g, &options(), &mut NoHooks);
    let EndReason::ProcessFailed { name, exit, log } = &outcome.end else {
        panic!("unexpected end: {outcome}");
    };
    assert_eq!((name.as_str(), *exit), ("wheel", ExitKind::Code(3)));
    assert!(std::fs::read_to_string(log)
        .unwrap()
        .contains("wheel: simulated fault"));
    assert_eq!(outcome.exit_code(), 1);
    assert!(!outcome.success());

    let wheel = status(&outcome, "wheel");
    assert_eq!(wheel.len(), 1);
    assert_eq!(wheel[0].exit, ExitKind::Code(3));
    assert!(wheel[0].unexpected);
    for name in ["hal", "ekf"] {
        let r = status(&outcome, name);
        assert_eq!(r.len(), 1, "{outcome}");
        assert_eq!(r[0].cause, ExitCause::Terminated);
        assert_eq!(r[0].exit, ExitKind::Signal(15));
        assert!(is_gone(r[0].pid));
    }
    let summary = outcome.to_string();
    assert!(
        summary.contains("process `wheel` ended unexpectedly (exit code 3)"),
        "{summary}"
    );
    assert!(summary.contains("died unexpectedly"), "{summary}");
}

#[test]
fn on_failure_restarts_up_to_the_limit_then_stops_the_graph() {
    let s = Setup::new();
    let (_, g) = s.graph(
        30.0,
        &[
            process("hal", "hal", "exec sleep 30", ""),
            process(
                "svc",
                "obc",
                "exit 1",
                "depends_on = [\"hal\"]\nrestart = \"on-failure\"\nmax_restarts = 2",
            ),
        ],
    );
    let outcome = supervisor::run(&g, &options(), &mut NoHooks);
    assert!(matches!(&outcome.end, EndReason::ProcessFailed { name, .. } if name == "svc"));
    let runs: Vec<u32> = status(&outcome, "svc").iter().map(|r| r.run).collect();
    assert_eq!(runs, [0, 1, 2]);
    assert!(status(&outcome, "svc")
        .iter()
        .all(|r| r.exit == ExitKind::Code(1)));
    let starts = outcome.started.iter().filter(|r| r.name == "svc").count();
    assert_eq!(starts, 3);
    // Every death and restart is an incident; the waits double (0.5 s, 1 s)
    // and the third death, with no restart left, stops the graph.
    let incidents: Vec<String> = outcome
        .incidents
        .iter()
        .map(|i| match &i.what {
            Transition::Died { restart_in, .. } => format!("died, restart in {restart_in:?}"),
            Transition::Restarted { run, .. } => format!("restart {run}"),
        })
        .collect();
    assert_eq!(
        incidents,
        [
            "died, restart in Some(500ms)",
            "restart 1",
            "died, restart in Some(1s)",
            "restart 2",
            "died, restart in None",
        ]
    );
    assert_eq!(recorded_pids(s.path()).len(), 4);
    assert!(recorded_pids(s.path()).into_iter().all(is_gone));
}

#[test]
fn a_child_ignoring_sigterm_is_killed_after_its_stop_timeout() {
    let s = Setup::new();
    let (_, g) = s.graph(
        0.1,
        &[
            process(
                "stubborn",
                "rtc",
                "trap '' TERM; touch \"$D/trap_set\"; sleep 30",
                "stop_timeout_s = 0.3",
            ),
            process(
                "hal",
                "hal",
                // Ends the run once the trap is in place (bounded wait).
                "i=0; while [ ! -f \"$D/trap_set\" ] && [ $i -lt 600 ]; do sleep 0.05; i=$((i+1)); done; exit 0",
                "depends_on = [\"stubborn\"]",
            ),
        ],
    );
    let outcome = supervisor::run(&g, &options(), &mut NoHooks);
    assert_eq!(outcome.end, EndReason::Completed, "{outcome}");
    let r = status(&outcome, "stubborn");
    assert_eq!(r.len(), 1);
    assert_eq!(r[0].cause, ExitCause::KilledAfterTimeout);
    assert_eq!(r[0].exit, ExitKind::Signal(9));
    assert!(is_gone(r[0].pid));
    assert!(outcome.to_string().contains("SIGKILL after stop timeout"));
}

#[test]
fn a_readiness_timeout_stops_what_was_started_and_names_the_service() {
    let s = Setup::new();
    let service = format!("etna/test/deploy/{}/never", std::process::id());
    let (_, g) = s.graph(
        30.0,
        &[
            process(
                "recorder",
                "tool",
                "exec sleep 30",
                &format!("readiness = {{ service = \"{service}\", timeout_s = 0.3 }}"),
            ),
            process("hal", "hal", "exec sleep 30", "depends_on = [\"recorder\"]"),
        ],
    );
    let outcome = supervisor::run(&g, &options(), &mut NoHooks);
    let EndReason::NotReady {
        name, service: s2, ..
    } = &outcome.end
    else {
        panic!("unexpected end: {outcome}");
    };
    assert_eq!((name.as_str(), s2.as_str()), ("recorder", service.as_str()));
    assert!(outcome.to_string().contains(&format!(
        "process `recorder` not ready: service `{service}` did not appear within 0.3 s"
    )));
    assert_eq!(outcome.started.len(), 1, "the HAL must not start");
    assert_eq!(status(&outcome, "recorder")[0].cause, ExitCause::Terminated);
    assert!(is_gone(pid_of(s.path(), "recorder")));
    assert_eq!(outcome.exit_code(), 1);
}

#[test]
fn sigint_to_etna_deploy_stops_every_child() {
    let mut s = Setup::new();
    let (path, _) = s.graph(
        60.0,
        &[
            process("recorder", "tool", "exec sleep 30", ""),
            process("hal", "hal", "exec sleep 30", "depends_on = [\"recorder\"]"),
            process("ekf", "obc", "exec sleep 30", "depends_on = [\"hal\"]"),
        ],
    );
    let child = Command::new(env!("CARGO_BIN_EXE_etna-deploy"))
        .args(["run", "--no-cyclictest", "--progress", "off"])
        .arg(&path)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deploy_pid = Pid::from_raw(child.id() as i32);
    s._guard.child = Some(child);
    for name in ["recorder", "hal", "ekf"] {
        assert!(
            wait_for_file(
                &s.path().join(format!("{name}.pid")),
                Duration::from_secs(30)
            ),
            "{name} did not start"
        );
    }
    kill(deploy_pid, Signal::SIGINT).unwrap();
    let mut child = s._guard.child.take().unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break Some(st);
        }
        if start.elapsed() > Duration::from_secs(30) {
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let Some(status) = status else {
        s._guard.child = Some(child);
        panic!("etna-deploy did not stop after SIGINT");
    };
    let output = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert_eq!(status.code(), Some(130), "{stdout}");
    assert!(stdout.contains("run interrupted by SIGINT"), "{stdout}");
    for name in ["recorder", "hal", "ekf"] {
        let pid = pid_of(s.path(), name);
        assert!(is_gone(pid), "{name} (pid {pid}) survived");
        assert!(
            stdout
                .lines()
                .any(|l| l.contains(name) && l.contains("stopped with SIGTERM")),
            "{stdout}"
        );
    }
    // Reverse start order: ekf, hal, recorder.
    let pos = |n: &str| {
        stdout
            .lines()
            .position(|l| l.trim_start().starts_with(n) && l.contains("stopped with SIGTERM"))
            .unwrap()
    };
    assert!(
        pos("ekf") < pos("hal") && pos("hal") < pos("recorder"),
        "{stdout}"
    );
}

#[test]
fn bad_cli_arguments_are_clap_errors_with_status_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_etna-deploy"))
        .args(["run", "g.toml", "--clock", "sometimes"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("sometimes"));
    let out = Command::new(env!("CARGO_BIN_EXE_etna-deploy"))
        .args(["run", "g.toml", "--duration", "-3"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn dry_run_prints_the_start_order_with_forwarded_options() {
    let s = Setup::new();
    let traj = s.path().join("traj.csv");
    std::fs::write(&traj, "t,x,y,theta\n0,0,0,0\n1,0.1,0,0\n").unwrap();
    let (path, _) = s.graph(
        5.0,
        &[
            process("ekf", "obc", "exec sleep 30", "depends_on = [\"hal\"]"),
            process("hal", "hal", "exec sleep 30", "cpu = 0\npriority = 80"),
        ],
    );
    let out = Command::new(env!("CARGO_BIN_EXE_etna-deploy"))
        .args([
            "run",
            "--dry-run",
            "--duration",
            "2.5",
            "--clock",
            "realtime",
            "--trajectory",
        ])
        .arg(&traj)
        .arg(&path)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let hal_line = stdout
        .lines()
        .position(|l| l.contains("1. hal [hal]"))
        .unwrap();
    let ekf_line = stdout
        .lines()
        .position(|l| l.contains("2. ekf [obc], after hal"))
        .unwrap();
    assert!(hal_line < ekf_line);
    // Every process (the HAL too) runs the same trajectory.
    let traj = std::fs::canonicalize(&traj).unwrap();
    let commands: Vec<&str> = stdout.lines().filter(|l| l.contains("/bin/sh")).collect();
    assert!(
        commands[0].ends_with(&format!(
            "--clock realtime --duration 2.5 --trajectory {} --cpu 0 --priority 80",
            traj.display()
        )),
        "{stdout}"
    );
    assert!(
        commands[1].ends_with(&format!("--clock realtime --trajectory {}", traj.display())),
        "{stdout}"
    );
    assert!(
        recorded_pids(s.path()).is_empty(),
        "dry run started something"
    );
}

/// Holds an iceoryx2 service, as etna-deploy's diagnostics watch does, from
/// the first progress call until the graph has stopped.
struct HoldsAService {
    name: String,
    held: Option<(
        iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
        iceoryx2::service::port_factory::event::PortFactory<iceoryx2::prelude::ipc::Service>,
    )>,
    stopped_calls: u32,
}

impl supervisor::Hooks for HoldsAService {
    fn on_progress(&mut self, _elapsed: Duration) -> Option<String> {
        use iceoryx2::prelude::*;
        if self.held.is_none() && self.stopped_calls == 0 {
            let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
            let service = node
                .service_builder(&ServiceName::new(&self.name).unwrap())
                .event()
                .open_or_create()
                .unwrap();
            self.held = Some((node, service));
        }
        None
    }

    fn on_graph_stopped(&mut self) {
        self.stopped_calls += 1;
        self.held = None;
    }
}

#[test]
fn ports_the_caller_drops_when_the_graph_stopped_are_not_reported_as_left_over() {
    let s = Setup::new();
    let name = format!("etna/test/deploy/{}/diag_like", std::process::id());
    let (_, g) = s.graph(0.3, &[process("hal", "hal", "sleep 0.3; exit 0", "")]);
    let mut hooks = HoldsAService {
        name: name.clone(),
        held: None,
        stopped_calls: 0,
    };
    let outcome = supervisor::run(&g, &options(), &mut hooks);
    assert_eq!(outcome.end, EndReason::Completed, "{outcome}");
    assert_eq!(hooks.stopped_calls, 1);
    assert!(!outcome.ipc.remaining_services.contains(&name), "{outcome}");
    assert!(!format!("{outcome}").contains(&name), "{outcome}");
    // A service held past the stop is reported, naming it.
    let mut keeps = HoldsAService {
        name: name.clone(),
        held: None,
        stopped_calls: 0,
    };
    struct KeepsIt<'a>(&'a mut HoldsAService);
    impl supervisor::Hooks for KeepsIt<'_> {
        fn on_progress(&mut self, elapsed: Duration) -> Option<String> {
            self.0.on_progress(elapsed)
        }
    }
    let outcome = supervisor::run(&g, &options(), &mut KeepsIt(&mut keeps));
    assert!(keeps.held.is_some());
    assert!(outcome.ipc.remaining_services.contains(&name), "{outcome}");
    assert!(
        format!("{outcome}").contains("not held by the graph's processes"),
        "{outcome}"
    );
}

#[test]
fn every_child_gets_the_graphs_command_producers_in_its_environment() {
    let s = Setup::new();
    let (_, g) = s.graph(
        0.2,
        &[
            process(
                "hal",
                "hal",
                "printf '%s' \"$ETNA_COMMAND_PRODUCERS\" > \"$D/hal.env\"; sleep 0.2; exit 0",
                "depends_on = [\"a\"]",
            ),
            process(
                "a",
                "obc",
                "printf '%s' \"$ETNA_COMMAND_PRODUCERS\" > \"$D/a.env\"; exec sleep 30",
                "",
            ),
        ],
    );
    let value = "etna/obc/velocity_cmd=lbmpc";
    let options = RunOptions {
        command_producers: Some(value.to_string()),
        ..options()
    };
    let outcome = supervisor::run(&g, &options, &mut NoHooks);
    assert_eq!(outcome.end, EndReason::Completed, "{outcome}");
    for child in ["hal", "a"] {
        let path = s.path().join(format!("{child}.env"));
        assert!(
            wait_for_file(&path, Duration::from_secs(10)),
            "{child} wrote no env"
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), value, "{child}");
    }
    // Not set in etna-deploy's own process: only its children are told.
    assert!(std::env::var_os(etna_runtime::ipc::PRODUCERS_ENV).is_none());
}
