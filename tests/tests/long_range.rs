//! The long-range drive on the etna site (issue 11, Build item 10, §4.1.3,
//! Fig. 4.4–4.6), physics simulator, in its CI variant
//! `etna_long_range_short.toml` (one 95 m lap with 20 m of loosened soil;
//! the full 926 m drive is `etna_long_range.toml`, same properties):
//!
//! - the final distance error of slip-aware WO is ≤ 30 % of plain WO's;
//! - online adaption raises p2 on the loosened patch and lowers it after;
//! - the pose EKF's final position error is ≤ 1 % of the distance.
//!
//! Then the same report through a replay of the estimator.

use etna_tests::run_deploy;
use std::time::Duration;

#[test]
fn slip_aware_wo_beats_plain_wo_and_the_adaption_follows_the_loosened_soil() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("long_range");
    std::fs::create_dir_all(&out).unwrap();
    let (status, log, _) = run_deploy(
        &[
            "sim",
            "deploy/scenarios/etna_long_range_short.toml",
            "--out",
            out.to_str().unwrap(),
        ],
        &out,
        Duration::from_secs(400),
    );
    assert!(status.success(), "long-range run failed:\n{log}");
    let text = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let d = &m["odometry_distance"];
    println!("{}", serde_json::to_string_pretty(d).unwrap());
    let num = |k: &str| d[k].as_f64().unwrap_or_else(|| panic!("no {k}: {d}"));

    // The lap was driven, and plain WO overestimates it (rolling-resistance
    // and uphill slip, Fig. 4.6 a).
    assert!(num("distance_m") > 85.0, "{d}");
    let plain = num("final_error_plain_m");
    assert!(plain > 0.02 * num("distance_m"), "{d}");
    // Must show: calibrated slip-aware WO ends within 30 % of plain WO's error.
    let calibrated = num("final_error_calibrated_m");
    assert!(calibrated.abs() <= 0.3 * plain.abs(), "{d}");
    assert!(num("final_error_adapted_m").abs() < plain.abs(), "{d}");
    // Must show: the pose EKF (VO + IMU + plain WO, default noise) ends
    // within 1 % of the distance, on soil where plain WO is off by > 2 %.
    assert!(num("estimator_final_error_fraction") <= 0.01, "{d}");

    // Must show: the adapted p2 rises on the loosened soil and falls after.
    let p2 = &d["p2"];
    let p = |k: &str| p2[k].as_f64().unwrap_or_else(|| panic!("no p2.{k}: {d}"));
    assert!(p("loosened_distance") > 15.0, "{d}");
    assert!(p("max_on_loosened") > p("at_first_entry") + 0.03, "{d}");
    assert!(p("min_after_loosened") < p("max_on_loosened") - 0.03, "{d}");
    assert!(p("at_end") < p("max_on_loosened"), "{d}");
    // The adaption fused most of its ~2 m segments.
    let segments = d["adaption_segments"].as_array().unwrap();
    assert!(segments[0].as_u64().unwrap() >= 30, "{d}");
    for plot in ["odometry_distance.png", "slip_p2.png"] {
        assert!(
            std::fs::metadata(out.join(plot)).unwrap().len() > 1000,
            "{plot}"
        );
    }

    // The report works on a replay too: the estimator and the controller
    // replayed on the recording reproduce it bit for bit, and so the report.
    let replayed = dir.path().join("replayed");
    std::fs::create_dir_all(&replayed).unwrap();
    let (status, log, _) = run_deploy(
        &[
            "replay",
            out.join("recording.mcap").to_str().unwrap(),
            "--nodes",
            "ekf,lbmpc",
            "--out",
            replayed.to_str().unwrap(),
            "--expect-identical",
        ],
        &replayed,
        Duration::from_secs(400),
    );
    assert!(
        status.success(),
        "replay of the long-range run differs or failed:\n{log}"
    );
    let text = std::fs::read_to_string(replayed.join("odometry_distance_metrics.json")).unwrap();
    let r: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(&r, d, "report of the replay");
}
