//! Arm controller metrics from a recording (`etna/rtc/arm_status`): the
//! joint tracking errors of the GTC (Exp. 3.9, Fig. 3.24–3.25), the static
//! deflection under scripted external joint torques (Exp. 3.10, Fig. 3.26 d)
//! and the momentum observer against the applied torques (Exp. 3.11,
//! Fig. 3.27–3.28 f), with plots.

use etna_contracts::arm_control_mode;
use etna_telemetry::mcap_reader::Recording;
use etna_telemetry::plots::plot_time_series;
use serde::Serialize;
use std::path::Path;

/// Joints evaluated (the Jaco2).
const N: usize = 6;

/// A scripted external joint torque: τ_ext on each joint over [start, start + duration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointTorqueWindow {
    pub start_s: f64,
    pub duration_s: f64,
    pub torque: [f64; N],
}

/// One arm status sample.
#[derive(Debug, Clone, Copy, Default)]
struct StatusSample {
    t: f64,
    mode: u32,
    position_error_norm: f64,
    velocity_error_norm: f64,
    position_error: [f64; N],
    tau_ext_estimate: [f64; N],
    v_gtc: f64,
    refused_switches: u32,
    reference_faults: u32,
}

/// Per loaded joint of one torque window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowJoint {
    /// Joint number, 1-based.
    pub joint: usize,
    /// Applied τ_ext, N m.
    pub applied_nm: f64,
    /// Mean η̃ over the second half of the window, rad (the deflection).
    pub deflection_rad: f64,
    /// Mean η̃ over the 0.5 s before the window, rad (the error without τ_ext).
    pub baseline_rad: f64,
    /// Mean observer estimate over the second half of the window, N m.
    pub estimate_nm: f64,
    /// |τ̂ − τ_ext| / |τ_ext| 0.2 s after the window started.
    pub estimate_error_at_0_2_s: f64,
    /// Time after the window start from which |τ̂ − τ_ext| ≤ 5 % |τ_ext| until its end, s.
    pub observer_settling_s: Option<f64>,
}

/// The arm block of `metrics.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmMetrics {
    /// Status samples.
    pub samples: usize,
    /// Samples with the GTC active.
    pub gtc_samples: usize,
    /// First time the GTC was active, s.
    pub gtc_from_s: Option<f64>,
    /// RMSE of ‖η̃‖ over the GTC samples after the settling time, rad.
    pub rmse_position_rad: f64,
    /// RMSE of ‖η̃̇‖ over the same samples, rad/s.
    pub rmse_velocity_rad_s: f64,
    /// Largest ‖η̃‖ over them, rad.
    pub max_position_error_rad: f64,
    /// ‖η̃‖ of the last sample, rad.
    pub final_position_error_rad: f64,
    /// V_GTC of the last sample, J.
    pub final_v_gtc: f64,
    /// Refused mode requests (last status).
    pub refused_switches: u32,
    /// Reference faults (last status).
    pub reference_faults: u32,
    /// The scripted torque windows, joint by joint.
    pub windows: Vec<WindowJoint>,
}

fn status_samples(recording: &Recording) -> Result<Vec<StatusSample>, String> {
    let mut out = Vec::new();
    for m in recording.on_topic("etna/rtc/arm_status") {
        let v: serde_json::Value = serde_json::from_slice(&m.payload)
            .map_err(|e| format!("arm status message {} is not JSON: {e}", m.sequence))?;
        let num = |p: &str| v.pointer(p).and_then(|x| x.as_f64());
        let arr = |p: &str| {
            let mut a = [0.0; N];
            for (i, x) in a.iter_mut().enumerate() {
                *x = num(&format!("{p}/{i}")).unwrap_or(f64::NAN);
            }
            a
        };
        let Some(tick) = num("/header/tick") else {
            return Err(format!("arm status message {} lacks its tick", m.sequence));
        };
        out.push(StatusSample {
            t: tick * etna_contracts::TICK_S,
            mode: num("/mode").unwrap_or(0.0) as u32,
            position_error_norm: num("/position_error_norm").unwrap_or(f64::NAN),
            velocity_error_norm: num("/velocity_error_norm").unwrap_or(f64::NAN),
            position_error: arr("/position_error"),
            tau_ext_estimate: arr("/tau_ext_estimate"),
            v_gtc: num("/v_gtc").unwrap_or(0.0),
            refused_switches: num("/refused_switches").unwrap_or(0.0) as u32,
            reference_faults: num("/reference_faults").unwrap_or(0.0) as u32,
        });
    }
    out.sort_by(|a, b| a.t.total_cmp(&b.t));
    Ok(out)
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

fn window_joints(samples: &[StatusSample], w: &JointTorqueWindow) -> Vec<WindowJoint> {
    let end = w.start_s + w.duration_s;
    let half = w.start_s + 0.5 * w.duration_s;
    (0..N)
        .filter(|&j| w.torque[j] != 0.0)
        .map(|j| {
            let applied = w.torque[j];
            let in_range = |a: f64, b: f64| samples.iter().filter(move |s| s.t >= a && s.t < b);
            let rel = |s: &StatusSample| (s.tau_ext_estimate[j] - applied).abs() / applied.abs();
            let at_02 = in_range(w.start_s + 0.2, end).next().map_or(f64::NAN, rel);
            // The last sample in the window outside the 5 % band.
            let last_out = in_range(w.start_s, end).rfind(|s| rel(s) > 0.05);
            let settling = match last_out {
                None => Some(0.0),
                Some(s) if s.t + 2e-3 < end => Some(s.t + 1e-3 - w.start_s),
                Some(_) => None,
            };
            WindowJoint {
                joint: j + 1,
                applied_nm: applied,
                deflection_rad: mean(in_range(half, end).map(|s| s.position_error[j])),
                baseline_rad: mean(
                    in_range(w.start_s - 0.5, w.start_s).map(|s| s.position_error[j]),
                ),
                estimate_nm: mean(in_range(half, end).map(|s| s.tau_ext_estimate[j])),
                estimate_error_at_0_2_s: at_02,
                observer_settling_s: settling,
            }
        })
        .collect()
}

/// Metrics of the arm controller in `recording`; `None` if it never ran the GTC
/// and no torque windows were scripted.
fn metrics(
    recording: &Recording,
    settle_s: f64,
    windows: &[JointTorqueWindow],
) -> Result<Option<(ArmMetrics, Vec<StatusSample>)>, String> {
    let samples = status_samples(recording)?;
    let gtc: Vec<&StatusSample> = samples
        .iter()
        .filter(|s| s.mode == arm_control_mode::GTC)
        .collect();
    if samples.is_empty() || (gtc.is_empty() && windows.is_empty()) {
        return Ok(None);
    }
    let scored: Vec<&&StatusSample> = gtc.iter().filter(|s| s.t >= settle_s).collect();
    let rms = |f: fn(&StatusSample) -> f64| {
        if scored.is_empty() {
            f64::NAN
        } else {
            (scored.iter().map(|s| f(s).powi(2)).sum::<f64>() / scored.len() as f64).sqrt()
        }
    };
    let last = samples.last().copied().unwrap_or_default();
    let m = ArmMetrics {
        samples: samples.len(),
        gtc_samples: gtc.len(),
        gtc_from_s: gtc.first().map(|s| s.t),
        rmse_position_rad: rms(|s| s.position_error_norm),
        rmse_velocity_rad_s: rms(|s| s.velocity_error_norm),
        max_position_error_rad: scored
            .iter()
            .map(|s| s.position_error_norm)
            .fold(0.0, f64::max),
        final_position_error_rad: last.position_error_norm,
        final_v_gtc: last.v_gtc,
        refused_switches: last.refused_switches,
        reference_faults: last.reference_faults,
        windows: windows
            .iter()
            .flat_map(|w| window_joints(&samples, w))
            .collect(),
    };
    Ok(Some((m, samples)))
}

/// Writes `arm_metrics.json` (merged into `metrics.json` as `arm`),
/// `arm_errors.png`, `arm_joint_errors.png` and, with torque windows,
/// `arm_observer.png` into `out_dir`.
pub fn write(
    recording: &Recording,
    settle_s: f64,
    windows: &[JointTorqueWindow],
    out_dir: &Path,
) -> Result<Option<ArmMetrics>, String> {
    let Some((m, samples)) = metrics(recording, settle_s, windows)? else {
        return Ok(None);
    };
    let series = |f: &dyn Fn(&StatusSample) -> f64| -> Vec<(f64, f64)> {
        samples.iter().map(|s| (s.t, f(s))).collect()
    };
    let pe = series(&|s| s.position_error_norm);
    let ve = series(&|s| s.velocity_error_norm);
    plot_time_series(
        out_dir.join("arm_errors.png"),
        &[
            ("position error norm [rad]", &pe),
            ("velocity error norm [rad/s]", &ve),
        ],
        "Arm joint tracking errors (Fig. 3.25 b, c)",
        "error norm",
    )
    .map_err(|e| e.to_string())?;
    let joints: Vec<Vec<(f64, f64)>> = (0..3)
        .map(|j| series(&|s: &StatusSample| s.position_error[j]))
        .collect();
    plot_time_series(
        out_dir.join("arm_joint_errors.png"),
        &[
            ("joint 1", &joints[0]),
            ("joint 2", &joints[1]),
            ("joint 3", &joints[2]),
        ],
        "Joint position errors, joints 1–3 (Fig. 3.26 d, 3.27 g)",
        "error [rad]",
    )
    .map_err(|e| e.to_string())?;
    if !windows.is_empty() {
        let est: Vec<Vec<(f64, f64)>> = (0..3)
            .map(|j| series(&|s: &StatusSample| s.tau_ext_estimate[j]))
            .collect();
        let applied: Vec<Vec<(f64, f64)>> = (0..3)
            .map(|j| {
                series(&|s: &StatusSample| {
                    windows
                        .iter()
                        .filter(|w| s.t >= w.start_s && s.t < w.start_s + w.duration_s)
                        .map(|w| w.torque[j])
                        .sum()
                })
            })
            .collect();
        plot_time_series(
            out_dir.join("arm_observer.png"),
            &[
                ("estimate, joint 1", &est[0]),
                ("estimate, joint 2", &est[1]),
                ("estimate, joint 3", &est[2]),
                ("applied, joint 1", &applied[0]),
                ("applied, joint 2", &applied[1]),
                ("applied, joint 3", &applied[2]),
            ],
            "Momentum observer vs applied joint torques (Fig. 3.27 f)",
            "torque [N m]",
        )
        .map_err(|e| e.to_string())?;
    }
    let value = serde_json::to_value(&m).map_err(|e| e.to_string())?;
    crate::metrics_file::write_metrics_block(out_dir, "arm", &value)?;
    Ok(Some(m))
}
