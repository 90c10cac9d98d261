//! The GTC experiments of §3.4.4 on the physics simulator with the arm
//! coupled, in process and lockstep (issue 13): Exp. 3.9 (tracking for a
//! sweep of K_m), Exp. 3.10 (deflection under virtual external torques
//! against K_eff⁻¹ τ_ext) and Exp. 3.11 (regulation under operator torques,
//! the momentum observer against the applied torques).

use etna_telemetry::mcap_reader::read_recording_topics;
use etna_tests::{run_graph_lockstep, run_in_process};
use serde_json::Value;
use std::path::Path;

fn run(scenario: &str, out: &Path) -> Value {
    let m = run_in_process(scenario, out, None);
    assert!(m.get("arm").is_some(), "{scenario}: no arm metrics in {m}");
    for png in ["arm_errors.png", "arm_joint_errors.png"] {
        assert!(out.join(png).exists(), "{scenario}: no {png}");
    }
    m["arm"].clone()
}

fn num(m: &Value, key: &str) -> f64 {
    m[key]
        .as_f64()
        .unwrap_or_else(|| panic!("arm metrics lack {key}: {m}"))
}

/// Mean η̃_j (0-based j) over [t0, t1) of the recording in `out`.
fn mean_error(out: &Path, joint: usize, t0: f64, t1: f64) -> f64 {
    let rec = read_recording_topics(out.join("recording.mcap"), &["etna/rtc/arm_status"]).unwrap();
    let (mut sum, mut n) = (0.0, 0);
    for m in rec.on_topic("etna/rtc/arm_status") {
        let v: Value = serde_json::from_slice(&m.payload).unwrap();
        let t = v["header"]["tick"].as_f64().unwrap() * 1e-3;
        if t >= t0 && t < t1 {
            sum += v["position_error"][joint].as_f64().unwrap();
            n += 1;
        }
    }
    assert!(n > 100, "{n} samples in [{t0}, {t1})");
    sum / n as f64
}

#[test]
fn exp_3_9_to_3_10_higher_km_lowers_the_position_error_and_deflection_is_keff_inverse_tau() {
    let dir = tempfile::tempdir().unwrap();
    let sweep = [
        ("zero_eff", "deploy/scenarios/exp3_9_gtc_km_zero_eff.toml"),
        ("slc", "deploy/scenarios/exp3_9_gtc_km_0.toml"),
        ("10h", "deploy/scenarios/exp3_9_gtc_km_10h.toml"),
        ("100h", "deploy/scenarios/exp3_9_gtc_km_100h.toml"),
    ];
    let results: Vec<(&str, Value)> = sweep
        .iter()
        .map(|(k, s)| (*k, run(s, &dir.path().join(k))))
        .collect();
    for (k, m) in &results {
        println!(
            "K_m {k}: RMSE ‖η̃‖ {:.5} rad, ‖η̃̇‖ {:.5} rad/s, max ‖η̃‖ {:.5} rad",
            num(m, "rmse_position_rad"),
            num(m, "rmse_velocity_rad_s"),
            num(m, "max_position_error_rad")
        );
        // The planner's request at 0.3 s was applied, nothing refused.
        assert!((num(m, "gtc_from_s") - 0.301).abs() < 1e-6, "{k}: {m}");
        assert_eq!(num(m, "refused_switches"), 0.0, "{k}");
        assert_eq!(num(m, "reference_faults"), 0.0, "{k}");
    }
    let pos: Vec<f64> = results
        .iter()
        .map(|(_, m)| num(m, "rmse_position_rad"))
        .collect();
    let vel: Vec<f64> = results
        .iter()
        .map(|(_, m)| num(m, "rmse_velocity_rad_s"))
        .collect();
    // Fig. 3.24 b: the position RMSE falls as K_m rises …
    assert!(
        pos.windows(2).all(|w| w[1] < w[0]),
        "position RMSE not falling with K_m: {pos:?}"
    );
    // … while the velocity RMSE changes much less over K_m ≥ 0 (K_m does
    // not enter the effective D-gain, Table 3.2).
    assert!(
        vel[1] / vel[3] < 0.75 * (pos[1] / pos[3]),
        "velocity {vel:?} vs position {pos:?}"
    );
    // K_m = −H_m Ω_m: stable, the velocity error stays bounded and small
    // (it converges; the position error integrates instead).
    assert!(
        vel[0] < 0.05,
        "zero effective stiffness: velocity RMSE {}",
        vel[0]
    );
    assert!(
        num(&results[0].1, "max_position_error_rad") < 0.1,
        "zero effective stiffness diverged: {}",
        results[0].1
    );
    // Exp. 3.10: the same trajectory and gains as K_m = 10 H_m with ±τ_ext
    // on joints 1–3. The deflection against the undisturbed run, over the
    // second half of each window, is K_eff⁻¹ τ_ext with K_eff = K_m + H_m Ω_m.
    let disturbed = dir.path().join("exp3_10");
    let m = run(
        "deploy/scenarios/exp3_10_gtc_external_torques.toml",
        &disturbed,
    );
    assert!(m["windows"].as_array().unwrap().len() == 6, "{m}");
    let undisturbed = dir.path().join("10h");
    let k_eff = [50.0 + 5.0 * 30.0; 3];
    for (start, sign) in [(1.5, 1.0), (2.5, -1.0)] {
        for (j, tau) in [3.0, 6.0, 3.0].iter().enumerate() {
            let (t0, t1) = (start + 0.5, start + 1.0);
            let d = mean_error(&disturbed, j, t0, t1) - mean_error(&undisturbed, j, t0, t1);
            let expected = sign * tau / k_eff[j];
            println!(
                "Exp. 3.10 joint {} at {start} s: deflection {d:+.5} rad, K_eff⁻¹ τ_ext {expected:+.5} rad",
                j + 1
            );
            assert!(
                (d - expected).abs() <= 0.1 * expected.abs(),
                "joint {} window {start} s: {d} vs {expected}",
                j + 1
            );
        }
    }
}

#[test]
fn exp_3_11_the_observer_finds_the_operator_torque_in_0_2_s_and_stiffness_sets_the_deflection() {
    let dir = tempfile::tempdir().unwrap();
    // (scenario, K_eff of joints 1–3 = K_m + H_m Ω_m with H_m = 1.5, Ω_m = 30)
    let cases = [
        (
            "stiff",
            "deploy/scenarios/exp3_11_gtc_contact_stiff.toml",
            195.0,
        ),
        ("slc", "deploy/scenarios/exp3_11_gtc_contact_slc.toml", 45.0),
    ];
    for (name, scenario, k_eff) in cases {
        let m = run(scenario, &dir.path().join(name));
        assert!(dir.path().join(name).join("arm_observer.png").exists());
        let windows = m["windows"].as_array().unwrap();
        assert_eq!(windows.len(), 3, "{m}");
        for w in windows {
            let applied = num(w, "applied_nm");
            let deflection = num(w, "deflection_rad") - num(w, "baseline_rad");
            println!(
                "Exp. 3.11 {name} joint {}: τ_ext {applied:+.1} N m, τ̂ {:+.3} N m ({:.2} % off at 0.2 s), deflection {deflection:+.5} rad vs {:+.5}",
                w["joint"],
                num(w, "estimate_nm"),
                100.0 * num(w, "estimate_error_at_0_2_s"),
                applied / k_eff
            );
            // The observer (gain 25 1/s) is within 5 % of the applied torque 0.2 s after the push.
            assert!(
                num(w, "estimate_error_at_0_2_s") <= 0.05,
                "{name}: observer {w}"
            );
            if name == "stiff" {
                // Settled: the static deflection is K_eff⁻¹ τ_ext.
                assert!(
                    (deflection - applied / k_eff).abs() <= 0.1 * (applied / k_eff).abs(),
                    "{name}: {w}"
                );
            } else {
                // Softer: the same push deflects ≈ K_eff,stiff / K_eff,slc = 4.3 times more.
                assert!(
                    deflection.abs() > 3.0 * (applied / 195.0).abs(),
                    "{name}: {w}"
                );
            }
        }
        // Both regulate back to the setpoint after the operator lets go.
        assert!(num(&m, "final_position_error_rad") < 0.01, "{name}: {m}");
    }
    // Zero effective stiffness: the arm stays where the operator left it.
    let m = run(
        "deploy/scenarios/exp3_11_gtc_contact_zero.toml",
        &dir.path().join("zero"),
    );
    assert!(num(&m, "final_position_error_rad") > 0.2, "{m}");
}

#[test]
fn exp_3_11_through_the_lockstep_process_graph_equals_the_in_process_run() {
    // The GTC, its mode switch and the observer in the RTC arm loop process,
    // fed by the planner process over iceoryx2: the first push (1.0–1.6 s).
    let dir = tempfile::tempdir().unwrap();
    let g = run_graph_lockstep(
        "deploy/graphs/exp3_11_gtc.toml",
        "2",
        &dir.path().join("graph"),
    );
    let p = run_in_process(
        "deploy/scenarios/exp3_11_gtc_contact_stiff.toml",
        &dir.path().join("in_process"),
        Some("2"),
    );
    let arm = &g["arm"];
    assert!((num(arm, "gtc_from_s") - 0.301).abs() < 1e-6, "{arm}");
    let w = &arm["windows"][0];
    assert!(num(w, "estimate_error_at_0_2_s") <= 0.05, "{w}");
    assert_eq!(g, p, "graph and in-process Exp. 3.11 differ");
}
