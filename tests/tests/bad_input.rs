//! Bad input is refused before anything starts, with file:line and reason.

use etna_tests::{
    bin, iceoryx_leftovers, remove_iceoryx_files, run_deploy, unique_prefix, workspace,
};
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
        assert_refused("rtc_loops", &["--hosts", hosts, "--clock", "lockstep"], reason);
    }
}

/// Runs `binary` with `args` from the workspace root, under an iceoryx2
/// prefix of its own, and checks that it exits with the bad-input code (2),
/// its stderr naming `reason`, and that it created no iceoryx2 resource.
fn assert_refused(binary: &str, args: &[&str], reason: &str) {
    let prefix = unique_prefix(binary);
    let out = Command::new(bin(binary))
        .args(args)
        .env(etna_runtime::ipc::PREFIX_ENV, &prefix)
        .current_dir(workspace())
        .output()
        .unwrap();
    let leftovers = iceoryx_leftovers(&prefix);
    remove_iceoryx_files(&prefix);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{binary} {args:?}: {stderr}");
    assert!(stderr.contains(reason), "{binary} {args:?}: {stderr}");
    assert!(
        leftovers.is_empty(),
        "{binary} {args:?} created iceoryx2 resources before refusing: {leftovers:?}"
    );
}

#[test]
fn etna_link_refuses_bad_arguments_naming_them_before_it_opens_anything() {
    let base = [
        "--host",
        "rtc",
        "--listen",
        "tcp/127.0.0.1:7999",
        "--allow",
        "etna/hal/platform_state",
    ];
    for (extra, reason) in [
        (
            &["--notify-arrivals", "etna/hal/platform_state"][..],
            "--notify-arrivals etna/hal/platform_state is also an --allow or --wake-on service",
        ),
        (
            &[
                "--wake-on",
                "etna/hal/tick",
                "--notify-arrivals",
                "etna/hal/tick",
            ][..],
            "--notify-arrivals etna/hal/tick is also an --allow or --wake-on service",
        ),
        (&["--notify-arrivals", ""][..], "`` is not a service name"),
        (&["--wake-on", ""][..], "`` is not a service name"),
    ] {
        assert_refused("etna-link", &[&base[..], extra].concat(), reason);
    }
}

/// The whole-body tracking mode's end-effector trajectory (§3.3) is checked
/// at load: unreachable, non-finite or too fast is refused with file:line
/// and the key, before anything runs.
#[test]
fn an_unreachable_non_finite_or_too_fast_end_effector_trajectory_is_refused_at_load() {
    let original =
        std::fs::read_to_string(workspace().join("deploy/scenarios/exp3_7_wbt_torque.toml"))
            .unwrap()
            .replace(
                "\"../../config/",
                &format!("\"{}/config/", workspace().display()),
            );
    // (key replaced, its new line, the line the error names, the reason):
    // `max_speed` is not in the file, so the `[arm]` table is named.
    let amplitude_z = "amplitude = [0.1, 0.4, 0.3, 0.1, 0.0, 0.0]";
    let amplitude_nan = "amplitude = [0.1, nan, 0.0, 0.1, 0.0, 0.0]";
    let fast = "period_s = [1.0, 20.0, 20.0, 20.0, 20.0, 20.0]";
    for (key, line, named, reason) in [
        (
            "amplitude",
            amplitude_z,
            amplitude_z,
            "beyond the reachable 0.4 m in z",
        ),
        ("amplitude", amplitude_nan, amplitude_nan, "must be finite"),
        ("period_s", fast, "[arm]", "above max_speed 0.5 m/s"),
    ] {
        let text: String = original
            .lines()
            .map(|l| {
                if l.starts_with(&format!("{key} = ")) {
                    line.to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, &text).unwrap();
        let out = dir.path().join("out");
        let (status, log, _) = run_deploy(
            &[
                "sim",
                path.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            dir.path(),
            Duration::from_secs(60),
        );
        assert_eq!(status.code(), Some(2), "{line}: {log}");
        let at = text.lines().position(|l| l == named).unwrap() + 1;
        assert!(
            log.contains(&format!("bad.toml:{at}")) && log.contains(reason),
            "{line}: no bad.toml:{at} / {reason:?} in {log}"
        );
        assert!(!out.join("metrics.json").exists(), "nothing ran");
    }
}
