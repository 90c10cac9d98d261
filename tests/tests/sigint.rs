//! SIGINT to etna-deploy mid-run: every process stops on SIGTERM within its
//! stop timeout (nobody needs SIGKILL), the recording is complete and
//! readable, and no iceoryx2 resources are left behind.

use etna_tests::{bin, iceoryx_leftovers, unique_prefix, workspace, Guarded};
use nix::sys::signal::Signal;
use std::process::Command;
use std::time::{Duration, Instant};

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
