//! The physics simulator through the composed graph (in-process, lockstep):
//! the PEL slope drive's slip metrics against Eq. (4.2) with Table 4.1
//! (issue 3, "Simulator realism, as scenario metrics").

use etna_tests::run_deploy;
use std::time::Duration;

#[test]
fn pel_slope_drive_slip_follows_eq_4_2_on_average_and_leaves_a_nonlinear_residual() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pel");
    std::fs::create_dir_all(&out).unwrap();
    let out_s = out.to_str().unwrap().to_string();
    let (status, log, _) = run_deploy(
        &[
            "sim",
            "deploy/scenarios/pel_slope_drive.toml",
            "--out",
            &out_s,
        ],
        &out,
        Duration::from_secs(240),
    );
    assert!(status.success(), "in-process physics run failed:\n{log}");
    let text = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let slip = &m["slip"];
    let num = |k: &str| {
        slip[k]
            .as_f64()
            .unwrap_or_else(|| panic!("metrics.json lacks slip.{k}: {text}"))
    };
    println!("{}", serde_json::to_string_pretty(slip).unwrap());
    // Both terrain classes were driven for a few seconds at 60 Hz ground truth.
    assert!(
        num("flat_samples") > 120.0 && num("slope_samples") > 300.0,
        "{slip}"
    );
    // Flat loose soil: v_x⃗,slip ≈ p2 ν.
    assert!((num("flat_ratio") - 1.0).abs() < 0.2, "flat: {slip}");
    // On the 15° slope the rover slips downhill, and both slip components
    // are within 20 % of Eq. (4.2) with Table 4.1.
    assert!(num("slope_downhill_slip_m_s") > 0.0, "downhill: {slip}");
    assert!(num("slope_lateral_relative_error") < 0.2, "lateral: {slip}");
    assert!(
        num("slope_longitudinal_relative_error") < 0.2,
        "longitudinal: {slip}"
    );
    // The best linear six-parameter fit does not explain the slip exactly.
    let ratio = num("fit_residual_ratio");
    assert!(
        ratio > 0.02 && ratio < 1.0,
        "residual ratio {ratio}: {slip}"
    );
    // The controller ran on the physics core and stayed near its line
    // (the error is mostly along-track lag from the standing start and the slip).
    assert!(m["rmse_body_y_m"].as_f64().unwrap() < 0.1, "{m}");
}
