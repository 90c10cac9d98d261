//! Two graphs started on the same iceoryx2 prefix: the second is refused
//! before it starts anything, with a message naming the prefix and the
//! running graph, and the first runs on untouched to a clean end.

use etna_tests::{bin, unique_prefix, workspace, Guarded};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Starts `etna-deploy run` of the default graph for `duration` s into
/// `out` on `prefix`, waits for it (bounded) and returns (exit code, output).
/// Not a [`Guarded`]: dropping one removes the prefix's files, which belong
/// to the graph that runs.
fn second_run(prefix: &str, out: &Path, log: &Path) -> (Option<i32>, String) {
    let file = std::fs::File::create(log).unwrap();
    let mut child = Command::new(bin("etna-deploy"))
        .args([
            "run",
            "deploy/graphs/sim.toml",
            "--duration",
            "3",
            "--no-cyclictest",
        ])
        .args(["--progress", "off", "--out"])
        .arg(out)
        .env("ETNA_IPC_PREFIX", prefix)
        .current_dir(workspace())
        .stdin(Stdio::null())
        .stdout(file.try_clone().unwrap())
        .stderr(file)
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "the second graph did not end within 60 s:\n{}",
                std::fs::read_to_string(log).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    (status.code(), std::fs::read_to_string(log).unwrap())
}

#[test]
fn a_second_graph_on_the_prefix_of_a_running_one_is_refused_and_the_first_completes() {
    let _realtime = etna_tests::realtime_slot();
    let dir = tempfile::tempdir().unwrap();
    let (first_out, second_out) = (dir.path().join("first"), dir.path().join("second"));
    let prefix = unique_prefix("twice");
    let first_log = dir.path().join("first.log");
    let mut cmd = Command::new(bin("etna-deploy"));
    cmd.args([
        "run",
        "deploy/graphs/sim.toml",
        "--duration",
        "5",
        "--no-cyclictest",
    ])
    .args(["--progress", "off", "--out"])
    .arg(&first_out)
    .current_dir(workspace());
    let mut first = Guarded::spawn(cmd, &prefix, &first_log);

    // Once the last process of the first graph has started, it runs.
    let start = Instant::now();
    while !std::fs::read_to_string(&first_log)
        .unwrap_or_default()
        .contains("started lbmpc")
    {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the first graph did not start within 60 s:\n{}",
            std::fs::read_to_string(&first_log).unwrap_or_default()
        );
        std::thread::sleep(Duration::from_millis(50));
    }

    let (code, text) = second_run(&prefix, &second_out, &dir.path().join("second.log"));
    assert_eq!(code, Some(1), "{text}");
    for part in [
        format!("another etna graph is running on iceoryx2 prefix `{prefix}`"),
        "etna/diag/".to_string(),
        "this graph was not started".to_string(),
        "ETNA_IPC_PREFIX".to_string(),
    ] {
        assert!(text.contains(&part), "`{part}` missing in:\n{text}");
    }
    assert!(
        !text.contains("[etna-deploy] started "),
        "the second graph started something:\n{text}"
    );
    assert!(
        !second_out.join("logs").exists() && !second_out.join("report.md").exists(),
        "the refused graph wrote output"
    );

    let status = first
        .wait_timeout(Duration::from_secs(60))
        .expect("the first graph did not end within 60 s");
    let text = std::fs::read_to_string(&first_log).unwrap();
    assert!(status.success(), "the first graph failed:\n{text}");
    assert!(
        !text.contains("died unexpectedly") && !text.contains("not ready"),
        "{text}"
    );
    // It ran its whole 5 s (5000 ticks) and recorded to the end.
    let recording = first_out.join("recording.mcap");
    let states = etna_tests::payloads_by_channel(&recording, u64::MAX / 2_000_000)
        .remove("etna/hal/platform_state")
        .unwrap_or_default();
    let last_tick = states
        .iter()
        .map(|(_, p)| {
            let s: serde_json::Value = serde_json::from_slice(p).unwrap();
            s["header"]["tick"].as_u64().unwrap()
        })
        .max();
    assert!(
        last_tick >= Some(5000),
        "last recorded tick {last_tick:?} ({} states):\n{text}",
        states.len()
    );
    assert!(etna_telemetry::read_recording(&recording).unwrap().complete);
}
