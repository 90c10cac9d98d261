//! The `etna-train` command: training, retraining with added drives, and the
//! refusal of unusable recordings.

use etna_train::synthetic_drive::{simulate, write_channel, write_recording, SyntheticDrive};
use etna_train::{read_trained_weights, LbmpcRecord};
use std::path::Path;
use std::process::{Command, Output};

fn etna_train(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_etna-train"))
        .args(args)
        .arg("--quiet")
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn trains_then_retrains_with_an_added_drive() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("drive1.mcap");
    let b = dir.path().join("drive4.mcap");
    write_recording(&a, &simulate(&SyntheticDrive::of_duration(30.0, 10.0, 1))).unwrap();
    write_recording(&b, &simulate(&SyntheticDrive::of_duration(20.0, 10.0, 4))).unwrap();
    let w1 = dir.path().join("w1.safetensors");
    let o = etna_train(&[path(&a), "--out", path(&w1), "--epochs", "3", "--seed", "9"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(dir.path().join("w1.learning_curve.png").is_file());
    let first = read_trained_weights(&w1).unwrap().1;
    assert_eq!(first.recordings, [a.canonicalize().unwrap()]);
    assert_eq!((first.max_epochs, first.seed), (3, 9));

    let w2 = dir.path().join("w2.safetensors");
    let o = etna_train(&["--add", path(&b), "--from", path(&w1), "--out", path(&w2)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let second = read_trained_weights(&w2).unwrap().1;
    assert_eq!(
        second.recordings,
        [a.canonicalize().unwrap(), b.canonicalize().unwrap()]
    );
    assert_eq!(
        (second.max_epochs, second.seed),
        (3, 9),
        "hyper-parameters carried over"
    );
    assert!(second.train_windows > first.train_windows);
}

fn refused(recording: &Path, out: &Path) -> String {
    let o = etna_train(&[path(recording), "--out", path(out), "--epochs", "1"]);
    assert!(!o.status.success(), "accepted {}", recording.display());
    assert!(!out.exists(), "wrote weights for {}", recording.display());
    stderr(&o)
}

#[test]
fn a_nan_row_is_refused_with_the_file_record_and_time() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("nan.mcap");
    let mut cycles = simulate(&SyntheticDrive::of_duration(20.0, 10.0, 2));
    cycles[57].cycle.telemetry[1] = f64::NAN;
    write_recording(&rec, &cycles).unwrap();
    let msg = refused(&rec, &dir.path().join("w.safetensors"));
    assert!(msg.contains("nan.mcap: "), "{msg}");
    assert!(msg.contains("record 57 (t = 5.700 s)"), "{msg}");
    assert!(
        msg.contains("NaN row: `telemetry`[1] is null (NaN or infinite when recorded)"),
        "{msg}"
    );
}

#[test]
fn a_recording_too_short_for_l_10_is_refused_with_its_length() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("short.mcap");
    write_recording(&rec, &simulate(&SyntheticDrive::of_duration(1.5, 10.0, 2))).unwrap();
    let msg = refused(&rec, &dir.path().join("w.safetensors"));
    assert!(msg.contains("short.mcap: too short for l = 10"), "{msg}");
    assert!(msg.contains("it has 15 cycles"), "{msg}");
    assert!(msg.contains("needs 20"), "{msg}");
}

#[test]
fn a_recording_without_the_lbmpc_channel_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("nlc_only.mcap");
    let cycles: Vec<LbmpcRecord> = simulate(&SyntheticDrive::of_duration(5.0, 10.0, 2));
    write_channel(&rec, "etna/obc/pose", &cycles).unwrap();
    let msg = refused(&rec, &dir.path().join("w.safetensors"));
    assert!(
        msg.contains("nlc_only.mcap: no etna/obc/lbmpc channel"),
        "{msg}"
    );
    assert!(msg.contains("etna/obc/pose"), "{msg}");
}

#[test]
fn nlc_mode_cycles_are_not_training_data() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("nlc.mcap");
    let mut cycles = simulate(&SyntheticDrive::of_duration(10.0, 10.0, 2));
    cycles.iter_mut().for_each(|c| c.mode = 0);
    write_recording(&rec, &cycles).unwrap();
    let msg = refused(&rec, &dir.path().join("w.safetensors"));
    assert!(msg.contains("100 without an MPC prediction"), "{msg}");
}
