//! Scenario results computed from a recording: tracking metrics against the
//! scenario's reference trajectory (after the settling time) and plots. The
//! in-process runner and the process graph both go through this, so their
//! `metrics.json` are comparable byte for byte.

use crate::allocation::AllocationMetrics;
use crate::slip::SlipMetrics;
use crate::tracking::{tracking_errors, ReferenceTimes, TrackingMetrics};
use etna_control::trajectory::{PlatformTrajectory, Trajectory};
use etna_telemetry::mcap_reader::{read_recording, Recording};
use etna_telemetry::plots::{plot_time_series, plot_xy_path};
use std::path::Path;

/// Ground-truth samples (t, x, y, θ) of a recording, in tick order; t is the
/// HAL tick × 1 ms, i.e. time since the graph started on either clock.
pub fn ground_truth_track(recording: &Recording) -> Result<Vec<(f64, f64, f64, f64)>, String> {
    let mut track = Vec::new();
    for m in recording.on_topic("etna/hal/ground_truth") {
        let v: serde_json::Value = serde_json::from_slice(&m.payload)
            .map_err(|e| format!("ground truth message {} is not JSON: {e}", m.sequence))?;
        let num = |p: &str| v.pointer(p).and_then(|x| x.as_f64());
        let (Some(stamp), Some(x), Some(y), Some(theta)) = (
            num("/header/tick"),
            num("/position/0"),
            num("/position/1"),
            num("/orientation_rpy/2"),
        ) else {
            return Err(format!(
                "ground truth message {} lacks pose fields",
                m.sequence
            ));
        };
        track.push((stamp * etna_contracts::TICK_S, x, y, theta));
    }
    track.sort_by(|a, b| a.0.total_cmp(&b.0));
    Ok(track)
}

/// The reference time τ(t) the tracking controller reported on
/// `etna/obc/tracking` (τ = t for a run without tracking samples, e.g. a
/// whole-body controller's).
pub fn reference_times(recording: &Recording) -> ReferenceTimes {
    let pairs = recording
        .on_topic("etna/obc/tracking")
        .filter_map(|m| {
            let v: serde_json::Value = serde_json::from_slice(&m.payload).ok()?;
            let tick = v.pointer("/header/tick")?.as_f64()?;
            Some((
                tick * etna_contracts::TICK_S,
                v.pointer("/reference_time")?.as_f64()?,
            ))
        })
        .collect();
    ReferenceTimes::new(pairs)
}

/// What a scenario run produced.
#[derive(Debug, Clone)]
pub struct ScenarioResults {
    /// Tracking metrics after the settling time.
    pub metrics: TrackingMetrics,
    /// Messages per channel in the recording.
    pub channel_counts: Vec<(String, u64)>,
    /// `true` if the recording had its summary and footer.
    pub complete: bool,
    /// Slip against Eq. (4.2) when the run shows wheel slip ([`crate::slip`]).
    pub slip: Option<SlipMetrics>,
    /// Torque-interface metrics of a torque-mode run ([`crate::allocation`]).
    pub allocation: Option<AllocationMetrics>,
    /// WO distance errors ([`crate::odometry_distance`]), when the runner asked for them.
    pub odometry_distance: Option<crate::odometry_distance::DistanceReport>,
    /// R² of the DNN's predictions in an LB-MPC run ([`crate::lbmpc_prediction`]).
    pub lbmpc_prediction: Option<crate::lbmpc_prediction::PredictionMetrics>,
    /// Arm controller metrics ([`crate::arm_tracking`]), when the runner asked for them.
    pub arm: Option<crate::arm_tracking::ArmMetrics>,
    /// Whole-body impedance metrics ([`crate::whole_body`]), when the runner asked for them.
    pub whole_body: Option<crate::whole_body::WholeBodyMetrics>,
    /// Whole-body tracking metrics ([`crate::whole_body_tracking`]), when the runner asked for them.
    pub whole_body_tracking: Option<crate::whole_body_tracking::WholeBodyTrackingMetrics>,
}

/// Reads `recording_path`, computes the tracking metrics against `trajectory`,
/// writes `metrics.json`, `tracking_path.png` and `tracking_error.png` into `out_dir`.
pub fn evaluate(
    recording_path: &Path,
    platform: &etna_model::PlatformModel,
    trajectory: &Trajectory,
    settle_s: f64,
    out_dir: &Path,
) -> Result<ScenarioResults, String> {
    let recording = read_recording(recording_path).map_err(|e| e.to_string())?;
    let track = ground_truth_track(&recording)?;
    if track.is_empty() {
        return Err(format!(
            "{}: no ground truth recorded",
            recording_path.display()
        ));
    }
    let end = trajectory.duration();
    let tau = reference_times(&recording);
    let reference = |t: f64| {
        let tau = tau.at(t);
        (tau <= end + 1e-9).then(|| {
            let r = trajectory.sample(tau);
            (r.x, r.y, r.theta)
        })
    };
    let metrics = TrackingMetrics::compute(&track, reference, settle_s);
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    metrics
        .write_json(out_dir.join("metrics.json"))
        .map_err(|e| format!("cannot write metrics.json: {e}"))?;
    let slip = crate::slip::write(&recording, settle_s, out_dir)?;
    let allocation = crate::allocation::write(&recording, platform, out_dir)?;
    let lbmpc_prediction = crate::lbmpc_prediction::write(&recording, settle_s, out_dir)?;

    let t_end = tau.at(track.last().map(|p| p.0).unwrap_or(0.0)).min(end);
    let n = (t_end / 0.05).ceil() as usize;
    let ref_path: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let r = trajectory.sample(i as f64 * 0.05);
            (r.x, r.y)
        })
        .collect();
    let actual: Vec<(f64, f64)> = track.iter().map(|p| (p.1, p.2)).collect();
    plot_xy_path(
        out_dir.join("tracking_path.png"),
        &ref_path,
        &actual,
        "Reference and ground-truth path",
    )
    .map_err(|e| e.to_string())?;
    let errors = tracking_errors(&track, reference, 0.0);
    if errors.is_empty() {
        return Err(format!(
            "{}: the ground truth does not overlap the reference trajectory (0 … {end:.1} s)",
            recording_path.display()
        ));
    }
    let ex: Vec<(f64, f64)> = errors.iter().map(|e| (e.t, e.body_x)).collect();
    let ey: Vec<(f64, f64)> = errors.iter().map(|e| (e.t, e.body_y)).collect();
    let et: Vec<(f64, f64)> = errors.iter().map(|e| (e.t, e.translation())).collect();
    plot_time_series(
        out_dir.join("tracking_error.png"),
        &[
            ("body x error", &ex),
            ("body y error", &ey),
            ("translational error", &et),
        ],
        "Tracking error (Eq. 4.34)",
        "error [m]",
    )
    .map_err(|e| e.to_string())?;
    let channel_counts = recording
        .channels
        .iter()
        .map(|c| (c.topic.clone(), c.message_count))
        .collect();
    Ok(ScenarioResults {
        metrics,
        channel_counts,
        complete: recording.complete,
        slip,
        allocation,
        odometry_distance: None,
        lbmpc_prediction,
        arm: None,
        whole_body: None,
        whole_body_tracking: None,
    })
}
