//! Whole-body impedance metrics from a recording
//! (`etna/rtc/whole_body_status`, `etna/hal/arm_state`): the end-effector
//! regulation of Exp. 3.3 (Fig. 3.3), the end effector holding while the
//! platform is pushed (Exp. 3.4, Fig. 3.4) and the joint-2 torque limit
//! under an operator's push and pull (Exp. 3.5, Fig. 3.5), with plots.

use etna_contracts::{whole_body_outcome, WHOLE_BODY_NV};
use etna_telemetry::mcap_reader::Recording;
use etna_telemetry::plots::plot_time_series;
use serde::Serialize;
use std::path::Path;

/// Arm joints (the Jaco2).
const N_ARM: usize = WHOLE_BODY_NV - 1;

/// One whole-body status sample (the fields the metrics and plots use).
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    t: f64,
    outcome: u32,
    limit_active: u32,
    ee: [f64; 6],
    ee_des: [f64; 6],
    pose_error: [f64; 6],
    platform_x: f64,
    impedance_torque: [f64; WHOLE_BODY_NV],
    range: [f64; WHOLE_BODY_NV],
    null: [f64; WHOLE_BODY_NV],
    null_reference: [f64; WHOLE_BODY_NV],
    command: [f64; WHOLE_BODY_NV],
    sqrt_jr: f64,
    sqrt_jn: f64,
}

impl Sample {
    fn active(&self) -> bool {
        self.outcome != whole_body_outcome::INACTIVE
    }

    fn translation_error(&self) -> f64 {
        self.pose_error[..3]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            .sqrt()
    }
}

/// The `whole_body` block of `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WholeBodyMetrics {
    /// Status samples.
    pub samples: usize,
    /// Samples with the whole-body controller running.
    pub active_samples: usize,
    /// First time it ran, s.
    pub active_from_s: Option<f64>,
    /// Active samples whose QP failed (its clipped unconstrained optimum ran).
    pub clipped_samples: usize,
    /// Active samples without a task (gravity compensation only).
    pub hold_fault_samples: usize,
    /// Active samples with some torque or wheel-force limit (3.27) active.
    pub limited_samples: usize,
    /// Largest ‖p − p_des‖ of the end effector over the active samples
    /// after the settling time (a setpoint step counts: see Exp. 3.3), m.
    pub max_translation_error_m: f64,
    /// ‖p − p_des‖ of the last sample, m.
    pub final_translation_error_m: f64,
    /// x − x_des of the end effector, last sample, m.
    pub final_x_error_m: f64,
    /// Platform x relative to where it was when the controller started:
    /// smallest and largest, m.
    pub platform_x_min_m: f64,
    pub platform_x_max_m: f64,
    /// Largest |g + τ| over the active samples, per entry of v = (ν, η̇):
    /// the platform force (N), then joints 1–6 (N m).
    pub max_abs_command: [f64; WHOLE_BODY_NV],
    /// Largest √J_R and √J_N (3.29)–(3.30).
    pub max_sqrt_range_cost: f64,
    pub max_sqrt_null_space_cost: f64,
    /// Platform force τ_ν of the last sample, N (Fig. 3.3 b).
    pub final_platform_force_n: f64,
    /// Largest |η̇_i| over the active samples, rad/s (Fig. 3.4 c).
    pub max_joint_speed_rad_s: f64,
}

fn arr<const K: usize>(v: &serde_json::Value, key: &str) -> [f64; K] {
    let mut a = [f64::NAN; K];
    if let Some(x) = v.get(key).and_then(|x| x.as_array()) {
        for (o, x) in a.iter_mut().zip(x) {
            *o = x.as_f64().unwrap_or(f64::NAN);
        }
    }
    a
}

fn tick_time(v: &serde_json::Value, what: &str, seq: u32) -> Result<f64, String> {
    v.pointer("/header/tick")
        .and_then(|x| x.as_f64())
        .map(|t| t * etna_contracts::TICK_S)
        .ok_or_else(|| format!("{what} message {seq} lacks its tick"))
}

fn status_samples(recording: &Recording) -> Result<Vec<Sample>, String> {
    let mut out = Vec::new();
    for m in recording.on_topic("etna/rtc/whole_body_status") {
        let v: serde_json::Value = serde_json::from_slice(&m.payload)
            .map_err(|e| format!("whole-body status message {} is not JSON: {e}", m.sequence))?;
        let num = |k: &str| v.get(k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
        out.push(Sample {
            t: tick_time(&v, "whole-body status", m.sequence)?,
            outcome: num("outcome") as u32,
            limit_active: num("limit_active") as u32,
            ee: arr(&v, "ee_pose"),
            ee_des: arr(&v, "ee_pose_des"),
            pose_error: arr(&v, "pose_error"),
            platform_x: arr::<3>(&v, "platform_pose")[0],
            impedance_torque: arr(&v, "impedance_torque"),
            range: arr(&v, "range_torque"),
            null: arr(&v, "null_space_torque"),
            null_reference: arr(&v, "null_space_reference"),
            command: arr(&v, "command"),
            sqrt_jr: num("sqrt_range_cost"),
            sqrt_jn: num("sqrt_null_space_cost"),
        });
    }
    out.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(out)
}

/// (t, η̇) of the arm state samples.
fn joint_speeds(recording: &Recording) -> Result<Vec<(f64, [f64; N_ARM])>, String> {
    let mut out = Vec::new();
    for m in recording.on_topic("etna/hal/arm_state") {
        let v: serde_json::Value = serde_json::from_slice(&m.payload)
            .map_err(|e| format!("arm state message {} is not JSON: {e}", m.sequence))?;
        out.push((tick_time(&v, "arm state", m.sequence)?, arr(&v, "qd")));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(out)
}

fn metrics(
    samples: &[Sample],
    speeds: &[(f64, [f64; N_ARM])],
    settle_s: f64,
) -> Option<WholeBodyMetrics> {
    let active: Vec<&Sample> = samples.iter().filter(|s| s.active()).collect();
    let first = active.first()?;
    let last = samples.last()?;
    let x0 = first.platform_x;
    let mut max_abs_command = [0.0_f64; WHOLE_BODY_NV];
    for s in &active {
        for (m, c) in max_abs_command.iter_mut().zip(&s.command) {
            *m = m.max(c.abs());
        }
    }
    let fold_max = |f: &dyn Fn(&Sample) -> f64| active.iter().map(|s| f(s)).fold(0.0, f64::max);
    let from = first.t;
    Some(WholeBodyMetrics {
        samples: samples.len(),
        active_samples: active.len(),
        active_from_s: Some(from),
        clipped_samples: active
            .iter()
            .filter(|s| s.outcome == whole_body_outcome::CLIPPED)
            .count(),
        hold_fault_samples: active
            .iter()
            .filter(|s| s.outcome == whole_body_outcome::HOLD_FAULT)
            .count(),
        limited_samples: active.iter().filter(|s| s.limit_active != 0).count(),
        max_translation_error_m: active
            .iter()
            .filter(|s| s.t >= settle_s)
            .map(|s| s.translation_error())
            .fold(0.0, f64::max),
        final_translation_error_m: last.translation_error(),
        final_x_error_m: last.pose_error[0],
        platform_x_min_m: active
            .iter()
            .map(|s| s.platform_x - x0)
            .fold(f64::INFINITY, f64::min),
        platform_x_max_m: active
            .iter()
            .map(|s| s.platform_x - x0)
            .fold(f64::NEG_INFINITY, f64::max),
        max_abs_command,
        max_sqrt_range_cost: fold_max(&|s| s.sqrt_jr),
        max_sqrt_null_space_cost: fold_max(&|s| s.sqrt_jn),
        final_platform_force_n: last.command[0],
        max_joint_speed_rad_s: speeds
            .iter()
            .filter(|(t, _)| *t >= from)
            .flat_map(|(_, qd)| qd.iter().map(|x| x.abs()))
            .fold(0.0, f64::max),
    })
}

/// Writes `whole_body` into `metrics.json` and the figures
/// `wbc_ee_x.png` (Fig. 3.3 a, 3.4 a, 3.5 a), `wbc_range_torques.png`
/// (3.3 b), `wbc_null_torques.png` (3.3 c), `wbc_error_norms.png` (3.3 d,
/// 3.5 d), `wbc_platform.png` (3.4 b, c) and `wbc_joint2.png`,
/// `wbc_joint3.png` (3.5 b, c) into `out_dir`; `None` if the controller
/// never ran.
pub fn write(
    recording: &Recording,
    settle_s: f64,
    out_dir: &Path,
) -> Result<Option<WholeBodyMetrics>, String> {
    let samples = status_samples(recording)?;
    let speeds = joint_speeds(recording)?;
    let Some(m) = metrics(&samples, &speeds, settle_s) else {
        return Ok(None);
    };
    let from = m.active_from_s.unwrap_or(0.0);
    let active: Vec<&Sample> = samples.iter().filter(|s| s.active()).collect();
    let series = |f: &dyn Fn(&Sample) -> f64| -> Vec<(f64, f64)> {
        active.iter().map(|s| (s.t, f(s))).collect()
    };
    let err = |e: etna_telemetry::plots::PlotError| e.to_string();
    let x = series(&|s| s.ee[0]);
    let x_des = series(&|s| s.ee_des[0]);
    plot_time_series(
        out_dir.join("wbc_ee_x.png"),
        &[("x desired [m]", &x_des), ("x measured [m]", &x)],
        "End-effector x, whole-body impedance (Fig. 3.3 a, 3.4 a, 3.5 a)",
        "x [m]",
    )
    .map_err(err)?;
    let names = [
        "platform force [N]",
        "joint 1 [N m]",
        "joint 2 [N m]",
        "joint 3 [N m]",
        "joint 4 [N m]",
        "joint 5 [N m]",
        "joint 6 [N m]",
    ];
    for (file, title, pick) in [
        (
            "wbc_range_torques.png",
            "Range-space torques τ_R = (I − N) τ (Fig. 3.3 b)",
            (|s: &Sample, i: usize| s.range[i]) as fn(&Sample, usize) -> f64,
        ),
        (
            "wbc_null_torques.png",
            "Null-space torques τ_N = N τ (Fig. 3.3 c)",
            |s: &Sample, i: usize| s.null[i],
        ),
    ] {
        let curves: Vec<Vec<(f64, f64)>> = (0..WHOLE_BODY_NV)
            .map(|i| series(&|s| pick(s, i)))
            .collect();
        let refs: Vec<(&str, &[(f64, f64)])> = names
            .iter()
            .zip(&curves)
            .map(|(n, c)| (*n, c.as_slice()))
            .collect();
        plot_time_series(out_dir.join(file), &refs, title, "torque").map_err(err)?;
    }
    let jr = series(&|s| s.sqrt_jr);
    let jn = series(&|s| s.sqrt_jn);
    plot_time_series(
        out_dir.join("wbc_error_norms.png"),
        &[("√J_R", &jr), ("√J_N", &jn)],
        "Error norms in the range and null space (Fig. 3.3 d, 3.5 d)",
        "√J",
    )
    .map_err(err)?;
    let platform_x = series(&|s| s.platform_x);
    let joint_speed: Vec<Vec<(f64, f64)>> = (0..N_ARM)
        .map(|j| {
            speeds
                .iter()
                .filter(|(t, _)| *t >= from)
                .map(|(t, qd)| (*t, qd[j]))
                .collect()
        })
        .collect();
    let mut platform_curves: Vec<(String, &[(f64, f64)])> =
        vec![("platform x [m]".into(), platform_x.as_slice())];
    for (j, c) in joint_speed.iter().enumerate() {
        platform_curves.push((format!("joint {} speed [rad/s]", j + 1), c.as_slice()));
    }
    let refs: Vec<(&str, &[(f64, f64)])> = platform_curves
        .iter()
        .map(|(n, c)| (n.as_str(), *c))
        .collect();
    plot_time_series(
        out_dir.join("wbc_platform.png"),
        &refs,
        "Platform x and arm joint speeds (Fig. 3.4 b, c)",
        "m, rad/s",
    )
    .map_err(err)?;
    for (joint, file) in [(2, "wbc_joint2.png"), (3, "wbc_joint3.png")] {
        let i = joint; // v = (ν, η̇): joint j is entry j
        let imp = series(&|s| s.impedance_torque[i]);
        let nref = series(&|s| s.null_reference[i]);
        let range = series(&|s| s.range[i]);
        let null = series(&|s| s.null[i]);
        let total = series(&|s| s.range[i] + s.null[i]);
        let cmd = series(&|s| s.command[i]);
        plot_time_series(
            out_dir.join(file),
            &[
                ("Jᵀ F_imp", &imp),
                ("N τ_N,des", &nref),
                ("τ_R", &range),
                ("τ_N", &null),
                ("τ_R + τ_N", &total),
                ("g + τ (command)", &cmd),
            ],
            &format!(
                "Joint {joint} torques (Fig. 3.5 {})",
                if joint == 2 { "b" } else { "c" }
            ),
            "torque [N m]",
        )
        .map_err(err)?;
    }
    let value = serde_json::to_value(&m).map_err(|e| e.to_string())?;
    crate::metrics_file::write_metrics_block(out_dir, "whole_body", &value)?;
    Ok(Some(m))
}
