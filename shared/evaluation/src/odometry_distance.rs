//! Distance error of wheel odometry against the distance travelled (§4.1.3,
//! Fig. 4.6 a/b), computed offline from a recording (so also from a replay):
//!
//! - plain WO: the body twist v̄ of the wheel kinematics (Eq. 2.9);
//! - calibrated slip-aware WO: v = v̄ − C_b p (Eq. 4.1/4.28) with a fixed,
//!   calibrated p;
//! - online-adapted WO: the same with p of the See+13-style adaption
//!   (`etna_estimation::slip_adaption`, ~2 m segments against the reference
//!   pose `etna/hal/ground_truth`), started from `p0` (Table 4.1 in §4.1.3);
//! - the pose estimator's position error (`etna/obc/pose`).
//!
//! The distance error of a WO variant is its integrated path length
//! ∫‖(v_x, v_y)‖ dt minus the true path length (ground-truth positions); the
//! attitude (roll, pitch) for the gravity terms of Eq. (4.2) is the ground
//! truth's, ρ̄ = 0. Regions of loosened soil (rectangles) mark where the
//! adapted p2 is expected to rise.

use etna_contracts::{GroundTruth, PlatformState, Pose, Sample, TICK_S};
use etna_estimation::slip_adaption::{slip_aware_twist, SlipAdaption, SlipAdaptionConfig};
use etna_model::platform::WheelOdometry;
use etna_model::slip::{SlipFit, SlipObservation};
use etna_model::PlatformModel;
use etna_telemetry::mcap_reader::Recording;
use etna_telemetry::plots::plot_time_series;
use serde::Serialize;
use std::path::Path;

/// What the report needs beside the recording.
#[derive(Debug, Clone)]
pub struct DistanceReportConfig {
    /// p of the calibrated slip-aware WO; `None`: calibrated on this
    /// recording's first `calibration_distance_m` outside loosened soil (a
    /// calibration drive at the start of the run) by the least-squares fit
    /// of Eq. (4.2) against the ground-truth body velocity.
    pub calibrated: Option<[f64; 6]>,
    /// Length of the calibration drive when `calibrated` is `None`, m.
    pub calibration_distance_m: f64,
    /// Starting p of the online adaption.
    pub adaption_start: [f64; 6],
    /// The online adaption's settings (`enabled` is ignored).
    pub adaption: SlipAdaptionConfig,
    /// Loosened-soil rectangles [x_min, x_max, y_min, y_max], m.
    pub loosened: Vec<[f64; 4]>,
}

/// One point of the curves, at a ground-truth sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DistancePoint {
    /// Time, s.
    pub t: f64,
    /// True distance travelled, m.
    pub distance: f64,
    /// Distance errors (WO − true) of plain, calibrated and adapted WO, m.
    pub error_plain: f64,
    /// See `error_plain`.
    pub error_calibrated: f64,
    /// See `error_plain`.
    pub error_adapted: f64,
    /// The adapted p at this point.
    pub adapted_p: [f64; 6],
    /// The reference position lies on loosened soil.
    pub on_loosened: bool,
}

/// The adapted p2 over a part of the drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct P2Behaviour {
    /// p2 when the rover first entered loosened soil.
    pub at_first_entry: f64,
    /// Largest p2 while on loosened soil (or shortly after, within one segment).
    pub max_on_loosened: f64,
    /// p2 at the end of the drive.
    pub at_end: f64,
    /// Smallest p2 after the first loosened patch was left.
    pub min_after_loosened: f64,
    /// Distance driven on loosened soil, m.
    pub loosened_distance: f64,
}

/// `odometry_distance` of metrics.json.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DistanceReport {
    /// True distance travelled, m.
    pub distance_m: f64,
    /// Final distance error of plain WO, m.
    pub final_error_plain_m: f64,
    /// Final distance error of the calibrated slip-aware WO, m.
    pub final_error_calibrated_m: f64,
    /// Final distance error of the online-adapted WO, m.
    pub final_error_adapted_m: f64,
    /// |calibrated| / |plain| final error.
    pub calibrated_to_plain_ratio: f64,
    /// Calibrated p and where it came from.
    pub calibrated_p: [f64; 6],
    /// See `calibrated_p`.
    pub calibration_source: String,
    /// The adaption's start and end p.
    pub adaption_start_p: [f64; 6],
    /// See `adaption_start_p`.
    pub adapted_p_end: [f64; 6],
    /// Segments fused and rejected/discarded by the adaption.
    pub adaption_segments: (u64, u64),
    /// p2 behaviour around loosened soil (None without any).
    pub p2: Option<P2Behaviour>,
    /// Pose-estimator position error: final and largest, m, and the final as
    /// a fraction of the distance.
    pub estimator_final_error_m: Option<f64>,
    /// See `estimator_final_error_m`.
    pub estimator_max_error_m: Option<f64>,
    /// See `estimator_final_error_m`.
    pub estimator_final_error_fraction: Option<f64>,
    /// The curves (every ground-truth sample).
    #[serde(skip)]
    pub points: Vec<DistancePoint>,
}

fn decode<T: Sample>(recording: &Recording, topic: &str) -> Result<Vec<T>, String> {
    let mut out = Vec::new();
    for m in recording.on_topic(topic) {
        let text = std::str::from_utf8(&m.payload).map_err(|e| format!("{topic}: {e}"))?;
        out.push(T::from_json(text).map_err(|e| format!("{topic}: {e}"))?);
    }
    out.sort_by_key(|s| s.header().tick);
    Ok(out)
}

/// Ground-truth body velocities slower than this are left out of the fit, m/s.
const MIN_FIT_SPEED: f64 = 0.05;

/// The least-squares p of Eq. (4.2) over the first `distance_m` outside
/// loosened soil.
fn calibrate(
    states: &[PlatformState],
    truth: &[GroundTruth],
    odometry: &WheelOdometry,
    distance_m: f64,
    on_loosened: impl Fn([f64; 3]) -> bool,
) -> Option<[f64; 6]> {
    let mut fit = SlipFit::default();
    let mut driven = 0.0;
    for w in truth.windows(2) {
        let g = &w[1];
        driven += (0..3)
            .map(|i| (g.position[i] - w[0].position[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        if driven > distance_m {
            break;
        }
        if on_loosened(g.position) {
            continue;
        }
        let Ok(i) = states.binary_search_by_key(&g.header.tick, |s| s.header.tick) else {
            continue;
        };
        let measured = odometry
            .estimate(&states[i].steering_angle, &states[i].wheel_speed)
            .velocity;
        let (sr, cr) = g.orientation_rpy[0].sin_cos();
        let (sp, cp) = g.orientation_rpy[1].sin_cos();
        let observation = SlipObservation::new(measured, g.body_velocity, [sp, -sr * cp, -cr * cp]);
        if observation.state.nu >= MIN_FIT_SPEED {
            fit.add(&observation);
        }
    }
    fit.solve().map(|r| r.parameters)
}

fn planar_speed(v: &[f64; 3]) -> f64 {
    v[0].hypot(v[1])
}

/// Computes the report; `None` if the recording has no ground truth or no
/// platform state.
pub fn compute(
    recording: &Recording,
    platform: &PlatformModel,
    config: &DistanceReportConfig,
) -> Result<Option<DistanceReport>, String> {
    let states: Vec<PlatformState> = decode(recording, "etna/hal/platform_state")?;
    let truth: Vec<GroundTruth> = decode(recording, "etna/hal/ground_truth")?;
    let poses: Vec<Pose> = decode(recording, "etna/obc/pose")?;
    if states.is_empty() || truth.len() < 2 {
        return Ok(None);
    }
    let odometry = WheelOdometry::new(platform).map_err(|e| e.to_string())?;
    let mut adaption = SlipAdaption::new(&config.adaption, &config.adaption_start);
    let on_loosened = |p: [f64; 3]| {
        config
            .loosened
            .iter()
            .any(|r| p[0] >= r[0] && p[0] <= r[1] && p[1] >= r[2] && p[1] <= r[3])
    };

    let (calibrated, calibration_source) = match config.calibrated {
        Some(p) => (p, "given".to_string()),
        None => match calibrate(
            &states,
            &truth,
            &odometry,
            config.calibration_distance_m,
            on_loosened,
        ) {
            Some(p) => (
                p,
                format!(
                    "least-squares fit of Eq. (4.2) over the first {} m outside loosened soil",
                    config.calibration_distance_m
                ),
            ),
            None => return Ok(None),
        },
    };
    let (mut d_plain, mut d_cal, mut d_adapted, mut d_true) = (0.0, 0.0, 0.0, 0.0);
    let mut points = Vec::with_capacity(truth.len());
    let mut gt = truth.iter().peekable();
    let mut attitude: Option<(f64, f64)> = None;
    let mut last_position: Option<[f64; 3]> = None;
    let mut last_tick: Option<u64> = None;
    for s in &states {
        let tick = s.header.tick;
        let dt = last_tick.map_or(0.0, |k| (tick - k) as f64 * TICK_S);
        last_tick = Some(tick);
        let v_bar = odometry
            .estimate(&s.steering_angle, &s.wheel_speed)
            .velocity;
        if let Some((roll, pitch)) = attitude {
            d_plain += planar_speed(&v_bar) * dt;
            let v_cal = slip_aware_twist(&v_bar, roll, pitch, 0.0, &calibrated);
            d_cal += planar_speed(&v_cal) * dt;
            let v_ad = slip_aware_twist(&v_bar, roll, pitch, 0.0, &adaption.params());
            d_adapted += planar_speed(&v_ad) * dt;
            adaption.odometry(dt, &v_bar, roll, pitch, 0.0);
        }
        while let Some(g) = gt.next_if(|g| g.header.tick <= tick) {
            attitude = Some((g.orientation_rpy[0], g.orientation_rpy[1]));
            if let Some(p) = last_position {
                let d = [
                    g.position[0] - p[0],
                    g.position[1] - p[1],
                    g.position[2] - p[2],
                ];
                d_true += (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            }
            last_position = Some(g.position);
            adaption.reference(&[g.position[0], g.position[1], g.orientation_rpy[2]]);
            points.push(DistancePoint {
                t: g.header.tick as f64 * TICK_S,
                distance: d_true,
                error_plain: d_plain - d_true,
                error_calibrated: d_cal - d_true,
                error_adapted: d_adapted - d_true,
                adapted_p: adaption.params(),
                on_loosened: on_loosened(g.position),
            });
        }
    }
    let Some(last) = points.last().copied() else {
        return Ok(None);
    };

    // Estimator error against the ground truth of the same tick.
    let truth_at = |tick: u64| {
        truth
            .binary_search_by_key(&tick, |g| g.header.tick)
            .ok()
            .map(|i| &truth[i])
    };
    let errors: Vec<f64> = poses
        .iter()
        .filter_map(|p| {
            let g = truth_at(p.header.tick)?;
            Some((p.pose[0] - g.position[0]).hypot(p.pose[1] - g.position[1]))
        })
        .collect();
    let estimator_final = errors.last().copied();
    let estimator_max = errors.iter().copied().reduce(f64::max);

    Ok(Some(DistanceReport {
        distance_m: last.distance,
        final_error_plain_m: last.error_plain,
        final_error_calibrated_m: last.error_calibrated,
        final_error_adapted_m: last.error_adapted,
        calibrated_to_plain_ratio: last.error_calibrated.abs() / last.error_plain.abs(),
        calibrated_p: calibrated,
        calibration_source,
        adaption_start_p: config.adaption_start,
        adapted_p_end: adaption.params(),
        adaption_segments: adaption.counts(),
        p2: p2_behaviour(&points, config.adaption.segment_length_m),
        estimator_final_error_m: estimator_final,
        estimator_max_error_m: estimator_max,
        estimator_final_error_fraction: estimator_final.map(|e| e / last.distance.max(1e-9)),
        points,
    }))
}

/// p2 before, on and after the first loosened stretch (the segment closing
/// just after leaving it still holds loosened soil, so "on" extends by one
/// segment length).
fn p2_behaviour(points: &[DistancePoint], segment_m: f64) -> Option<P2Behaviour> {
    let first = points.iter().position(|p| p.on_loosened)?;
    let left = points[first..]
        .iter()
        .position(|p| !p.on_loosened)
        .map_or(points.len(), |i| first + i);
    let exit_distance = points.get(left).map_or(f64::INFINITY, |p| p.distance);
    let on_end = points[left..]
        .iter()
        .position(|p| p.distance > exit_distance + segment_m)
        .map_or(points.len(), |i| left + i);
    let mut loosened_distance = 0.0;
    for w in points.windows(2) {
        if w[1].on_loosened {
            loosened_distance += w[1].distance - w[0].distance;
        }
    }
    Some(P2Behaviour {
        at_first_entry: points[first].adapted_p[1],
        max_on_loosened: points[first..on_end]
            .iter()
            .map(|p| p.adapted_p[1])
            .fold(f64::NEG_INFINITY, f64::max),
        at_end: points.last()?.adapted_p[1],
        min_after_loosened: points[on_end.min(points.len() - 1)..]
            .iter()
            .map(|p| p.adapted_p[1])
            .fold(f64::INFINITY, f64::min),
        loosened_distance,
    })
}

/// Writes `odometry_distance.png` (Fig. 4.6 a) and `slip_p2.png` (Fig. 4.6 b,
/// with the loosened soil as a band scaled to the p2 axis); the x axis is
/// the distance travelled in m (the plot helper labels it as its abscissa).
pub fn write_plots(report: &DistanceReport, out_dir: &Path) -> Result<(), String> {
    let pts = &report.points;
    let curve = |f: fn(&DistancePoint) -> f64| -> Vec<(f64, f64)> {
        pts.iter().map(|p| (p.distance, f(p))).collect()
    };
    let (plain, calibrated, adapted) = (
        curve(|p| p.error_plain),
        curve(|p| p.error_calibrated),
        curve(|p| p.error_adapted),
    );
    plot_time_series(
        out_dir.join("odometry_distance.png"),
        &[
            ("plain WO", &plain),
            ("slip-aware WO, calibrated p", &calibrated),
            ("slip-aware WO, online-adapted p", &adapted),
        ],
        "WO distance error against distance travelled [m] (Fig. 4.6 a)",
        "distance error [m]",
    )
    .map_err(|e| e.to_string())?;
    let p2 = curve(|p| p.adapted_p[1]);
    let p2_max = p2.iter().map(|p| p.1).fold(1e-3, f64::max);
    let band: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| (p.distance, if p.on_loosened { p2_max } else { 0.0 }))
        .collect();
    plot_time_series(
        out_dir.join("slip_p2.png"),
        &[("online-adapted p2", &p2), ("on loosened soil", &band)],
        "Online-adapted p2 against distance travelled [m] (Fig. 4.6 b)",
        "p2 [-]",
    )
    .map_err(|e| e.to_string())
}

/// Writes `report`: `odometry_distance` in metrics.json and the two plots.
pub fn write(report: &DistanceReport, out_dir: &Path) -> Result<(), String> {
    let value = serde_json::to_value(report).map_err(|e| e.to_string())?;
    crate::metrics_file::write_metrics_block(out_dir, "odometry_distance", &value)?;
    write_plots(report, out_dir)
}

impl DistanceReport {
    /// One line for the console.
    pub fn summary_line(&self) -> String {
        format!(
            "WO distance error after {:.1} m: plain {:+.3} m, slip-aware (calibrated) {:+.3} m ({:.0} % of plain), online-adapted {:+.3} m; estimator position error {}",
            self.distance_m,
            self.final_error_plain_m,
            self.final_error_calibrated_m,
            100.0 * self.calibrated_to_plain_ratio,
            self.final_error_adapted_m,
            self.estimator_final_error_m.map_or("–".to_string(), |e| format!("{e:.3} m"))
        )
    }
}
