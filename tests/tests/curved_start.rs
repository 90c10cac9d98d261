//! Pre-steering and reference time scaling (`[controller] pre_steering`,
//! `reference_time_scaling`, departures from the thesis): on a trajectory
//! that starts on a curve the reference waits while Remark 1 holds the
//! wheels, so the NLC no longer has to recover a lag it cannot see coming.
//! In-process, lockstep: the run is deterministic.

use etna_tests::{run_deploy, workspace};
use std::time::Duration;

/// Peak and RMS translational error of `deploy/scenarios/arc_start.toml`,
/// with the two options set to `enabled`.
fn arc_start_errors(enabled: bool) -> (f64, f64) {
    let dir = tempfile::tempdir().unwrap();
    let scenario = std::fs::read_to_string(workspace().join("deploy/scenarios/arc_start.toml"))
        .unwrap()
        .replace(
            "../trajectories/arc_start.csv",
            workspace()
                .join("deploy/trajectories/arc_start.csv")
                .to_str()
                .unwrap(),
        )
        .replace("pre_steering = true", &format!("pre_steering = {enabled}"))
        .replace(
            "reference_time_scaling = true",
            &format!("reference_time_scaling = {enabled}"),
        );
    let path = dir.path().join("arc_start.toml");
    std::fs::write(&path, scenario).unwrap();
    let out = dir.path().join("out");
    let (status, log, _) = run_deploy(
        &[
            "sim",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        dir.path(),
        Duration::from_secs(300),
    );
    assert!(status.success(), "in-process run failed:\n{log}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(m["samples"].as_u64().unwrap() > 1000, "{m}");
    (
        m["max_translation_error_m"].as_f64().unwrap(),
        m["rmse_translation_m"].as_f64().unwrap(),
    )
}

/// Measured (kinematic simulator, seed 1): peak 0.266 m and RMSE 0.142 m
/// without the options, 0.041 m and 0.022 m with them.
const PEAK_OFF_AT_LEAST: f64 = 0.2;
const PEAK_ON_AT_MOST: f64 = 0.08;
const RMSE_ON_AT_MOST: f64 = 0.04;

#[test]
fn pre_steering_and_time_scaling_remove_the_lag_of_a_curved_start() {
    let (peak_off, rmse_off) = arc_start_errors(false);
    let (peak_on, rmse_on) = arc_start_errors(true);
    eprintln!(
        "arc start: peak {peak_off:.4} -> {peak_on:.4} m, RMSE {rmse_off:.4} -> {rmse_on:.4} m"
    );
    // Thesis behaviour: the reference runs on while the steering turns.
    assert!(
        peak_off > PEAK_OFF_AT_LEAST,
        "peak without the options {peak_off} m"
    );
    assert!(
        peak_on < PEAK_ON_AT_MOST,
        "peak with the options {peak_on} m"
    );
    assert!(
        rmse_on < RMSE_ON_AT_MOST,
        "RMSE with the options {rmse_on} m"
    );
    assert!(
        rmse_on > 0.0,
        "a zero error means the metric compared the trajectory with itself"
    );
}
