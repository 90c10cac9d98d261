//! The recorder on a full disk (issue 16, item 4): the default graph in
//! realtime, its recording on a 3 MiB tmpfs (about 5 s of the default
//! graph; the logs and the report stay on the real disk). The recorder
//! says so clearly, counts every sample it could not write, the control
//! loops run on to the end of the mission (exit 0), and what was written
//! before the disk filled up stays readable.
//!
//! A file-size limit (`prlimit --fsize`) cannot stand in for the full disk:
//! it applies to the whole recorder process, whose iceoryx2 shared-memory
//! segments are files too, and they are refused first.

use etna_tests::{run_deploy, workspace};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The size of the tmpfs the recording goes to, bytes.
const LIMIT: u64 = 3 * 1024 * 1024;

/// A tmpfs mounted for the test, unmounted when dropped (also on failure).
struct SmallTmpfs(PathBuf);

impl SmallTmpfs {
    /// Mounts it at `at`, or says why it cannot (no root, no mount namespace rights).
    fn mount(at: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(at).map_err(|e| e.to_string())?;
        let out = Command::new("mount")
            .args([
                "-t",
                "tmpfs",
                "-o",
                &format!("size={LIMIT}"),
                "etna_full_disk",
            ])
            .arg(at)
            .output()
            .map_err(|e| format!("cannot run mount: {e}"))?;
        if out.status.success() {
            Ok(Self(at.to_path_buf()))
        } else {
            Err(String::from_utf8_lossy(&out.stderr).trim().to_string())
        }
    }
}

impl Drop for SmallTmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_is_a_clear_error_and_a_counted_loss_and_the_loops_run_on() {
    let _realtime = etna_tests::realtime_slot();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let disk = match SmallTmpfs::mount(&dir.path().join("small_disk")) {
        Ok(disk) => disk,
        Err(why) => {
            eprintln!("skipped: cannot mount a {LIMIT}-byte tmpfs ({why}); the test needs root");
            return;
        }
    };
    // The recording (only) on the small disk: etna-deploy and the report
    // find it at out/recording.mcap.
    std::fs::create_dir_all(&out).unwrap();
    std::os::unix::fs::symlink(disk.0.join("recording.mcap"), out.join("recording.mcap")).unwrap();
    let graph_path = workspace().join("deploy/graphs/sim.toml");

    let (status, log, leftovers) = run_deploy(
        &[
            "run",
            graph_path.to_str().unwrap(),
            "--duration",
            "12",
            "--no-cyclictest",
            "--progress",
            "off",
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
        Duration::from_secs(120),
    );
    assert!(status.success(), "the mission did not complete:\n{log}");
    assert!(
        leftovers.is_empty(),
        "iceoryx2 resources left: {leftovers:?}"
    );

    // A clear error, once, in the recorder's log.
    let recorder_log = std::fs::read_to_string(out.join("logs/recorder.log")).unwrap();
    assert_eq!(
        recorder_log
            .matches("recorder: error: cannot write")
            .count(),
        1,
        "{recorder_log}"
    );
    assert!(
        recorder_log.contains("No space left on device"),
        "{recorder_log}"
    );

    // The control loops ran the whole mission: the HAL completed, no RTC
    // process died, nothing restarted.
    assert!(log.contains("hal_sim exited with status 0"), "{log}");
    assert!(!log.contains("died"), "{log}");

    // A counted loss in the report.
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let row = report
        .lines()
        .find(|l| l.contains("recorder: samples not written"))
        .unwrap_or_else(|| panic!("no unwritten count in report.md:\n{report}"));
    let unwritten: u64 = row
        .rsplit('|')
        .nth(1)
        .unwrap()
        .trim()
        .parse()
        .unwrap_or_else(|e| panic!("{row}: {e}"));
    // Over half of the 12 s were past the limit, at several thousand samples a second.
    assert!(unwritten > 10_000, "{row}");

    // What was written before the limit is readable.
    let size = std::fs::metadata(out.join("recording.mcap")).unwrap().len();
    assert!(size <= LIMIT, "{size} bytes on a {LIMIT}-byte disk");
    let rec = etna_telemetry::read_recording(out.join("recording.mcap")).unwrap();
    assert!(!rec.complete);
    assert!(
        rec.messages.len() > 10_000,
        "{} messages readable",
        rec.messages.len()
    );
    eprintln!(
        "recorder_full_disk: {size} bytes written, {} messages readable, {unwritten} samples counted as not written",
        rec.messages.len()
    );
}
