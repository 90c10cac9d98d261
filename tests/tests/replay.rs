//! `etna-deploy replay` (issue 11, Build item 9): unchanged nodes replayed on
//! a recording reproduce its outputs bit for bit; changed EKF noise gives a
//! new recording and a comparison that shows the differences; recordings
//! that cannot be replayed are refused, naming what is missing.

use etna_telemetry::mcap_reader::read_recording;
use etna_telemetry::mcap_writer::McapRecorder;
use etna_tests::{run_deploy, workspace};
use std::path::{Path, PathBuf};
use std::time::Duration;

const TIMEOUT: Duration = Duration::from_secs(240);

/// Records 6 s of the figure-eight in process into `dir/source`.
fn record(dir: &Path) -> PathBuf {
    let out = dir.join("source");
    std::fs::create_dir_all(&out).unwrap();
    let (status, log, _) = run_deploy(
        &[
            "sim",
            "deploy/scenarios/figure_eight.toml",
            "--duration",
            "6",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        TIMEOUT,
    );
    assert!(status.success(), "recording run failed:\n{log}");
    out.join("recording.mcap")
}

fn replay(dir: &Path, name: &str, args: &[&str]) -> (std::process::ExitStatus, String, PathBuf) {
    let out = dir.join(name);
    std::fs::create_dir_all(&out).unwrap();
    let mut all = vec!["replay"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let (status, log, _) = run_deploy(&all, &out, TIMEOUT);
    (status, log, out)
}

fn comparison(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("comparison.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn topic<'a>(c: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    c["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["topic"] == name)
        .unwrap_or_else(|| panic!("no {name} in {c}"))
}

fn payloads(path: &Path, topic: &str) -> Vec<Vec<u8>> {
    read_recording(path)
        .unwrap()
        .on_topic(topic)
        .map(|m| m.payload.clone())
        .collect()
}

/// Copies `from` into `to` without the messages on `drop_topic`.
fn copy_without(from: &Path, to: &Path, drop_topic: &str) {
    let rec = read_recording(from).unwrap();
    let mut out = McapRecorder::create(to).unwrap();
    for (name, entries) in &rec.metadata {
        out.write_metadata(name, entries).unwrap();
    }
    let schema = r#"{"type":"object"}"#;
    let mut channels = std::collections::BTreeMap::new();
    for m in rec.messages.iter().filter(|m| m.topic != drop_topic) {
        let id = *channels
            .entry(m.topic.clone())
            .or_insert_with(|| out.add_channel(&m.topic, &m.schema_name, schema).unwrap());
        out.write(id, m.log_time_ns, m.publish_time_ns, &m.payload, m.sequence)
            .unwrap();
    }
    out.finish().unwrap();
}

#[test]
fn replaying_unchanged_nodes_reproduces_every_output_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let source = record(dir.path());
    let (status, log, out) = replay(
        dir.path(),
        "same",
        &[
            source.to_str().unwrap(),
            "--nodes",
            "ekf,lbmpc,planner",
            "--expect-identical",
        ],
    );
    assert!(status.success(), "replay differs or failed:\n{log}");
    let c = comparison(&out);
    for name in [
        "etna/obc/pose",
        "etna/obc/velocity_cmd",
        "etna/obc/tracking",
        "etna/obc/trajectory",
    ] {
        let t = topic(&c, name);
        let n = t["recorded"].as_u64().unwrap();
        assert!(n > 10, "{name}: {t}");
        assert_eq!(t["replayed"], n, "{name}: {t}");
        assert_eq!(t["identical"], n, "{name}: {t}");
        assert!(t["first_differing_tick"].is_null(), "{name}: {t}");
    }
    // The new recording holds the replayed outputs, byte for byte the
    // recorded ones, beside the recorded inputs.
    let replayed = out.join("recording.mcap");
    for name in [
        "etna/obc/pose",
        "etna/obc/velocity_cmd",
        "etna/hal/imu",
        "etna/hal/platform_state",
    ] {
        assert_eq!(payloads(&source, name), payloads(&replayed, name), "{name}");
    }
    assert!(std::fs::read_to_string(out.join("comparison.md"))
        .unwrap()
        .contains("bit for bit"));
}

#[test]
fn changed_ekf_noise_gives_a_new_recording_and_the_differences() {
    let dir = tempfile::tempdir().unwrap();
    let source = record(dir.path());
    let base =
        std::fs::read_to_string(workspace().join("deploy/scenarios/figure_eight.toml")).unwrap();
    let tuned = dir.path().join("tuned.toml");
    std::fs::write(&tuned, format!("{base}\n[estimator.vo]\nstd_scale = 3.0\n")).unwrap();
    let (status, log, out) = replay(
        dir.path(),
        "tuned",
        &[
            source.to_str().unwrap(),
            "--nodes",
            "ekf",
            "--scenario",
            tuned.to_str().unwrap(),
        ],
    );
    assert!(status.success(), "replay failed:\n{log}");
    assert!(log.contains("replay differs"), "{log}");
    let c = comparison(&out);
    let pose = topic(&c, "etna/obc/pose");
    let n = pose["recorded"].as_u64().unwrap();
    assert!(
        n > 10 && pose["replayed"] == n && pose["compared"] == n,
        "{pose}"
    );
    assert!(pose["identical"].as_u64().unwrap() < n, "{pose}");
    assert!(pose["first_differing_tick"].is_u64(), "{pose}");
    let covariance = pose["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["field"] == "covariance")
        .unwrap();
    assert!(
        covariance["max_abs"].as_f64().unwrap() > 0.0,
        "{covariance}"
    );
    assert!(covariance["rms"].as_f64().unwrap() > 0.0, "{covariance}");
    // The new recording has the replayed poses, not the recorded ones.
    let replayed = payloads(&out.join("recording.mcap"), "etna/obc/pose");
    assert_eq!(replayed.len() as u64, n);
    assert_ne!(replayed, payloads(&source, "etna/obc/pose"));
    // --expect-identical turns the difference into a failure.
    let (status, _, _) = replay(
        dir.path(),
        "tuned_strict",
        &[
            source.to_str().unwrap(),
            "--nodes",
            "ekf",
            "--scenario",
            tuned.to_str().unwrap(),
            "--expect-identical",
        ],
    );
    assert_eq!(status.code(), Some(1));
}

#[test]
fn recordings_that_cannot_be_replayed_are_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let source = record(dir.path());
    let src = source.to_str().unwrap();

    let no_imu = dir.path().join("no_imu.mcap");
    copy_without(&source, &no_imu, "etna/hal/imu");
    let (status, log, _) = replay(
        dir.path(),
        "no_imu",
        &[no_imu.to_str().unwrap(), "--nodes", "ekf"],
    );
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(log.contains("etna/hal/imu (needed by ekf)"), "{log}");

    let (status, log, _) = replay(dir.path(), "unknown", &[src, "--nodes", "ekf,kalman"]);
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(
        log.contains("unknown node `kalman`") && log.contains("lbmpc"),
        "{log}"
    );

    let (status, log, _) = replay(dir.path(), "hal", &[src, "--nodes", "hal_sim"]);
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(log.contains("unknown node `hal_sim`"), "{log}");

    let bytes = std::fs::read(&source).unwrap();
    let truncated = dir.path().join("truncated.mcap");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let (status, log, _) = replay(
        dir.path(),
        "truncated",
        &[truncated.to_str().unwrap(), "--nodes", "ekf"],
    );
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(log.contains("truncated.mcap: truncated recording"), "{log}");

    let garbage = dir.path().join("garbage.mcap");
    std::fs::write(&garbage, b"not an mcap at all").unwrap();
    let (status, log, _) = replay(
        dir.path(),
        "garbage",
        &[garbage.to_str().unwrap(), "--nodes", "ekf"],
    );
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(log.contains("garbage.mcap: not an MCAP file"), "{log}");

    // A recording without the stored scenario needs --scenario.
    let mut bare = read_recording(&source).unwrap();
    bare.metadata.clear();
    let no_scenario = dir.path().join("no_scenario.mcap");
    {
        let mut out = McapRecorder::create(&no_scenario).unwrap();
        let mut channels = std::collections::BTreeMap::new();
        for m in &bare.messages {
            let id = *channels.entry(m.topic.clone()).or_insert_with(|| {
                out.add_channel(&m.topic, &m.schema_name, r#"{"type":"object"}"#)
                    .unwrap()
            });
            out.write(id, m.log_time_ns, m.publish_time_ns, &m.payload, m.sequence)
                .unwrap();
        }
        out.finish().unwrap();
    }
    let (status, log, _) = replay(
        dir.path(),
        "no_scenario",
        &[no_scenario.to_str().unwrap(), "--nodes", "ekf"],
    );
    assert_eq!(status.code(), Some(2), "{log}");
    assert!(
        log.contains("holds no scenario") && log.contains("--scenario"),
        "{log}"
    );
    let (status, log, _) = replay(
        dir.path(),
        "with_scenario",
        &[
            no_scenario.to_str().unwrap(),
            "--nodes",
            "ekf",
            "--scenario",
            "deploy/scenarios/figure_eight.toml",
            "--expect-identical",
        ],
    );
    assert!(status.success(), "{log}");
}
