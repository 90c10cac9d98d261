//! Helpers for the cross-process tests in `tests/tests/`: locating the
//! workspace binaries, giving every graph its own iceoryx2 prefix, and
//! cleaning up child processes and shared memory also when a test fails.

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// A workspace binary of the same profile as the running test.
pub fn bin(name: &str) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("target"));
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    let path = target.join(profile).join(name);
    assert!(
        path.is_file(),
        "{} is missing: build the binaries first (`cargo build {}--bins`)",
        path.display(),
        if cfg!(debug_assertions) {
            ""
        } else {
            "--release "
        }
    );
    path
}

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// `etna-deploy run GRAPH --duration S --no-cyclictest --progress off --out
/// OUT` from the workspace root, on the graph's own clock: the command the
/// realtime fault tests start (with [`Guarded::spawn`]) and then disturb.
pub fn deploy_run_command(graph: &Path, duration_s: &str, out: &Path) -> Command {
    let mut cmd = Command::new(bin("etna-deploy"));
    cmd.arg("run")
        .arg(graph)
        .args([
            "--duration",
            duration_s,
            "--no-cyclictest",
            "--progress",
            "off",
            "--out",
        ])
        .arg(out)
        .current_dir(workspace());
    cmd
}

static REALTIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Held while a test runs a graph on the realtime clock: one at a time, so
/// that two graphs' SCHED_FIFO processes never share CPU 1 (the lockstep
/// tests, which do not depend on timing, run beside it). A test that
/// failed while holding it does not block the others.
pub fn realtime_slot() -> std::sync::MutexGuard<'static, ()> {
    REALTIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// A unique iceoryx2 file prefix for one graph of this test process.
pub fn unique_prefix(tag: &str) -> String {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tag: String = tag
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .take(8)
        .collect();
    format!("et{}{}{}_", tag, std::process::id(), n)
}

/// iceoryx2 files (shared memory, service and node records) carrying `prefix`,
/// except iceoryx2's one per-prefix management segment.
pub fn iceoryx_leftovers(prefix: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let mut scan = |dir: &Path, depth: usize| {
        let mut stack = vec![(dir.to_path_buf(), depth)];
        while let Some((d, left)) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries.flatten() {
                let p = e.path();
                let name = e.file_name().to_string_lossy().to_string();
                if name.starts_with(prefix) && !name.ends_with("global_mgmt") {
                    found.push(p.clone());
                }
                if left > 0 && p.is_dir() {
                    stack.push((p, left - 1));
                }
            }
        }
    };
    scan(Path::new("/dev/shm"), 0);
    scan(Path::new("/tmp/iceoryx2"), 3);
    found
}

/// Removes every iceoryx2 file carrying `prefix`.
pub fn remove_iceoryx_files(prefix: &str) {
    for p in iceoryx_leftovers(prefix) {
        let _ = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
    }
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

/// A running `etna-deploy` (or any command) in its own process group with its
/// own iceoryx2 prefix; dropping it kills the group and removes the prefix's files.
pub struct Guarded {
    child: Option<Child>,
    /// The iceoryx2 prefix of the graph.
    pub prefix: String,
}

impl Guarded {
    /// Starts `cmd` with `ETNA_IPC_PREFIX = prefix`, stdout/stderr to `log`.
    pub fn spawn(mut cmd: Command, prefix: &str, log: &Path) -> Self {
        use std::os::unix::process::CommandExt;
        let out = std::fs::File::create(log).expect("log file");
        let err = out.try_clone().expect("log file");
        cmd.env("ETNA_IPC_PREFIX", prefix)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0);
        let child = cmd.spawn().expect("spawn");
        Self {
            child: Some(child),
            prefix: prefix.to_string(),
        }
    }

    /// Process id.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map(|c| c.id() as i32).unwrap_or(-1)
    }

    /// Sends `signal` to the process (not the group: the launcher forwards it).
    pub fn signal(&self, signal: Signal) {
        let _ = kill(Pid::from_raw(self.pid()), signal);
    }

    /// Waits up to `timeout` for the exit.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        let child = self.child.as_mut()?;
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                self.child = None;
                return Some(status);
            }
            if start.elapsed() > timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Guarded {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            // The whole group: the launcher and every process it started.
            let _ = kill(Pid::from_raw(-(child.id() as i32)), Signal::SIGKILL);
            let _ = child.wait();
        }
        remove_iceoryx_files(&self.prefix);
    }
}

/// Runs `etna-deploy` with `args` to completion (bounded by `timeout`) under a
/// fresh prefix; returns (status, combined output, prefix leftovers before cleanup).
pub fn run_deploy(
    args: &[&str],
    dir: &Path,
    timeout: Duration,
) -> (ExitStatus, String, Vec<PathBuf>) {
    run_deploy_with_env(args, &[], dir, timeout)
}

/// [`run_deploy`] with the environment variables `env` set for etna-deploy
/// (and so for every process of its graph).
pub fn run_deploy_with_env(
    args: &[&str],
    env: &[(&str, &Path)],
    dir: &Path,
    timeout: Duration,
) -> (ExitStatus, String, Vec<PathBuf>) {
    let prefix = unique_prefix("run");
    let log = dir.join("deploy.log");
    let mut cmd = Command::new(bin("etna-deploy"));
    cmd.args(args).current_dir(workspace());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut g = Guarded::spawn(cmd, &prefix, &log);
    let status = g.wait_timeout(timeout).unwrap_or_else(|| {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        panic!("etna-deploy {args:?} did not finish within {timeout:?}; output:\n{text}")
    });
    let leftovers = iceoryx_leftovers(&prefix);
    drop(g);
    (
        status,
        std::fs::read_to_string(&log).unwrap_or_default(),
        leftovers,
    )
}

/// Runs `graph` through `etna-deploy run` in lockstep for `duration_s` into
/// `out` (created), without cyclictest or progress output; panics with the
/// log unless it succeeded and left no iceoryx2 resources behind.
pub fn run_graph_lockstep(graph: &str, duration_s: &str, out: &Path) -> serde_json::Value {
    std::fs::create_dir_all(out).unwrap();
    let out_s = out.to_str().unwrap().to_string();
    let (status, log, leftovers) = run_deploy(
        &[
            "run",
            graph,
            "--clock",
            "lockstep",
            "--duration",
            duration_s,
            "--out",
            &out_s,
            "--no-cyclictest",
            "--progress",
            "off",
        ],
        out,
        Duration::from_secs(300),
    );
    assert!(
        status.success(),
        "graph run of {graph} failed:
{log}"
    );
    assert!(
        leftovers.is_empty(),
        "iceoryx2 resources left behind: {leftovers:?}"
    );
    read_metrics(out)
}

/// Runs `scenario` through `etna-deploy sim` (optionally for `duration_s`)
/// into `out` (created); panics with the log unless it succeeded.
pub fn run_in_process(scenario: &str, out: &Path, duration_s: Option<&str>) -> serde_json::Value {
    std::fs::create_dir_all(out).unwrap();
    let out_s = out.to_str().unwrap().to_string();
    let mut args = vec!["sim", scenario, "--out", &out_s];
    if let Some(d) = duration_s {
        args.extend(["--duration", d]);
    }
    let (status, log, _) = run_deploy(&args, out, Duration::from_secs(300));
    assert!(
        status.success(),
        "{scenario} failed:
{log}"
    );
    read_metrics(out)
}

/// `metrics.json` of the run in `out`.
pub fn read_metrics(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("metrics.json"))
        .unwrap_or_else(|e| panic!("{}: no metrics.json: {e}", out.display()));
    serde_json::from_str(&text).unwrap()
}

/// Per channel: (sequence, payload) of every message, sorted by sequence;
/// channels whose topic starts with `etna/diag/` are left out (they hold
/// wall-clock measurements of the machine).
pub fn payloads_by_channel(
    path: &Path,
    max_tick: u64,
) -> std::collections::BTreeMap<String, Vec<(u32, Vec<u8>)>> {
    let rec =
        etna_telemetry::read_recording(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut map: std::collections::BTreeMap<String, Vec<(u32, Vec<u8>)>> = Default::default();
    for m in rec.messages {
        if m.topic.starts_with("etna/diag/") {
            continue;
        }
        // Safe outputs at shutdown are stamped after the last tick.
        if m.log_time_ns > max_tick.saturating_mul(1_000_000) {
            continue;
        }
        map.entry(m.topic.clone())
            .or_default()
            .push((m.sequence, m.payload));
    }
    for v in map.values_mut() {
        v.sort();
    }
    map
}

/// The default graph (deploy/graphs/sim.toml) with its figure-of-eight
/// scored after 3 s rather than 20 s, written into `dir`: the graph of the
/// short realtime fault tests. Returns the graph file.
pub fn default_graph_scored_after_3_s(dir: &Path) -> PathBuf {
    graph_scored_after_3_s(dir, "sim")
}

/// `deploy/graphs/<name>.toml`, which runs the default figure-of-eight, with
/// the figure-of-eight scored after 3 s, written into `dir` as
/// `<name>.toml` (see [`default_graph_scored_after_3_s`]).
pub fn graph_scored_after_3_s(dir: &Path, name: &str) -> PathBuf {
    let scenario = dir.join("figure_eight.toml");
    let text = std::fs::read_to_string(workspace().join("deploy/scenarios/figure_eight.toml"))
        .unwrap()
        .replace("settle_s = 20.0", "settle_s = 3.0");
    assert!(text.contains("settle_s = 3.0"));
    std::fs::write(&scenario, text).unwrap();
    let graph = dir.join(format!("{name}.toml"));
    let original =
        std::fs::read_to_string(workspace().join(format!("deploy/graphs/{name}.toml"))).unwrap();
    let text = original.replace(
        "\"../scenarios/figure_eight.toml\"",
        &format!("\"{}\"", scenario.display()),
    );
    assert_ne!(
        text, original,
        "{name}.toml does not run the figure-of-eight"
    );
    std::fs::write(&graph, text).unwrap();
    graph
}

/// One recorded sample: its header's tick, sequence and flags, and the
/// whole sample as JSON.
pub struct Recorded {
    pub tick: u64,
    pub seq: u64,
    pub flags: u64,
    pub sample: serde_json::Value,
}

/// Every sample recorded on `topic`, by (tick, sequence).
pub fn recorded_samples(
    rec: &etna_telemetry::mcap_reader::Recording,
    topic: &str,
) -> Vec<Recorded> {
    let mut v: Vec<Recorded> = rec
        .messages
        .iter()
        .filter(|m| m.topic == topic)
        .map(|m| {
            let sample: serde_json::Value = serde_json::from_slice(&m.payload)
                .unwrap_or_else(|e| panic!("{topic}: not JSON: {e}"));
            let field = |name: &str| {
                sample["header"][name]
                    .as_u64()
                    .unwrap_or_else(|| panic!("{topic}: no header.{name} in {sample}"))
            };
            Recorded {
                tick: field("tick"),
                seq: field("seq"),
                flags: field("flags"),
                sample: sample.clone(),
            }
        })
        .collect();
    v.sort_by_key(|r| (r.tick, r.seq));
    v
}
