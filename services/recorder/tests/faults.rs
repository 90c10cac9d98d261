//! The recorder's fault count (`Diag.faults`, report.md's faults column):
//! sequence gaps, invalid samples and samples it could not write.

use etna_contracts::{PlatformState, Sample};
use etna_recorder::RecordingSink;
use etna_runtime::{SampleVisitor, Topic};

/// A recording file of its own in the temporary folder, removed on drop.
struct TempFile(std::path::PathBuf);

impl TempFile {
    fn new(test: &str) -> Self {
        Self(std::env::temp_dir().join(format!(
            "etna_recorder_faults_{}_{test}.mcap",
            std::process::id()
        )))
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn state(seq: u64, wheel_speed: f64) -> PlatformState {
    let mut s = PlatformState::zeroed();
    s.header.seq = seq;
    s.header.tick = seq;
    s.header.stamp_ns = seq * 1_000_000;
    s.header.flags = etna_contracts::flags::VALID;
    s.wheel_speed[0] = wheel_speed;
    s
}

#[test]
fn a_complete_valid_recording_has_no_faults() {
    let file = TempFile::new("complete");
    let mut sink = RecordingSink::create(&file.0).unwrap();
    for seq in 1..=5 {
        sink.visit(Topic::platform_state, &state(seq, 0.1));
    }
    assert_eq!(sink.faults(), 0);
    sink.finish().unwrap();
}

#[test]
fn lost_and_invalid_samples_are_faults() {
    let file = TempFile::new("gaps");
    let mut sink = RecordingSink::create(&file.0).unwrap();
    // Sequence 3 and 4 never came; 6 carries a NaN.
    for (seq, speed) in [(1, 0.1), (2, 0.1), (5, 0.1), (6, f64::NAN)] {
        sink.visit(Topic::platform_state, &state(seq, speed));
    }
    assert_eq!((sink.total_lost(), sink.total_invalid()), (2, 1));
    assert_eq!(sink.faults(), 3);
}

/// Set in the child process of
/// [`samples_that_could_not_be_written_are_faults`].
const CHILD_ENV: &str = "ETNA_RECORDER_FAULTS_CHILD";

/// The child: under a file-size limit (SIGXFSZ ignored, so a write beyond
/// it fails with EFBIG, as the recorder's own does) it records until writes
/// fail; the failures are its faults. Without [`CHILD_ENV`] it does nothing.
#[test]
#[ignore = "run by samples_that_could_not_be_written_are_faults under a file-size limit"]
fn child_records_beyond_a_file_size_limit() {
    if std::env::var_os(CHILD_ENV).is_none() {
        return;
    }
    let file = TempFile::new("limited");
    let mut sink = RecordingSink::create(&file.0).unwrap();
    let mut seq = 0;
    while sink.write_errors() == 0 && seq < 2_000_000 {
        seq += 1;
        sink.visit(Topic::platform_state, &state(seq, seq as f64 * 1e-3));
    }
    assert!(
        sink.write_errors() > 0,
        "no write failed after {seq} samples"
    );
    for _ in 0..10 {
        seq += 1;
        sink.visit(Topic::platform_state, &state(seq, 0.1));
    }
    assert_eq!(sink.total_lost() + sink.total_invalid(), 0);
    assert!(sink.faults() > 0);
    assert_eq!(sink.faults(), sink.write_errors());
    println!("child: {} write errors", sink.write_errors());
}

#[test]
fn samples_that_could_not_be_written_are_faults() {
    let exe = std::env::current_exe().unwrap();
    // A file-size limit of 256 KiB (ulimit -f counts 512-byte blocks in sh).
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg("trap '' XFSZ; ulimit -f 512 && exec \"$0\" \"$@\"")
        .arg(&exe)
        .args([
            "child_records_beyond_a_file_size_limit",
            "--exact",
            "--ignored",
            "--nocapture",
        ])
        .env(CHILD_ENV, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "child failed: {stdout}\n{stderr}");
    assert!(
        stdout.contains("write errors"),
        "the child did not run: {stdout}"
    );
}
