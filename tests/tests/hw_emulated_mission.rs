//! The default mission through EtherCAT frames (issue 15): the
//! figure-of-eight on `deploy/graphs/hw_emulated.toml`, where hal_ethercat
//! drives the LRU2's eight drives over a veth pair and `ethercat_emulator`
//! answers as them, their axes moved by hal_sim's simulator and its IMU,
//! VO and ground truth published as off-bus sensors, against the same
//! mission on `deploy/graphs/sim.toml` in the same test. Realtime, 10 s
//! each, scored after 3 s.
//!
//! It shows: the graph runs to its end with exit 0; the tracking RMSE is
//! within 2× sim.toml's (or 5 mm, whichever is larger: sim.toml's own
//! realtime RMSE varies between 1.2 and 4.4 mm from run to run on these
//! machines); no sample is lost (the recorder's per-channel sequence
//! numbers have no gap, and the HAL published a platform state at every
//! tick, none of them flagged FAULT); the EKF's sensors came through the
//! adapter at their rates; and the emulator removed its veth pair.
//!
//! It needs root and iproute2 (the emulator makes the veth pair); without
//! them it says why and passes without running.

use etna_contracts::flags;
use etna_tests::{graph_scored_after_3_s, read_metrics, recorded_samples, unique_prefix, Guarded};
use std::path::Path;
use std::time::Duration;

const DURATION_S: &str = "10";
/// The fixed names of hw_emulated.toml's veth pair.
const ADAPTER_END: &str = "etna-ecat-m";

/// Why this machine cannot make a network namespace and a veth pair (what
/// `VethRing` needs), if it cannot: the veth tests skip on that alone, so
/// that an emulator or adapter that fails to start fails them.
pub(crate) fn cannot_make_netns_and_veth() -> Option<String> {
    let probe = format!("etnaprobens{}", std::process::id() % 100_000);
    if let Err(why) = etna_hal_ethercat::veth_ring::ip(&["netns", "add", &probe]) {
        return Some(why);
    }
    let _ = etna_hal_ethercat::veth_ring::ip(&["netns", "del", &probe]);
    cannot_make_veth()
}

/// Why this machine cannot make a veth pair, if it cannot.
fn cannot_make_veth() -> Option<String> {
    let probe = format!("etnaprobe{}", std::process::id() % 100_000);
    let made = etna_hal_ethercat::veth_ring::ip(&[
        "link",
        "add",
        &probe,
        "type",
        "veth",
        "peer",
        "name",
        &format!("{probe}p"),
    ]);
    let _ = etna_hal_ethercat::veth_ring::ip(&["link", "del", &probe]);
    made.err()
}

/// Runs `graph` for [`DURATION_S`]; its metrics and the recording's path.
fn run(graph: &Path, out: &Path, tag: &str) -> (serde_json::Value, String) {
    let log = out.with_extension("log");
    let prefix = unique_prefix(tag);
    let cmd = etna_tests::deploy_run_command(graph, DURATION_S, out);
    let mut g = Guarded::spawn(cmd, &prefix, &log);
    let status = g
        .wait_timeout(Duration::from_secs(120))
        .unwrap_or_else(|| panic!("{tag}: etna-deploy did not finish within 120 s"));
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{tag} failed:\n{text}");
    (read_metrics(out), text)
}

#[test]
fn the_figure_of_eight_through_ethercat_frames_tracks_as_on_hal_sim_and_loses_nothing() {
    let _realtime = etna_tests::realtime_slot();
    if let Some(why) = cannot_make_veth() {
        eprintln!("hw_emulated mission skipped: no veth pair here ({why})");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let sim_graph = graph_scored_after_3_s(dir.path(), "sim");
    let hw_graph = graph_scored_after_3_s(dir.path(), "hw_emulated");
    let (sim, _) = run(&sim_graph, &dir.path().join("sim"), "hw_sim");
    let out = dir.path().join("hw");
    let (hw, deploy_log) = run(&hw_graph, &out, "hw_emu");

    let hal_log = std::fs::read_to_string(out.join("logs/hal_ethercat.log")).unwrap();
    assert!(
        !hal_log.contains("safe state after a hardware error"),
        "the drives went to their safe state:\n{hal_log}"
    );
    let rmse = |m: &serde_json::Value| m["rmse_translation_m"].as_f64().unwrap();
    let (rmse_sim, rmse_hw) = (rmse(&sim), rmse(&hw));
    assert!(hw["samples"].as_u64().unwrap() > 300, "{hw}");
    let bound = (2.0 * rmse_sim).max(0.005);
    assert!(
        rmse_hw <= bound,
        "RMSE through EtherCAT {rmse_hw:.4} m, on hal_sim {rmse_sim:.4} m (bound {bound:.4} m)"
    );

    let recording = out.join("recording.mcap");
    let losses = etna_deploy::run_report::recorder_losses(&recording).unwrap();
    let lost: Vec<_> = losses.iter().filter(|(_, (_, l))| *l > 0).collect();
    assert!(lost.is_empty(), "samples lost: {lost:?}");
    let rec = etna_telemetry::read_recording(&recording).unwrap();
    let states = recorded_samples(&rec, "etna/hal/platform_state");
    assert!(states.len() > 9_000, "{} platform states", states.len());
    for w in states.windows(2) {
        assert_eq!(w[1].tick, w[0].tick + 1, "a HAL tick without a state");
    }
    let faulted = states
        .iter()
        .filter(|s| s.flags & u64::from(flags::FAULT) != 0);
    assert_eq!(faulted.count(), 0, "platform states flagged FAULT");
    // The EKF's sensors, through etna/sensors/* and the adapter: IMU at
    // 100 Hz, ground truth at 60 Hz, VO at 14 Hz (figure_eight.toml).
    let seconds = states.len() as f64 / 1000.0;
    for (topic, rate_hz) in [
        ("etna/hal/imu", 100.0),
        ("etna/hal/ground_truth", 60.0),
        ("etna/hal/vo", 14.0),
    ] {
        let n = recorded_samples(&rec, topic).len() as f64;
        assert!(
            n >= 0.9 * rate_hz * seconds,
            "{topic}: {n} samples in {seconds:.1} s, expected {rate_hz} Hz"
        );
    }
    assert!(
        !Path::new("/sys/class/net").join(ADAPTER_END).exists(),
        "the emulator left its veth pair behind:\n{deploy_log}"
    );
    let emulator_log = std::fs::read_to_string(out.join("logs/ethercat_emulator.log")).unwrap();
    eprintln!(
        "hw_emulated: RMSE {rmse_hw:.4} m through EtherCAT, {rmse_sim:.4} m on hal_sim; \
         {} platform states, 0 lost on {} channels; {}",
        states.len(),
        losses.len(),
        emulator_log.lines().last().unwrap_or("")
    );
}
