//! SIGINT to etna-deploy mid-run: every process stops on SIGTERM within its
//! stop timeout (nobody needs SIGKILL), the recording is complete and
//! readable, and no iceoryx2 resources are left behind. Once in lockstep,
//! and in realtime at pseudo-random moments (start-up included):
//! `ETNA_SIGINT_TRIALS=20` for the figure in docs/reliability.md, 2 in CI.

use etna_tests::{bin, deploy_run_command, iceoryx_leftovers, unique_prefix, workspace, Guarded};
use nix::sys::signal::Signal;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

/// The moment of trial `i`, 0.3–8 s after etna-deploy starts: start-up
/// (the processes start over the first 2–3 s) and the running graph.
/// A fixed sequence (a multiplicative hash of `i`), so that a failing
/// trial is reproduced by its number.
fn sigint_moment(i: u64) -> Duration {
    let h = (i + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
    Duration::from_millis(300 + h % 7700)
}

/// Pids of `started NAME (pid N)` lines of etna-deploy's log.
fn started_pids(log: &str) -> Vec<i32> {
    log.lines()
        .filter_map(|l| l.split_once(" (pid ")?.1.split(')').next()?.parse().ok())
        .collect()
}

/// The process exists and is not a zombie.
fn running(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(stat) => stat
            .rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z"),
        Err(_) => false,
    }
}

#[test]
fn sigint_at_random_moments_of_a_realtime_run_stops_everything_cleanly() {
    let trials: u64 = std::env::var("ETNA_SIGINT_TRIALS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    let _realtime = etna_tests::realtime_slot();
    let mut stops = Vec::new();
    for i in 0..trials {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let log_path = dir.path().join("deploy.log");
        let prefix = unique_prefix("sigintrt");
        let cmd = deploy_run_command(Path::new("deploy/graphs/sim.toml"), "60", &out);
        let mut g = Guarded::spawn(cmd, &prefix, &log_path);
        let at = sigint_moment(i);
        std::thread::sleep(at);
        g.signal(Signal::SIGINT);
        let sent = Instant::now();
        // Every process of the graph started so far: gone when it no longer
        // runs (reaped, or a zombie etna-deploy is about to reap).
        let pids = started_pids(&std::fs::read_to_string(&log_path).unwrap_or_default());
        let mut stop = None;
        while sent.elapsed() < Duration::from_secs(30) {
            if pids.iter().all(|&p| !running(p)) {
                stop = Some(sent.elapsed());
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let stop =
            stop.unwrap_or_else(|| panic!("trial {i} ({at:?}): processes alive 30 s after SIGINT"));
        let status = g
            .wait_timeout(Duration::from_secs(30))
            .unwrap_or_else(|| panic!("trial {i} ({at:?}): etna-deploy did not stop within 30 s"));
        let log = std::fs::read_to_string(&log_path).unwrap();
        assert_eq!(status.code(), Some(130), "trial {i} ({at:?}):\n{log}");
        assert!(
            !log.contains("SIGKILL"),
            "trial {i} ({at:?}): SIGKILL needed:\n{log}"
        );
        let recording = out.join("recording.mcap");
        if recording.exists() {
            let r = etna_telemetry::read_recording(&recording).unwrap();
            assert!(
                r.complete,
                "trial {i} ({at:?}): recording without its footer"
            );
        }
        let leftovers = iceoryx_leftovers(&prefix);
        assert!(
            leftovers.is_empty(),
            "trial {i} ({at:?}): iceoryx2 resources left behind: {leftovers:?}"
        );
        stops.push((at, stop, recording.exists()));
    }
    let slowest = stops.iter().map(|s| s.1).max().unwrap_or_default();
    eprintln!(
        "sigint trials: {trials}, every process gone at most {slowest:?} after SIGINT; \
         (moment, gone after, recording) = {stops:?}"
    );
}

#[test]
fn sigint_stops_the_graph_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let prefix = unique_prefix("sigint");
    let mut cmd = Command::new(bin("etna-deploy"));
    cmd.args([
        "run",
        "deploy/graphs/sim.toml",
        "--clock",
        "lockstep",
        "--duration",
        "600",
        "--no-cyclictest",
        "--progress",
        "off",
        "--out",
    ])
    .arg(&out)
    .current_dir(workspace());
    let mut g = Guarded::spawn(cmd, &prefix, &dir.path().join("deploy.log"));

    // Wait (bounded) until the graph has recorded for a while.
    let start = Instant::now();
    let recording = out.join("recording.mcap");
    while start.elapsed() < Duration::from_secs(60) {
        if std::fs::metadata(&recording)
            .map(|m| m.len() > 200_000)
            .unwrap_or(false)
        {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        recording.exists(),
        "no recording after 60 s:\n{}",
        std::fs::read_to_string(dir.path().join("deploy.log")).unwrap_or_default()
    );
    std::thread::sleep(Duration::from_secs(2));
    g.signal(Signal::SIGINT);
    let status = g
        .wait_timeout(Duration::from_secs(60))
        .expect("etna-deploy did not stop within 60 s of SIGINT");
    let log = std::fs::read_to_string(dir.path().join("deploy.log")).unwrap();
    // 128 + SIGINT: interrupted by the user, every process stopped in order.
    assert_eq!(
        status.code(),
        Some(130),
        "etna-deploy exit {status:?} after SIGINT:\n{log}"
    );
    assert!(!log.contains("SIGKILL"), "a process needed SIGKILL:\n{log}");

    let rec = etna_tests::payloads_by_channel(&recording, u64::MAX / 2_000_000);
    let states = rec
        .get("etna/hal/platform_state")
        .map(|v| v.len())
        .unwrap_or(0);
    assert!(
        states > 1000,
        "only {states} platform states recorded:\n{log}"
    );
    let full = etna_telemetry::read_recording(&recording).unwrap();
    assert!(full.complete, "recording lacks its footer after SIGINT");
    let leftovers = iceoryx_leftovers(&prefix);
    assert!(
        leftovers.is_empty(),
        "iceoryx2 resources left behind: {leftovers:?}"
    );
}
