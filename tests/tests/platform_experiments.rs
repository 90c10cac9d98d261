//! The platform experiments of §3.1.2 and §3.3.4 as scenario metrics on the
//! physics simulator (issue 5): Exp. 3.1 (force vs power weighting),
//! Exp. 3.2 (Q_e = 1000, 1, 0.1) and Exp. 3.6 (passivity-based tracking on
//! the torque interface), in process and, for Exp. 3.6, through the process
//! graph in lockstep.

use etna_tests::{run_deploy, run_in_process};
use serde_json::Value;
use std::time::Duration;

fn num(m: &Value, path: &str) -> f64 {
    m.pointer(path)
        .and_then(Value::as_f64)
        .unwrap_or_else(|| panic!("metrics.json lacks {path}: {m}"))
}

#[test]
fn exp_3_1_power_weighting_offloads_slipping_rear_wheels_and_lowers_the_power_norm() {
    let dir = tempfile::tempdir().unwrap();
    let force = run_in_process(
        "deploy/scenarios/exp3_1_force_weighting.toml",
        &dir.path().join("force"),
        None,
    );
    let power = run_in_process(
        "deploy/scenarios/exp3_1_power_weighting.toml",
        &dir.path().join("power"),
        None,
    );
    println!(
        "force: {}\npower: {}",
        force["allocation"], power["allocation"]
    );
    // The steep part of the trapezoid makes the rear wheels on the loose patch slip.
    assert!(num(&force, "/allocation/rear_slipping_samples") > 100.0);
    // Force weighting ignores the wheel speeds: equal forces on all wheels.
    let share_force = num(&force, "/allocation/rear_force_share_rear_slipping");
    assert!(
        (share_force - 0.5).abs() < 0.01,
        "force weighting share {share_force}"
    );
    // Power weighting moves force from the slipping rear wheels to the front.
    let share_power = num(&power, "/allocation/rear_force_share_rear_slipping");
    assert!(
        share_power < share_force - 0.02,
        "{share_power} vs {share_force}"
    );
    // ... and lowers the power norm ½ f_wᵀ Q_f^v f_w (Fig. 3.1 f).
    let norm_force = num(&force, "/allocation/mean_power_norm");
    let norm_power = num(&power, "/allocation/mean_power_norm");
    assert!(
        norm_power < 0.95 * norm_force,
        "{norm_power} vs {norm_force}"
    );
    for m in [&force, &power] {
        // Both track the reference with the same impedance.
        assert!(num(m, "/final_translation_error_m") < 0.03, "{m}");
    }
    for png in [
        "wheel_forces.png",
        "wheel_velocities.png",
        "wheel_power.png",
    ] {
        let len = std::fs::metadata(dir.path().join("power").join(png)).map_or(0, |m| m.len());
        assert!(len > 5_000, "{png} missing or empty");
    }
}

#[test]
fn exp_3_2_smaller_q_e_saves_wheel_energy_at_a_growing_force_error_and_reaches_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<(f64, Value)> = [("1000", 1000.0), ("1", 1.0), ("0_1", 0.1)]
        .iter()
        .map(|(name, q_e)| {
            let m = run_in_process(
                &format!("deploy/scenarios/exp3_2_qe_{name}.toml"),
                &dir.path().join(name),
                None,
            );
            (*q_e, m)
        })
        .collect();
    for (q_e, m) in &runs {
        println!(
            "Q_e = {q_e}: E_w {:.2} J, F̃_x rms {:.3} N, max {:.2} N, final error {:.4} m",
            num(m, "/allocation/wheel_energy_j"),
            num(m, "/allocation/rms_force_error_x_n"),
            num(m, "/allocation/max_force_error_x_n"),
            num(m, "/final_translation_error_m")
        );
    }
    for pair in runs.windows(2) {
        let (hi, lo) = (&pair[0].1, &pair[1].1);
        assert!(
            num(lo, "/allocation/wheel_energy_j") < num(hi, "/allocation/wheel_energy_j"),
            "energy does not fall from Q_e = {} to {}",
            pair[0].0,
            pair[1].0
        );
        assert!(
            num(lo, "/allocation/rms_force_error_x_n") > num(hi, "/allocation/rms_force_error_x_n"),
            "force error does not grow from Q_e = {} to {}",
            pair[0].0,
            pair[1].0
        );
    }
    // Q_e = 1000 realises the commanded force almost exactly.
    assert!(num(&runs[0].1, "/allocation/max_force_error_x_n") < 0.5);
    // The goal is reached in all three: the impedance compensates the interface's error.
    for (q_e, m) in &runs {
        assert!(
            num(m, "/final_translation_error_m") < 0.03,
            "Q_e = {q_e}: {m}"
        );
    }
}

#[test]
fn exp_3_6_passivity_tracking_on_the_torque_interface_stays_within_2_cm() {
    let dir = tempfile::tempdir().unwrap();
    let m = run_in_process(
        "deploy/scenarios/exp3_6_sinusoid_torque.toml",
        &dir.path().join("exp3_6"),
        None,
    );
    println!("{m}");
    assert_eq!(num(&m, "/settling_time_s"), 10.0);
    assert!(
        num(&m, "/samples") > 4000.0,
        "70 s of ground truth at 60 Hz"
    );
    // Thesis: errors of 1–2 cm in x and y after convergence.
    assert!(num(&m, "/max_abs_world_x_m") <= 0.02, "x: {m}");
    assert!(num(&m, "/max_abs_world_y_m") <= 0.02, "y: {m}");
    assert!(num(&m, "/rmse_translation_m") > 0.0);
    // The torque interface ran the reduced allocation all along.
    assert!(num(&m, "/allocation/samples") > 79_000.0, "{m}");
}

#[test]
fn exp_3_6_through_the_lockstep_process_graph_equals_the_in_process_run() {
    let dir = tempfile::tempdir().unwrap();
    let graph = dir.path().join("graph");
    std::fs::create_dir_all(&graph).unwrap();
    let graph_s = graph.to_str().unwrap().to_string();
    let (status, log, leftovers) = run_deploy(
        &[
            "run",
            "deploy/graphs/exp3_6_torque.toml",
            "--clock",
            "lockstep",
            "--duration",
            "30",
            "--out",
            &graph_s,
            "--no-cyclictest",
            "--progress",
            "off",
        ],
        &graph,
        Duration::from_secs(300),
    );
    assert!(status.success(), "graph run failed:\n{log}");
    assert!(
        leftovers.is_empty(),
        "iceoryx2 resources left: {leftovers:?}"
    );
    let in_process = run_in_process(
        "deploy/scenarios/exp3_6_sinusoid_torque.toml",
        &dir.path().join("in_process"),
        Some("30"),
    );
    let text = std::fs::read_to_string(graph.join("metrics.json")).unwrap();
    let m: Value = serde_json::from_str(&text).unwrap();
    assert!(num(&m, "/samples") > 1000.0, "{m}");
    assert!(num(&m, "/max_abs_world_x_m") <= 0.02, "x: {m}");
    assert!(num(&m, "/max_abs_world_y_m") <= 0.02, "y: {m}");
    assert_eq!(m, in_process, "graph and in-process Exp. 3.6 differ");
}

#[test]
fn exp_3_6_velocity_interface_variant_tracks_the_sinusoid() {
    let dir = tempfile::tempdir().unwrap();
    let m = run_in_process(
        "deploy/scenarios/exp3_6_sinusoid_velocity.toml",
        &dir.path().join("exp3_6_velocity"),
        None,
    );
    println!("{m}");
    // (3.56): ξ̃ decays with Ω = 0.1 1/s; what remains is the slip the
    // velocity loops do not see, ≈ v_slip / Ω (a few cm on loose gravel).
    assert!(num(&m, "/samples") > 4000.0);
    assert!(num(&m, "/max_translation_error_m") <= 0.04, "{m}");
    // No torque-mode command: the wheels ran in velocity mode.
    assert!(m.get("allocation").is_none(), "{m}");
}
