//! Whole-body tracking metrics from a recording
//! (`etna/rtc/whole_body_tracking_status`): the end-effector RMSE of
//! Exp. 3.7 (Fig. 3.14–3.15), the steering reference and what was sent
//! (Fig. 3.16), the end-of-trajectory regulation and the storage function
//! V_{x,y} in its three parts (Fig. 3.22–3.23), with plots.

use etna_contracts::{tracking_outcome, tracking_steering, WHOLE_BODY_NV};
use etna_telemetry::mcap_reader::Recording;
use etna_telemetry::plots::{plot_time_series, plot_xy_layers, XyLayer, XyStyle};
use serde::Serialize;
use std::path::Path;

/// The recorded topic.
pub const TOPIC: &str = "etna/rtc/whole_body_tracking_status";

/// One status sample (the fields the metrics and plots use).
#[derive(Debug, Clone, Copy, Default)]
struct Sample {
    t: f64,
    outcome: u32,
    steering_flags: u32,
    ee: [f64; 6],
    ee_des: [f64; 6],
    pose_error: [f64; 6],
    storage: [f64; 3],
    platform: [f64; 3],
    reference: [f64; 3],
    sent: [f64; 3],
    nu: f64,
    command: [f64; WHOLE_BODY_NV],
}

impl Sample {
    fn active(&self) -> bool {
        self.outcome != tracking_outcome::INACTIVE
    }

    fn tracking(&self) -> bool {
        self.outcome == tracking_outcome::TRACKING
            || self.outcome == tracking_outcome::STEERING_HELD
    }

    fn translation_error(&self) -> f64 {
        norm(&self.pose_error[..3])
    }

    fn rotation_error(&self) -> f64 {
        norm(&self.pose_error[3..])
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The `whole_body_tracking` block of `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WholeBodyTrackingMetrics {
    /// Status samples.
    pub samples: usize,
    /// Samples with the controller running.
    pub active_samples: usize,
    /// First time it ran, s.
    pub active_from_s: Option<f64>,
    /// Samples tracking (steering from (3.79) or held).
    pub tracking_samples: usize,
    /// Samples regulating after the end of the trajectory.
    pub regulating_samples: usize,
    /// Active samples without a task (gravity compensation only).
    pub hold_fault_samples: usize,
    /// Samples the steering was not consistent / rate limited / ν_ref cut.
    pub inconsistent_samples: usize,
    pub rate_limited_samples: usize,
    pub speed_limited_samples: usize,
    /// RMSE of ‖p − p_des‖ over the tracking samples after the settling
    /// time (Exp. 3.7: 2.2 cm velocity interface, 4.8 cm torque), m.
    pub rmse_translation_m: f64,
    /// RMSE of ‖(ψ̃, θ̃, ϕ̃)‖ over the same samples (Exp. 3.7: 4.6°, 9.9°), deg.
    pub rmse_rotation_deg: f64,
    /// RMSE per task coordinate (x̃, ỹ, z̃ in m; ψ̃, θ̃, ϕ̃ in deg) over the
    /// same samples, the bars of Fig. 3.15.
    pub rmse_per_coordinate: [f64; 6],
    /// Largest ‖p − p_des‖ while tracking, m.
    pub max_translation_error_m: f64,
    /// ‖p − p_des‖ and ‖angle error‖ of the last sample, m and deg.
    pub final_translation_error_m: f64,
    pub final_rotation_deg: f64,
    /// ‖p − p_des‖ when the regulation started, m.
    pub translation_error_at_stop_m: Option<f64>,
    /// Largest |ν_ref| of the controller and largest |ν| sent, m/s.
    pub max_nu_reference_m_s: f64,
    pub max_nu_sent_m_s: f64,
    /// Platform path length while active, m.
    pub platform_path_m: f64,
    /// V_{x,y} at the start of the tracking, at the stop and at the end, J.
    pub storage_start_j: f64,
    pub storage_at_stop_j: Option<f64>,
    pub storage_final_j: f64,
    /// Largest |g + τ| per entry of v = (ν, η̇) (N, then N m).
    pub max_abs_command: [f64; WHOLE_BODY_NV],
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

fn status_samples(recording: &Recording) -> Result<Vec<Sample>, String> {
    let mut out = Vec::new();
    for m in recording.on_topic(TOPIC) {
        let v: serde_json::Value = serde_json::from_slice(&m.payload).map_err(|e| {
            format!(
                "whole-body tracking status message {} is not JSON: {e}",
                m.sequence
            )
        })?;
        let num = |k: &str| v.get(k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
        let t = v
            .pointer("/header/tick")
            .and_then(|x| x.as_f64())
            .map(|t| t * etna_contracts::TICK_S)
            .ok_or_else(|| {
                format!(
                    "whole-body tracking status message {} lacks its tick",
                    m.sequence
                )
            })?;
        out.push(Sample {
            t,
            outcome: num("outcome") as u32,
            steering_flags: num("steering_flags") as u32,
            ee: arr(&v, "ee_pose"),
            ee_des: arr(&v, "ee_pose_des"),
            pose_error: arr(&v, "pose_error"),
            storage: arr(&v, "storage"),
            platform: arr(&v, "platform_pose"),
            reference: arr(&v, "steering_reference"),
            sent: arr(&v, "steering_sent"),
            nu: num("nu"),
            command: arr(&v, "command"),
        });
    }
    Ok(out)
}

fn metrics(samples: &[Sample], settle_s: f64) -> Option<WholeBodyTrackingMetrics> {
    let active: Vec<&Sample> = samples.iter().filter(|s| s.active()).collect();
    let first = active.first()?;
    let last = active.last()?;
    let from = first.t + settle_s;
    let tracked: Vec<&&Sample> = active
        .iter()
        .filter(|s| s.tracking() && s.t >= from)
        .collect();
    let rms = |f: &dyn Fn(&Sample) -> f64| {
        if tracked.is_empty() {
            return f64::NAN;
        }
        (tracked.iter().map(|s| f(s).powi(2)).sum::<f64>() / tracked.len() as f64).sqrt()
    };
    let count = |f: &dyn Fn(&Sample) -> bool| active.iter().filter(|s| f(s)).count();
    let stop = active
        .iter()
        .find(|s| s.outcome == tracking_outcome::REGULATING);
    let mut max_abs_command = [0.0_f64; WHOLE_BODY_NV];
    for s in &active {
        for (m, c) in max_abs_command.iter_mut().zip(&s.command) {
            *m = m.max(c.abs());
        }
    }
    let platform_path_m = active
        .windows(2)
        .map(|w| (w[1].platform[0] - w[0].platform[0]).hypot(w[1].platform[1] - w[0].platform[1]))
        .sum();
    let total = |s: &Sample| s.storage.iter().sum::<f64>();
    Some(WholeBodyTrackingMetrics {
        samples: samples.len(),
        active_samples: active.len(),
        active_from_s: Some(first.t),
        tracking_samples: count(&|s| s.tracking()),
        regulating_samples: count(&|s| s.outcome == tracking_outcome::REGULATING),
        hold_fault_samples: count(&|s| {
            s.outcome == tracking_outcome::HOLD_FAULT || s.outcome == tracking_outcome::ZERO_TORQUE
        }),
        inconsistent_samples: count(&|s| s.steering_flags & tracking_steering::CONSISTENT == 0),
        rate_limited_samples: count(&|s| s.steering_flags & tracking_steering::RATE_LIMITED != 0),
        speed_limited_samples: count(&|s| s.steering_flags & tracking_steering::SPEED_LIMITED != 0),
        rmse_translation_m: rms(&|s| s.translation_error()),
        rmse_rotation_deg: rms(&|s| s.rotation_error()).to_degrees(),
        rmse_per_coordinate: std::array::from_fn(|i| {
            let r = rms(&|s| s.pose_error[i]);
            if i < 3 {
                r
            } else {
                r.to_degrees()
            }
        }),
        max_translation_error_m: tracked
            .iter()
            .map(|s| s.translation_error())
            .fold(0.0, f64::max),
        final_translation_error_m: last.translation_error(),
        final_rotation_deg: last.rotation_error().to_degrees(),
        translation_error_at_stop_m: stop.map(|s| s.translation_error()),
        max_nu_reference_m_s: active
            .iter()
            .map(|s| s.reference[2].abs())
            .fold(0.0, f64::max),
        max_nu_sent_m_s: active.iter().map(|s| s.sent[2].abs()).fold(0.0, f64::max),
        platform_path_m,
        storage_start_j: total(first),
        storage_at_stop_j: stop.map(|s| total(s)),
        storage_final_j: total(last),
        max_abs_command,
    })
}

/// Writes `whole_body_tracking` into `metrics.json` and the figures
/// `wbt_path.png` (Fig. 3.13, top view), `wbt_ee.png` (Fig. 3.12),
/// `wbt_errors.png` (Fig. 3.14), `wbt_error_norms.png` (Fig. 3.20),
/// `wbt_steering.png` (Fig. 3.16, 3.21),
/// `wbt_arm_torques.png` (Fig. 3.17 a) and `wbt_storage.png` (Fig. 3.23)
/// into `out_dir`; `None` if the controller never ran.
pub fn write(
    recording: &Recording,
    settle_s: f64,
    out_dir: &Path,
) -> Result<Option<WholeBodyTrackingMetrics>, String> {
    let samples = status_samples(recording)?;
    let Some(m) = metrics(&samples, settle_s) else {
        return Ok(None);
    };
    let active: Vec<&Sample> = samples.iter().filter(|s| s.active()).collect();
    let series = |f: &dyn Fn(&Sample) -> f64| -> Vec<(f64, f64)> {
        active.iter().map(|s| (s.t, f(s))).collect()
    };
    let err = |e: etna_telemetry::plots::PlotError| e.to_string();
    let xy = |f: &dyn Fn(&Sample) -> (f64, f64)| -> Vec<(f64, f64)> {
        active.iter().map(|s| f(s)).collect()
    };
    let ee_des = xy(&|s| (s.ee_des[0], s.ee_des[1]));
    let ee = xy(&|s| (s.ee[0], s.ee[1]));
    let platform = xy(&|s| (s.platform[0], s.platform[1]));
    plot_xy_layers(
        out_dir.join("wbt_path.png"),
        &[
            XyLayer {
                label: "end effector desired",
                points: &ee_des,
                style: XyStyle::Dashed,
                color: 7,
            },
            XyLayer {
                label: "end effector",
                points: &ee,
                style: XyStyle::Line,
                color: 0,
            },
            XyLayer {
                label: "platform centre",
                points: &platform,
                style: XyStyle::Line,
                color: 1,
            },
        ],
        "Whole-body tracking: top view (Fig. 3.13)",
    )
    .map_err(err)?;
    let names = ["x", "y", "z", "ψ", "θ", "ϕ"];
    let desired: Vec<Vec<(f64, f64)>> = (0..6).map(|i| series(&|s| s.ee_des[i])).collect();
    let measured: Vec<Vec<(f64, f64)>> = (0..6).map(|i| series(&|s| s.ee[i])).collect();
    let mut curves: Vec<(String, &[(f64, f64)])> = Vec::new();
    for i in [0, 1, 2, 3] {
        curves.push((format!("{} desired", names[i]), &desired[i]));
        curves.push((format!("{} measured", names[i]), &measured[i]));
    }
    let refs: Vec<(&str, &[(f64, f64)])> = curves.iter().map(|(n, c)| (n.as_str(), *c)).collect();
    plot_time_series(
        out_dir.join("wbt_ee.png"),
        &refs,
        "End-effector trajectory (x, y, z in m, ψ in rad; Fig. 3.12)",
        "m, rad",
    )
    .map_err(err)?;
    let errors: Vec<Vec<(f64, f64)>> = (0..6).map(|i| series(&|s| s.pose_error[i])).collect();
    let labels = ["x̃ [m]", "ỹ [m]", "z̃ [m]", "ψ̃ [rad]", "θ̃ [rad]", "ϕ̃ [rad]"];
    let refs: Vec<(&str, &[(f64, f64)])> = labels
        .iter()
        .zip(&errors)
        .map(|(n, c)| (*n, c.as_slice()))
        .collect();
    plot_time_series(
        out_dir.join("wbt_errors.png"),
        &refs,
        "End-effector errors (Fig. 3.14, 3.22)",
        "m, rad",
    )
    .map_err(err)?;
    let translation = series(&|s| s.translation_error());
    let rotation = series(&|s| s.rotation_error());
    plot_time_series(
        out_dir.join("wbt_error_norms.png"),
        &[
            ("|x̃_trans| [m]", &translation),
            ("|x̃_rot| [rad]", &rotation),
        ],
        "End-effector error norms (Fig. 3.20)",
        "m, rad",
    )
    .map_err(err)?;
    let beta_ref = series(&|s| s.reference[0]);
    let beta_sent = series(&|s| s.sent[0]);
    let kappa_ref = series(&|s| s.reference[1]);
    let kappa_sent = series(&|s| s.sent[1]);
    let nu_ref = series(&|s| s.reference[2]);
    let nu_sent = series(&|s| s.sent[2]);
    let nu = series(&|s| s.nu);
    plot_time_series(
        out_dir.join("wbt_steering.png"),
        &[
            ("β_ref [rad]", &beta_ref),
            ("β sent [rad]", &beta_sent),
            ("κ_ref [1/m]", &kappa_ref),
            ("κ sent [1/m]", &kappa_sent),
            ("ν_ref [m/s]", &nu_ref),
            ("ν sent [m/s]", &nu_sent),
            ("ν measured [m/s]", &nu),
        ],
        "Platform reference (Fig. 3.16)",
        "rad, 1/m, m/s",
    )
    .map_err(err)?;
    let torques: Vec<Vec<(f64, f64)>> = (1..4).map(|i| series(&|s| s.command[i])).collect();
    let force = series(&|s| s.command[0]);
    plot_time_series(
        out_dir.join("wbt_arm_torques.png"),
        &[
            ("platform force τ_ν [N]", &force),
            ("joint 1 [N m]", &torques[0]),
            ("joint 2 [N m]", &torques[1]),
            ("joint 3 [N m]", &torques[2]),
        ],
        "Commanded platform force and arm torques (Fig. 3.17 a)",
        "N, N m",
    )
    .map_err(err)?;
    let kinetic = series(&|s| s.storage[0]);
    let task = series(&|s| s.storage[1]);
    let null = series(&|s| s.storage[2]);
    let total = series(&|s| s.storage.iter().sum());
    plot_time_series(
        out_dir.join("wbt_storage.png"),
        &[
            ("V_x,y", &total),
            ("kinetic ½ sᵀMs", &kinetic),
            ("task ½ x̃ᵀK_x x̃", &task),
            ("null space ½ q̃ᵀGq̃", &null),
        ],
        "Storage function V_x,y (3.76) and its parts (Fig. 3.23)",
        "J",
    )
    .map_err(err)?;
    let value = serde_json::to_value(&m).map_err(|e| e.to_string())?;
    crate::metrics_file::write_metrics_block(out_dir, "whole_body_tracking", &value)?;
    Ok(Some(m))
}
