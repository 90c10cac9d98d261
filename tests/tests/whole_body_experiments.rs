//! The whole-body impedance experiments of §3.2.3 on the physics simulator
//! with the arm coupled, the controller in the RTC arm loop commanding the
//! Jaco2 and, through the wheel torque interface, the platform (issue 13):
//! Exp. 3.3 (a step of the desired end-effector x), Exp. 3.4 (the platform
//! pushed while the end effector holds) and Exp. 3.5 (joint 2 limited to
//! 5 N m under an operator's push and pull); and the whole-body tracking
//! of §3.3 (issue 14), Exp. 3.7 on both platform interfaces with both
//! end-of-trajectory variants. In process and
//! lockstep; one run through the process graph.

use etna_telemetry::mcap_reader::read_recording_topics;
use etna_tests::{run_graph_lockstep, run_in_process};
use serde_json::Value;
use std::path::Path;

fn run(scenario: &str, out: &Path, duration_s: Option<&str>) -> Value {
    let m = run_in_process(scenario, out, duration_s);
    assert!(
        m.get("whole_body").is_some(),
        "{scenario}: no whole-body metrics in {m}"
    );
    for png in [
        "wbc_ee_x.png",
        "wbc_range_torques.png",
        "wbc_null_torques.png",
        "wbc_error_norms.png",
        "wbc_platform.png",
        "wbc_joint2.png",
        "wbc_joint3.png",
    ] {
        assert!(out.join(png).exists(), "{scenario}: no {png}");
    }
    m["whole_body"].clone()
}

fn num(m: &Value, key: &str) -> f64 {
    m[key]
        .as_f64()
        .unwrap_or_else(|| panic!("whole-body metrics lack {key}: {m}"))
}

/// (t, sample) of every message on `topic` in the recording in `out`.
fn samples(out: &Path, topic: &str) -> Vec<(f64, Value)> {
    samples_min(out, topic, 1000)
}

/// [`samples`], asserting at least `min` of them.
fn samples_min(out: &Path, topic: &str, min: usize) -> Vec<(f64, Value)> {
    let rec = read_recording_topics(out.join("recording.mcap"), &[topic]).unwrap();
    let mut v: Vec<(f64, Value)> = rec
        .on_topic(topic)
        .map(|m| {
            let v: Value = serde_json::from_slice(&m.payload).unwrap();
            (v["header"]["tick"].as_f64().unwrap() * 1e-3, v)
        })
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(v.len() >= min, "{topic}: {} samples", v.len());
    v
}

fn at(v: &Value, key: &str, i: usize) -> f64 {
    v[key][i].as_f64().unwrap()
}

#[test]
fn exp_3_3_the_end_effector_follows_a_10_cm_step_of_x_without_limits_and_switches_bumplessly() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp3_3");
    let m = run("deploy/scenarios/exp3_3_wbc_regulation.toml", &out, None);
    println!("Exp. 3.3: {m}");
    assert!((num(&m, "active_from_s") - 0.301).abs() < 1e-6, "{m}");
    assert_eq!(num(&m, "hold_fault_samples"), 0.0);
    assert_eq!(num(&m, "clipped_samples"), 0.0);
    // No limit is met, and the QP realises the wrench and the posture
    // reference almost exactly (Fig. 3.3 d: both error norms small).
    assert_eq!(num(&m, "limited_samples"), 0.0, "{m}");
    assert!(num(&m, "max_sqrt_range_cost") < 0.01, "{m}");
    assert!(num(&m, "max_sqrt_null_space_cost") < 0.5, "{m}");
    // The step: x − x_des = −10 cm at 1 s; within 1.5 cm after 0.5 s, and a
    // steady-state error of a few millimetres remains (Fig. 3.3 a: the
    // wheel–ground friction). Measured: 3.9 mm after 11 s.
    let wb = samples(&out, "etna/rtc/whole_body_status");
    let x_error = |t: f64| {
        let (_, v) = wb.iter().find(|(s, _)| *s >= t).unwrap();
        at(v, "pose_error", 0)
    };
    assert!((x_error(1.001) + 0.1).abs() < 2e-3, "{}", x_error(1.001));
    assert!(
        x_error(1.5).abs() < 0.015,
        "x error at 1.5 s: {}",
        x_error(1.5)
    );
    assert!(num(&m, "final_x_error_m").abs() < 0.01, "{m}");
    assert!(num(&m, "final_translation_error_m") < 0.01, "{m}");
    // The setpoint steps in x only: y and z move within 3 cm during the
    // step's transient and stay within 5 mm from 2 s on.
    for (t, v) in wb.iter().filter(|(t, _)| *t > 0.3) {
        let bound = if *t < 2.0 { 0.03 } else { 0.005 };
        for i in 1..3 {
            assert!(at(v, "pose_error", i).abs() < bound, "at {t} s: {v}");
        }
    }
    // Bumpless: the arm command moves by less than 0.05 N m per tick across
    // the switch from hold to whole body at 0.3 s (blended over 0.2 s).
    let arm = samples(&out, "etna/rtc/arm_status");
    let window: Vec<&(f64, Value)> = arm
        .iter()
        .filter(|(t, _)| (0.28..0.55).contains(t))
        .collect();
    for w in window.windows(2) {
        for j in 0..6 {
            let jump = (at(&w[1].1, "tau_cmd", j) - at(&w[0].1, "tau_cmd", j)).abs();
            assert!(
                jump < 0.05,
                "joint {} jumps {jump} N m at {} s",
                j + 1,
                w[1].0
            );
        }
    }
    assert_eq!(
        window.last().unwrap().1["mode"],
        2,
        "whole-body mode active"
    );
}

#[test]
fn exp_3_4_the_end_effector_holds_within_5_cm_while_the_platform_is_pushed_30_cm() {
    let dir = tempfile::tempdir().unwrap();
    let m = run(
        "deploy/scenarios/exp3_4_wbc_platform_push.toml",
        &dir.path().join("exp3_4"),
        None,
    );
    println!("Exp. 3.4: {m}");
    // Measured: platform −32.0 … +33.0 cm, end effector ≤ 1.9 cm off.
    assert!(num(&m, "platform_x_min_m") < -0.3, "{m}");
    assert!(num(&m, "platform_x_max_m") > 0.3, "{m}");
    assert!(num(&m, "max_translation_error_m") <= 0.05, "{m}");
    assert!(num(&m, "final_translation_error_m") < 0.01, "{m}");
    // The arm compensates the platform motion (Fig. 3.4 c).
    assert!(num(&m, "max_joint_speed_rad_s") > 0.3, "{m}");
    assert_eq!(num(&m, "hold_fault_samples"), 0.0);
}

#[test]
fn exp_3_5_joint_2_stays_within_5_nm_every_cycle_and_the_end_effector_returns_within_2_cm() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp3_5");
    let m = run("deploy/scenarios/exp3_5_wbc_joint_limit.toml", &out, None);
    println!("Exp. 3.5: {m}");
    // The limit binds (at the push–pull reversal).
    assert!(num(&m, "limited_samples") > 50.0, "{m}");
    // Every commanded joint-2 torque of the recording, in every mode
    // (hold before the switch, the blend, whole body): |τ₂| ≤ 5 N m.
    let arm = samples(&out, "etna/rtc/arm_status");
    let mut worst: f64 = 0.0;
    for (t, v) in &arm {
        let tau2 = at(v, "tau_cmd", 1);
        assert!(
            tau2.abs() <= 5.0 + 1e-9,
            "joint 2 commands {tau2} N m at {t} s"
        );
        worst = worst.max(tau2.abs());
    }
    assert!(worst > 4.99, "the limit was never reached: {worst}");
    // The operator pushes the end effector away (1.5–8 s) …
    assert!(num(&m, "max_translation_error_m") > 0.03, "{m}");
    // … and after the release it converges to the setpoint within 2 cm.
    let wb = samples(&out, "etna/rtc/whole_body_status");
    for (t, v) in wb.iter().filter(|(t, _)| *t >= 9.0) {
        let e = (0..3)
            .map(|i| at(v, "pose_error", i).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(e < 0.02, "end-effector error {e} m at {t} s");
    }
    // While the limit is met, the null-space torque gives way so the
    // range-space torque can stay near its reference (√J_R > 0, Fig. 3.5 d).
    assert!(num(&m, "max_sqrt_range_cost") > 0.0, "{m}");
}

#[test]
fn exp_3_4_through_the_lockstep_process_graph_equals_the_in_process_run() {
    // The whole-body controller in the RTC arm loop process, the wheel torque
    // interface and the steering loop beside it, the mode request from the
    // planner process over iceoryx2: the first push (from 1 s).
    let g = graph_equals_in_process(
        "deploy/graphs/exp3_4_wbc.toml",
        "deploy/scenarios/exp3_4_wbc_platform_push.toml",
    );
    let wb = &g["whole_body"];
    assert!((num(wb, "active_from_s") - 0.301).abs() < 1e-6, "{wb}");
    assert!(num(wb, "platform_x_max_m") > 0.1, "{wb}");
}

/// The first 4 s of `graph` in lockstep and of `scenario` in process: the
/// metrics are equal (asserted); the graph's are returned.
fn graph_equals_in_process(graph: &str, scenario: &str) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let g = run_graph_lockstep(graph, "4", &dir.path().join("graph"));
    let p = run_in_process(scenario, &dir.path().join("in_process"), Some("4"));
    assert_eq!(g, p, "graph {graph} and in-process {scenario} differ");
    g
}

/// One Exp. 3.7 run in process: its whole-body tracking metrics, after
/// checking the figures (Fig. 3.13–3.17, 3.23) and that nothing faulted.
fn exp_3_7(scenario: &str, out: &Path) -> Value {
    let m = run_in_process(scenario, out, None);
    let w = m
        .get("whole_body_tracking")
        .unwrap_or_else(|| panic!("{scenario}: no whole-body tracking metrics in {m}"))
        .clone();
    for png in [
        "wbt_path.png",
        "wbt_ee.png",
        "wbt_errors.png",
        "wbt_error_norms.png",
        "wbt_steering.png",
        "wbt_arm_torques.png",
        "wbt_storage.png",
    ] {
        assert!(out.join(png).exists(), "{scenario}: no {png}");
    }
    assert!((num(&w, "active_from_s") - 0.301).abs() < 1e-6, "{w}");
    assert_eq!(num(&w, "hold_fault_samples"), 0.0, "{w}");
    assert!(num(&w, "max_nu_reference_m_s") < 0.5, "{w}");
    // The per-coordinate RMSE (Fig. 3.15) adds up to the norm's:
    // mean ‖x̃‖² = Σ mean x̃_i².
    let per: Vec<f64> = (0..6).map(|i| at(&w, "rmse_per_coordinate", i)).collect();
    let translation = (per[0].powi(2) + per[1].powi(2) + per[2].powi(2)).sqrt();
    let rotation = (per[3].powi(2) + per[4].powi(2) + per[5].powi(2)).sqrt();
    assert!(
        (translation - num(&w, "rmse_translation_m")).abs() < 1e-9,
        "{w}"
    );
    assert!(
        (rotation - num(&w, "rmse_rotation_deg")).abs() < 1e-6,
        "{w}"
    );
    assert!(
        num(&w, "platform_path_m") > 0.5,
        "{scenario}: the platform takes part: {w}"
    );
    w
}

/// After the end of the trajectory at `stop_s`: the null-space part of
/// V_{x,y} drops as q_y gives up all but its last joint (Fig. 3.23; faded
/// over `null_space_release_s` = 0.5 s), V decays, x̃ converges, and no
/// arm torque steps by 1 N m: dropping q_y at once was a step of G q̃
/// (8 N m at joint 1 on the torque interface). What remains (≤ 0.8 N m at
/// joint 3) is the desired motion itself stopping at once, as the
/// operator's stop does in the thesis.
fn assert_end_of_trajectory_regulation(out: &Path, w: &Value, stop_s: f64) {
    assert!(num(w, "regulating_samples") > 7000.0, "{w}");
    let status = samples(out, "etna/rtc/whole_body_tracking_status");
    let storage = |t: f64| {
        let (_, v) = status.iter().find(|(s, _)| *s >= t).unwrap();
        [0, 1, 2].map(|i| at(v, "storage", i))
    };
    let before = storage(stop_s + 0.29);
    let after = storage(stop_s + 0.9);
    assert!(
        after[2] < 0.5 * before[2],
        "null-space storage {} J before the stop, {} J after",
        before[2],
        after[2]
    );
    let at_stop = num(w, "translation_error_at_stop_m");
    let last = num(w, "final_translation_error_m");
    assert!(last < 0.01 && last < at_stop, "{w}");
    assert!(
        num(w, "storage_final_j") < num(w, "storage_at_stop_j"),
        "{w}"
    );
    let arm = samples(out, "etna/rtc/arm_status");
    let window: Vec<_> = arm
        .iter()
        .filter(|(t, _)| (stop_s + 0.2..stop_s + 1.0).contains(t))
        .collect();
    for p in window.windows(2) {
        for j in 0..6 {
            let jump = (at(&p[1].1, "tau_cmd", j) - at(&p[0].1, "tau_cmd", j)).abs();
            assert!(
                jump < 1.0,
                "joint {} jumps {jump} N m at {} s",
                j + 1,
                p[1].0
            );
        }
    }
}

/// Exp. 3.7 (§3.3.4), both platform interfaces: the end effector tracks
/// the reconstructed periodic trajectory of Fig. 3.12 on loose volcanic
/// soil with the steering generated by the kinematic stability condition;
/// then the end of the trajectory locks the steering and the pose is
/// regulated. The velocity interface tracks better: the drives' velocity
/// loops hold ν_ref against the soil, while the torque interface leaves the
/// wheel–ground forces uncompensated (Remark 8), as on the LRU2.
#[test]
fn exp_3_7_both_interfaces_track_within_the_thesis_rmse_and_velocity_tracks_better() {
    let dir = tempfile::tempdir().unwrap();
    let torque_out = dir.path().join("exp3_7_torque");
    let torque = exp_3_7("deploy/scenarios/exp3_7_wbt_torque.toml", &torque_out);
    println!("Exp. 3.7 (torque): {torque}");
    let velocity_out = dir.path().join("exp3_7_velocity");
    let velocity = exp_3_7("deploy/scenarios/exp3_7_wbt_velocity.toml", &velocity_out);
    println!("Exp. 3.7 (velocity): {velocity}");
    // Thesis: torque 4.8 cm / 9.9°, velocity 2.2 cm / 4.6°.
    assert!(num(&torque, "rmse_translation_m") <= 0.048, "{torque}");
    assert!(num(&torque, "rmse_rotation_deg") <= 9.9, "{torque}");
    assert!(num(&velocity, "rmse_translation_m") <= 0.022, "{velocity}");
    assert!(num(&velocity, "rmse_rotation_deg") <= 4.6, "{velocity}");
    // Measured: 2.47 cm / 4.48° against 0.30 cm / 0.39°.
    let ratio = num(&torque, "rmse_translation_m") / num(&velocity, "rmse_translation_m");
    assert!(ratio > 1.0, "torque/velocity RMSE ratio {ratio}");
    // The steering needs time to turn (80 °/s) on the torque interface.
    assert!(num(&torque, "rate_limited_samples") > 0.0, "{torque}");
    assert_end_of_trajectory_regulation(&torque_out, &torque, 30.0);
    assert_end_of_trajectory_regulation(&velocity_out, &velocity, 30.0);
    // The velocity interface: no platform wrench was sent, the wheels ran
    // in velocity mode along the steering reference.
    let wheels = samples(&velocity_out, "etna/hal/wheel_cmd");
    assert!(wheels.iter().all(|(_, v)| v["mode"] == 0), "velocity mode");
    let drive = samples(&velocity_out, "etna/rtc/steering_ref");
    assert!(drive
        .iter()
        .filter(|(t, _)| *t > 0.35)
        .all(|(_, v)| v["drive"] == 1));
    let no_wrench = read_recording_topics(
        velocity_out.join("recording.mcap"),
        &["etna/rtc/platform_wrench"],
    )
    .unwrap()
    .on_topic("etna/rtc/platform_wrench")
    .filter(|m| {
        let v: Value = serde_json::from_slice(&m.payload).unwrap();
        v["header"]["tick"].as_f64().unwrap() > 350.0
    })
    .count();
    assert_eq!(no_wrench, 0, "platform wrenches on the velocity interface");
}

/// The second end-of-trajectory variant of §3.3.3: v_ref = 0 at the stop.
#[test]
fn exp_3_7_end_of_trajectory_with_zero_reference_converges() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("exp3_7_zero_reference");
    let w = exp_3_7("deploy/scenarios/exp3_7_wbt_zero_reference.toml", &out);
    println!("Exp. 3.7 (zero reference): {w}");
    assert_end_of_trajectory_regulation(&out, &w, 10.0);
    // `null_space_release_s = 0`: the thesis' jump of the null-space part
    // within a tick of the stop (Fig. 3.23).
    let status = samples(&out, "etna/rtc/whole_body_tracking_status");
    let null_space = |t: f64| {
        at(
            &status.iter().find(|(s, _)| *s >= t).unwrap().1,
            "storage",
            2,
        )
    };
    let (before, after) = (null_space(10.2995), null_space(10.3015));
    assert!(after < 0.5 * before, "{before} J → {after} J at the stop");
}

/// Locomotion → whole-body tracking → locomotion (§3.3.5), switched from
/// the OBC by the planner's arm mode schedule: the NLC drives on the
/// velocity interface, the tracking mode takes the platform on the torque
/// interface, and back. Every switch is bumpless: the arm torques blend,
/// and each wheel mode starts from what the drives measure.
#[test]
fn locomotion_and_whole_body_tracking_switch_bumplessly_from_the_obc() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("switch");
    let m = run_in_process("deploy/scenarios/locomotion_wbt_switch.toml", &out, None);
    let w = &m["whole_body_tracking"];
    println!("switch: {w}");
    assert!((num(w, "active_from_s") - 7.001).abs() < 1e-6, "{w}");
    assert_eq!(num(w, "hold_fault_samples"), 0.0, "{w}");
    assert!(num(w, "rmse_translation_m") < 0.03, "{w}");

    // The OBC commanded both switches, and they are in the recording.
    let modes: Vec<(f64, Value)> = samples_min(&out, "etna/obc/arm_mode", 1);
    assert!(modes
        .iter()
        .any(|(t, v)| (*t - 7.0).abs() < 1e-9 && v["mode"] == 3));
    assert!(modes
        .iter()
        .any(|(t, v)| (*t - 17.0).abs() < 1e-9 && v["mode"] == 0));
    let arm = samples(&out, "etna/rtc/arm_status");
    let mode_at = |t: f64| arm.iter().find(|(s, _)| *s >= t).unwrap().1["mode"].clone();
    assert_eq!(mode_at(6.9), 0);
    assert_eq!(mode_at(7.01), 3);
    assert_eq!(mode_at(17.01), 0);
    for (from, to) in [(6.9, 7.5), (16.9, 17.5)] {
        let window: Vec<_> = arm.iter().filter(|(t, _)| (from..to).contains(t)).collect();
        for p in window.windows(2) {
            for j in 0..6 {
                let jump = (at(&p[1].1, "tau_cmd", j) - at(&p[0].1, "tau_cmd", j)).abs();
                assert!(
                    jump < 0.05,
                    "joint {} jumps {jump} N m at {} s",
                    j + 1,
                    p[1].0
                );
            }
        }
    }

    // Wheels: velocity (the NLC), torque while tracking, velocity again;
    // each mode's first command is what the drives measure, then it ramps.
    let cmd = samples(&out, "etna/hal/wheel_cmd");
    let state = samples(&out, "etna/hal/platform_state");
    let switches: Vec<usize> = (1..cmd.len())
        .filter(|&i| cmd[i].1["mode"] != cmd[i - 1].1["mode"])
        .filter(|&i| cmd[i].0 > 0.5)
        .collect();
    assert_eq!(switches.len(), 2, "two wheel mode switches: {switches:?}");
    let (into_torque, into_velocity) = (switches[0], switches[1]);
    assert_eq!(cmd[into_torque].1["mode"], 1);
    assert!((7.0..7.1).contains(&cmd[into_torque].0));
    assert_eq!(cmd[into_velocity].1["mode"], 0);
    assert!((17.0..17.5).contains(&cmd[into_velocity].0));
    for (i, key, measured, bound) in [
        (into_torque, "torque", "wheel_torque", 0.02),
        (into_velocity, "speed", "wheel_speed", 0.02),
    ] {
        let tick = cmd[i].1["header"]["tick"].clone();
        let (_, s) = state
            .iter()
            .find(|(_, s)| s["header"]["tick"] == tick)
            .unwrap();
        for j in 0..4 {
            assert!(
                (at(&cmd[i].1, key, j) - at(s, measured, j)).abs() < 1e-9,
                "wheel {j}: first {key} command is not the measured one"
            );
        }
        // The 0.2 s bumpless transfer.
        for p in cmd[i..i + 200].windows(2) {
            for j in 0..4 {
                let jump = (at(&p[1].1, key, j) - at(&p[0].1, key, j)).abs();
                assert!(jump < bound, "wheel {j} {key} jumps {jump} at {} s", p[1].0);
            }
        }
    }
    // Locomotion resumes after the manipulation: the rover drives on.
    let gt = samples_min(&out, "etna/hal/ground_truth", 100);
    let x_at = |t: f64| {
        gt.iter().find(|(s, _)| *s >= t).unwrap().1["position"][0]
            .as_f64()
            .unwrap()
    };
    assert!(x_at(18.0) < 0.65, "holding at 0.6 m: {}", x_at(18.0));
    assert!(x_at(25.9) > 1.1, "drove on to {} m", x_at(25.9));
}

/// Exp. 3.7 on the velocity interface through the lockstep process graph:
/// the planner process streams the end-effector trajectory over iceoryx2,
/// the arm loop drives the platform along its steering reference. The
/// first 4 s equal the in-process run.
#[test]
fn exp_3_7_through_the_lockstep_process_graph_equals_the_in_process_run() {
    let g = graph_equals_in_process(
        "deploy/graphs/exp3_7_wbt.toml",
        "deploy/scenarios/exp3_7_wbt_velocity.toml",
    );
    let w = &g["whole_body_tracking"];
    assert!((num(w, "active_from_s") - 0.301).abs() < 1e-6, "{w}");
    assert_eq!(num(w, "hold_fault_samples"), 0.0, "{w}");
    assert!(num(w, "platform_path_m") > 0.1, "{w}");
}

/// Exp. 3.8 (§3.3.4): the end effector tracks a −5 cm/s line with the
/// contact gains while it is pushed sideways (6–8 s) and down (11–13 s),
/// and the platform is pushed against its motion (16–18 s). On the torque
/// interface the platform gives way; on the velocity interface it does not.
#[test]
fn exp_3_8_pushes_are_recovered_within_5_s_and_only_the_torque_interface_is_compliant() {
    let dir = tempfile::tempdir().unwrap();
    let mut platform_deviation = Vec::new();
    for (scenario, torque) in [
        ("deploy/scenarios/exp3_8_wbt_contact.toml", true),
        ("deploy/scenarios/exp3_8_wbt_contact_velocity.toml", false),
    ] {
        let out = dir.path().join(if torque { "torque" } else { "velocity" });
        let m = run_in_process(scenario, &out, None);
        let w = &m["whole_body_tracking"];
        println!("Exp. 3.8 ({scenario}): {w}");
        assert!(out.join("wbt_error_norms.png").exists(), "Fig. 3.20");
        assert_eq!(num(w, "hold_fault_samples"), 0.0, "{w}");
        let status = samples(&out, "etna/rtc/whole_body_tracking_status");
        let window = |a: f64, b: f64| status.iter().filter(move |(t, _)| (a..b).contains(t));
        let error = |v: &Value| {
            (0..3)
                .map(|i| at(v, "pose_error", i).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let nu_mean = |a: f64, b: f64| {
            let n = window(a, b).count() as f64;
            window(a, b)
                .map(|(_, v)| v["nu"].as_f64().unwrap())
                .sum::<f64>()
                / n
        };
        let pose = |t: f64| {
            let (_, v) = status.iter().find(|(s, _)| *s >= t).unwrap();
            [at(v, "platform_pose", 0), at(v, "platform_pose", 1)]
        };
        for (a, b, next, on_end_effector) in [
            (6.0, 8.0, 11.0, true),
            (11.0, 13.0, 16.0, true),
            (16.0, 18.0, 23.0, false),
        ] {
            let peak = window(a, b).map(|(_, v)| error(v)).fold(0.0, f64::max);
            if on_end_effector {
                assert!(
                    peak > 0.025,
                    "{scenario}: the push at {a} s moves the end effector {peak} m"
                );
            }
            // Back below 2 cm within 5 s of the release, and it stays there.
            let back = window(b, next)
                .find(|(_, v)| error(v) < 0.02)
                .map(|(t, _)| t - b)
                .unwrap_or(f64::INFINITY);
            assert!(back < 5.0, "{scenario}: {back} s after the push at {a} s");
            let settled = window(b + 2.0, next)
                .map(|(_, v)| error(v))
                .fold(0.0, f64::max);
            assert!(settled < 0.02, "{scenario}: {settled} m from {} s", b + 2.0);
        }
        // The platform push: how far the platform leaves its motion before
        // the push (extrapolated from 15–16 s).
        let (p0, pa, pb) = (pose(15.0), pose(16.0), pose(17.999));
        let expected = [
            pa[0] + (pa[0] - p0[0]) * 1.999,
            pa[1] + (pa[1] - p0[1]) * 1.999,
        ];
        platform_deviation.push((pb[0] - expected[0]).hypot(pb[1] - expected[1]));
        let (before, during) = (nu_mean(15.0, 16.0), nu_mean(16.5, 18.0));
        if torque {
            // Compliant: pushed back against its motion.
            assert!(during < before - 0.03, "ν {before} → {during} m/s");
        } else {
            // The velocity loops hold ν_ref.
            assert!((during - before).abs() < 0.01, "ν {before} → {during} m/s");
        }
    }
    // Measured: 18 cm on the torque interface, 0.6 cm on the velocity one.
    let (torque, velocity) = (platform_deviation[0], platform_deviation[1]);
    println!("Exp. 3.8: the platform push moves it {torque} m (torque), {velocity} m (velocity)");
    assert!(torque > 0.05, "torque interface: {torque} m off its motion");
    assert!(
        velocity < 0.02,
        "velocity interface: {velocity} m off its motion"
    );
}
