//! Faults of the OBC side in a realtime run of the default graph (issue 16,
//! items 1, 2, 4 and 5): `kill -9` of each OBC process type in turn,
//! `SIGSTOP` of the planner for 2 s, then `kill -9` of the recorder. The
//! RTC side holds its safe state within two command periods of the last
//! command, every killed process is restarted and rejoins without
//! restarting the graph, tracking resumes, the recording continues in a
//! second segment that the report joins, and the run ends with exit 0 and
//! the incidents in `report.md`.

use etna_tests::{deploy_run_command, iceoryx_leftovers, unique_prefix, Guarded};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};

/// The velocity command's period in the default scenario (50 Hz), ticks.
const COMMAND_PERIOD_TICKS: u64 = 20;

/// Pids this test signalled; SIGCONT + SIGKILL on drop, so that nothing
/// stays stopped or running when an assertion fails.
#[derive(Default)]
struct Signalled(Vec<i32>);

impl Drop for Signalled {
    fn drop(&mut self) {
        for &pid in &self.0 {
            let _ = kill(Pid::from_raw(pid), Signal::SIGCONT);
            let _ = kill(Pid::from_raw(pid), Signal::SIGKILL);
        }
    }
}

/// The pid of the newest start of `name` in etna-deploy's log.
fn newest_pid(log: &str, name: &str) -> Option<i32> {
    let marker = format!("started {name} (pid ");
    log.lines()
        .rev()
        .filter_map(|l| l.split_once(&marker).map(|(_, rest)| rest))
        .find_map(|rest| rest.split(')').next()?.parse().ok())
}

/// Waits (bounded) until `cond` holds on the log; panics with it if not.
fn wait_for_log(path: &Path, what: &str, timeout: Duration, cond: impl Fn(&str) -> bool) -> String {
    let start = Instant::now();
    loop {
        let log = std::fs::read_to_string(path).unwrap_or_default();
        if cond(&log) {
            return log;
        }
        assert!(
            start.elapsed() < timeout,
            "{what} not seen within {timeout:?}:\n{log}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Sleeps until `at` after `t0`.
fn sleep_until(t0: Instant, at: Duration) {
    if let Some(d) = (t0 + at).checked_duration_since(Instant::now()) {
        std::thread::sleep(d);
    }
}

/// (tick, flags, sample) of every message on `topic`, by tick.
fn samples(rec: &etna_telemetry::mcap_reader::Recording, topic: &str) -> Vec<(u64, u64, Value)> {
    etna_tests::recorded_samples(rec, topic)
        .into_iter()
        .map(|r| (r.tick, r.flags, r.sample))
        .collect()
}

const SAFE_STATE: u64 = 1 << 2;
const STALE_INPUT: u64 = 1 << 3;

#[test]
fn killed_obc_processes_restart_and_the_rtc_side_holds_its_safe_state_meanwhile() {
    let _realtime = etna_tests::realtime_slot();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let log_path = dir.path().join("deploy.log");
    let prefix = unique_prefix("obc_faults");
    let cmd = deploy_run_command(Path::new("deploy/graphs/sim.toml"), "30", &out);
    let mut deploy = Guarded::spawn(cmd, &prefix, &log_path);
    let mut signalled = Signalled::default();

    wait_for_log(&log_path, "lbmpc ready", Duration::from_secs(60), |l| {
        l.contains("lbmpc ready")
    });
    let t0 = Instant::now();
    let started_before =
        |log: &str, name: &str| log.matches(&format!("started {name} (pid")).count();
    for (at_s, name) in [(6, "lbmpc"), (11, "planner"), (16, "ekf")] {
        sleep_until(t0, Duration::from_secs(at_s));
        let log = std::fs::read_to_string(&log_path).unwrap();
        let pid = newest_pid(&log, name).unwrap_or_else(|| panic!("no pid of {name}:\n{log}"));
        let starts = started_before(&log, name);
        signalled.0.push(pid);
        kill(Pid::from_raw(pid), Signal::SIGKILL).unwrap();
        // Restarted after its backoff (bounded wait).
        wait_for_log(
            &log_path,
            &format!("restart of {name}"),
            Duration::from_secs(10),
            |l| started_before(l, name) > starts,
        );
    }
    // The planner, stopped for 2 s: not dead, so not restarted.
    sleep_until(t0, Duration::from_secs(20));
    let planner = newest_pid(&std::fs::read_to_string(&log_path).unwrap(), "planner").unwrap();
    signalled.0.push(planner);
    kill(Pid::from_raw(planner), Signal::SIGSTOP).unwrap();
    std::thread::sleep(Duration::from_secs(2));
    kill(Pid::from_raw(planner), Signal::SIGCONT).unwrap();
    // The recorder, mid-run.
    sleep_until(t0, Duration::from_secs(24));
    let log = std::fs::read_to_string(&log_path).unwrap();
    let recorder = newest_pid(&log, "recorder").unwrap();
    let starts = started_before(&log, "recorder");
    signalled.0.push(recorder);
    kill(Pid::from_raw(recorder), Signal::SIGKILL).unwrap();
    wait_for_log(
        &log_path,
        "restart of the recorder",
        Duration::from_secs(10),
        |l| started_before(l, "recorder") > starts,
    );

    let status = deploy
        .wait_timeout(Duration::from_secs(60))
        .expect("etna-deploy did not end within 60 s of the faults");
    let log = std::fs::read_to_string(&log_path).unwrap();
    assert_eq!(status.code(), Some(0), "exit {status:?}:\n{log}");
    signalled.0.clear();

    // Three deaths, three restarts, in report.md as well.
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for name in ["lbmpc", "planner", "ekf", "recorder"] {
        assert!(
            report.contains(&format!("{name} (pid "))
                && report.contains("died (killed by SIGKILL)"),
            "death of {name} missing from report.md:\n{report}"
        );
        assert!(
            report.contains(&format!("{name} restarted (pid ")),
            "restart of {name} missing from report.md:\n{report}"
        );
    }
    assert!(!report.contains("no restart"), "{report}");

    // The recording: the killed recorder's file readable up to its last
    // chunk, the restarted one's finished, read as one.
    let rec = etna_telemetry::read_recording(out.join("recording.mcap")).unwrap();
    let segments: Vec<(bool, usize)> = rec
        .segments
        .iter()
        .map(|s| (s.complete, s.messages))
        .collect();
    assert_eq!(segments.len(), 2, "{segments:?}");
    assert!(!segments[0].0 && segments[0].1 > 100_000, "{segments:?}");
    assert!(
        segments[1].0,
        "the second segment lacks its footer: {segments:?}"
    );
    assert!(rec.complete);
    assert!(report.contains("recording segments"), "{report}");
    // What the recorder missed while it was down: the crash loses at most
    // the open chunk (1 s), the restart its backoff and start-up.
    let states = samples(&rec, "etna/hal/platform_state");
    let recorder_gap = states.windows(2).map(|w| w[1].0 - w[0].0).max().unwrap();
    assert!(
        recorder_gap > 100 && recorder_gap < 3000,
        "platform states missing over {recorder_gap} ticks around the recorder's crash"
    );

    // The velocity commands stop when lbmpc dies: the longest gap between
    // two of them is its death and restart.
    let commands = samples(&rec, "etna/obc/velocity_cmd");
    // The first long gap (the recorder's own comes later).
    let (last, next) = commands
        .windows(2)
        .map(|w| (w[0].0, w[1].0))
        .find(|(a, b)| b - a > 10 * COMMAND_PERIOD_TICKS)
        .expect("no gap in the velocity commands where lbmpc was down");

    // Wheels: every command after the watchdog's bound is a safe zero until
    // a fresh command arrives; the first safe one comes within two command
    // periods of the last command's stamp (plus the one-tick hop by which a
    // node's output reaches the next node).
    let wheels = samples(&rec, "etna/hal/wheel_cmd");
    let first_safe = wheels
        .iter()
        .find(|(t, f, _)| *t > last && f & (SAFE_STATE | STALE_INPUT) == SAFE_STATE | STALE_INPUT)
        .map(|(t, _, _)| *t)
        .expect("no safe wheel command after lbmpc died");
    let delay = first_safe - last;
    assert!(
        delay <= 2 * COMMAND_PERIOD_TICKS + 1,
        "wheels safe {delay} ticks after the last command (bound {})",
        2 * COMMAND_PERIOD_TICKS + 1
    );
    let held: Vec<&(u64, u64, Value)> = wheels
        .iter()
        .filter(|(t, _, _)| *t > first_safe && *t < next)
        .collect();
    assert!(
        held.len() as u64 > 5 * COMMAND_PERIOD_TICKS,
        "{} held ticks",
        held.len()
    );
    for (t, f, s) in &held {
        assert!(
            f & SAFE_STATE != 0,
            "wheel command at tick {t} not safe: {s}"
        );
        let speeds = s["speed"].as_array().unwrap();
        assert!(
            speeds.iter().all(|v| v.as_f64() == Some(0.0)),
            "wheel speed at tick {t} not zero: {s}"
        );
    }
    // Steering: held (unchanged setpoints, flagged) over the same ticks.
    let steering = samples(&rec, "etna/hal/steering_cmd");
    let steer_first = steering
        .iter()
        .find(|(t, f, _)| *t > last && f & SAFE_STATE != 0)
        .map(|(t, _, _)| *t)
        .expect("steering never held after lbmpc died");
    assert!(steer_first - last <= 2 * COMMAND_PERIOD_TICKS + 1);
    let held_angles: Vec<&Value> = steering
        .iter()
        .filter(|(t, _, _)| *t > steer_first && *t < next)
        .map(|(_, _, s)| &s["angle"])
        .collect();
    assert!(
        held_angles.windows(2).all(|w| w[0] == w[1]),
        "steering moved while holding"
    );

    // Tracking resumed after the restarts: live wheel commands at the end,
    // and the RMSE after the settling time close to a run without faults
    // (about 0.01 m on this machine).
    let live_at_end = wheels
        .iter()
        .rev()
        .take(2000)
        .filter(|(_, f, _)| f & SAFE_STATE == 0)
        .count();
    assert!(
        live_at_end > 1500,
        "{live_at_end} live wheel commands in the last 2 s"
    );
    let metrics: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let rmse = metrics["rmse_translation_m"]
        .as_f64()
        .unwrap_or_else(|| panic!("no RMSE in {metrics}"));
    assert!(rmse < 0.05, "tracking RMSE {rmse} m after the faults");

    eprintln!(
        "obc_faults: last command at tick {last}, wheels safe after {delay} ticks, steering held \
         after {} ticks, {} ticks held until the restarted lbmpc's first command (tick {next}); \
         tracking RMSE after the settling time {rmse:.4} m; recorder crash: segments {segments:?}, \
         {recorder_gap} ticks of platform state not recorded",
        steer_first - last,
        held.len()
    );
    let leftovers = iceoryx_leftovers(&prefix);
    assert!(
        leftovers.is_empty(),
        "iceoryx2 resources left: {leftovers:?}"
    );
}
