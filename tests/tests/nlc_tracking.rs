//! §4.2.2: the NLC tracks the figure-of-eight at 0.3 m/s; on the kinematic
//! simulator the translational RMSE after the first 20 s is ≤ 2 cm.

use etna_tests::run_deploy;
use std::time::Duration;

#[test]
fn nlc_tracks_the_figure_of_eight_within_2_cm() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap().to_string();
    let (status, log, _) = run_deploy(
        &["sim", "deploy/scenarios/figure_eight.toml", "--out", &out],
        dir.path(),
        Duration::from_secs(300),
    );
    assert!(status.success(), "in-process run failed:\n{log}");
    let text = std::fs::read_to_string(dir.path().join("metrics.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rmse = m["rmse_translation_m"].as_f64().unwrap();
    let samples = m["samples"].as_u64().unwrap();
    assert_eq!(m["settling_time_s"].as_f64().unwrap(), 20.0);
    // 40 s of ground truth at 60 Hz after settling.
    assert!(samples >= 2390, "only {samples} samples evaluated");
    assert!(rmse <= 0.02, "translational RMSE {rmse} m > 2 cm");
    assert!(
        rmse > 0.0,
        "a zero error means the metric compared the trajectory with itself"
    );
    for png in ["tracking_path.png", "tracking_error.png"] {
        let len = std::fs::metadata(dir.path().join(png))
            .map(|m| m.len())
            .unwrap_or(0);
        assert!(len > 5_000, "{png} missing or empty");
    }
}
