//! Bad input is refused before anything starts, with file:line and reason.

use etna_tests::{bin, run_deploy, workspace};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn graph_text() -> String {
    std::fs::read_to_string(workspace().join("deploy/graphs/sim.toml")).unwrap()
}

/// Writes a variant of the default graph next to the real binaries' names
/// and returns `etna-deploy check`'s (exit code, stderr).
fn check(dir: &Path, text: &str) -> (i32, String) {
    let path = dir.join("graph.toml");
    std::fs::write(&path, text).unwrap();
    let out = Command::new(bin("etna-deploy"))
        .arg("check")
        .arg(&path)
        .current_dir(workspace())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).to_string() + &String::from_utf8_lossy(&out.stdout),
    )
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines()
        .position(|l| l.contains(needle))
        .expect("needle in graph")
        + 1
}

#[test]
fn graph_with_an_unknown_key_is_refused_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let text = graph_text().replacen("side = \"rtc\"", "side = \"rtc\"\nsched_deadline = 3", 1);
    let (code, err) = check(dir.path(), &text);
    assert_eq!(code, 2, "{err}");
    let line = line_of(&text, "sched_deadline");
    assert!(
        err.contains(&format!("graph.toml:{line}")),
        "no file:line {line} in: {err}"
    );
    assert!(err.contains("sched_deadline"), "key not named: {err}");
}

#[test]
fn graph_with_a_dependency_cycle_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    // The recorder depends on the HAL, which depends on the recorder.
    let text = graph_text().replacen(
        "side = \"tool\"",
        "side = \"tool\"\ndepends_on = [\"hal_sim\"]",
        1,
    );
    let (code, err) = check(dir.path(), &text);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cycle"), "{err}");
    assert!(
        err.contains("recorder") && err.contains("hal_sim"),
        "cycle members not named: {err}"
    );
    assert!(err.contains("graph.toml:"), "no file:line: {err}");
}

#[test]
fn graph_with_a_missing_binary_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = graph_text().replacen(
        "binary = \"planner\"",
        "binary = \"planner_that_does_not_exist\"",
        1,
    );
    let (code, err) = check(dir.path(), &text);
    assert_eq!(code, 2, "{err}");
    let line = line_of(&text, "planner_that_does_not_exist");
    assert!(err.contains("planner_that_does_not_exist"), "{err}");
    assert!(
        err.contains(&format!("graph.toml:{line}")),
        "no file:line {line} in: {err}"
    );
}

fn refused_trajectory(csv: &str, expected_line: usize, reason: &str) {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("bad.csv");
    std::fs::write(&traj, csv).unwrap();
    let out = dir.path().join("out");
    let (status, log, leftovers) = run_deploy(
        &[
            "run",
            "deploy/graphs/sim.toml",
            "--clock",
            "lockstep",
            "--duration",
            "2",
            "--trajectory",
            traj.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-cyclictest",
        ],
        dir.path(),
        Duration::from_secs(60),
    );
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(
        log.contains(&format!("bad.csv:{expected_line}")),
        "no file:line {expected_line} in: {log}"
    );
    assert!(
        log.to_lowercase().contains(reason),
        "reason `{reason}` missing in: {log}"
    );
    // Nothing started: no process logs, no recording, no iceoryx2 resources.
    assert!(
        !out.join("recording.mcap").exists(),
        "a recording was started"
    );
    assert!(!out.join("logs").exists(), "processes were started");
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn trajectory_with_nan_is_refused_before_start() {
    refused_trajectory("t,x,y,theta\n0,0,0,0\n1,0.1,0,0\n2,NaN,0,0\n", 4, "nan");
}

#[test]
fn trajectory_with_non_monotonic_time_is_refused_before_start() {
    refused_trajectory("t,x,y,theta\n0,0,0,0\n1,0.1,0,0\n0.5,0.2,0,0\n", 4, "time");
}

#[test]
fn trajectory_with_a_jump_beyond_the_velocity_limits_is_refused_before_start() {
    refused_trajectory("t,x,y,theta\n0,0,0,0\n1,0.1,0,0\n2,5.0,0,0\n", 4, "speed");
}

/// `rtc_loops` refuses loops it cannot host, and a loop listed twice, before
/// it creates any iceoryx2 resource.
#[test]
fn rtc_loops_refuses_unknown_and_repeated_loops() {
    for (hosts, reason) in [
        (
            "steering_position_loop,wheel_loop",
            "unknown RTC loop `wheel_loop` (expected one of steering_position_loop, wheel_torque_interface, arm_torque_loop)",
        ),
        (
            "arm_torque_loop,arm_torque_loop",
            "`arm_torque_loop` is listed twice",
        ),
    ] {
        let out = Command::new(bin("rtc_loops"))
            .args(["--hosts", hosts, "--clock", "lockstep"])
            .current_dir(workspace())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--hosts {hosts}: {stderr}");
        assert!(stderr.contains(reason), "--hosts {hosts}: {stderr}");
    }
}
