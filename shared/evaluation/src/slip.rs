//! Body-level slip of a recorded run against the six-parameter slip model
//! (4.2) with the values of Table 4.1 (§4.1.1).
//!
//! The slip the odometry sees is the wheel-odometry body velocity
//! ([`WheelOdometry`], the least-squares solution of Eq. (2.9) from the
//! recorded wheel speeds and steering angles, nominal LRU geometry) minus the
//! true body velocity (ground truth), rotated into the driving frame of
//! Eq. (4.3)–(4.4) (x⃗ along the measured translational velocity). The forces
//! of (4.2) are the gravity components in that frame from the recorded roll
//! and pitch. Model, driving frame and fit: [`etna_model::slip`].
//!
//! Samples are split by the chassis tilt: *flat* (< 0.5°), where (4.2)
//! reduces to v_x⃗,slip = p2 ν, and *slope* (> 14°, the PEL's 15° ramp),
//! where it predicts side slip p3 (F_y⃗/F_z) ν and longitudinal slip
//! (p1 F_x⃗/F_z + p2) ν. Over all moving samples the best linear fit of the
//! six parameters (rows of the influence matrix (4.29)) leaves a residual:
//! the part of the simulated slip a learned model has to explain.
//!
//! Reported only when the recording shows slip at all (a kinematic
//! simulator's odometry is exact, and then there is nothing to compare).

use etna_model::platform::WheelOdometry;
use etna_model::slip::{body_slip, Attitude, SlipFit, SlipObservation, TABLE_4_1};
use etna_model::{PlatformModel, N_WHEELS};
use etna_telemetry::mcap_reader::Recording;
use serde::Serialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

/// Below this speed ν a sample is not driving, m/s.
const MIN_SPEED: f64 = 0.05;
/// Chassis tilt below which a sample counts as flat ground.
const FLAT_TILT_DEG: f64 = 0.5;
/// Chassis tilt above which a sample counts as on the slope (the PEL's 15° ramp).
const SLOPE_TILT_DEG: f64 = 14.0;
/// Below this RMS slip (m/s) a run shows no slip: the odometry is exact.
const NO_SLIP_RMS: f64 = 1e-4;

/// Slip metrics of a run (`slip` in `metrics.json`, and `slip_metrics.json`).
///
/// A quantity whose segment has no samples (no flat ground, no slope) or
/// whose reference is zero is absent, never NaN.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlipMetrics {
    /// Flat-ground samples (tilt < 0.5°).
    pub flat_samples: usize,
    /// Mean measured longitudinal slip on flat ground, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flat_longitudinal_slip_m_s: Option<f64>,
    /// Mean p2 ν on flat ground, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flat_p2_nu_m_s: Option<f64>,
    /// Measured / (p2 ν) on flat ground, –.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flat_ratio: Option<f64>,
    /// Slope samples (tilt > 14°).
    pub slope_samples: usize,
    /// Mean measured lateral slip on the slope, m/s (negative: downhill for this run's geometry).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_lateral_slip_m_s: Option<f64>,
    /// Mean Eq. (4.2) lateral slip on the slope, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_lateral_eq_4_2_m_s: Option<f64>,
    /// |measured − Eq. (4.2)| / |Eq. (4.2)|, lateral, –.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_lateral_relative_error: Option<f64>,
    /// Mean measured longitudinal slip on the slope, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_longitudinal_slip_m_s: Option<f64>,
    /// Mean Eq. (4.2) longitudinal slip on the slope, m/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_longitudinal_eq_4_2_m_s: Option<f64>,
    /// |measured − Eq. (4.2)| / |Eq. (4.2)|, longitudinal, –.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_longitudinal_relative_error: Option<f64>,
    /// Mean lateral slip towards the downhill side on the slope, m/s (> 0: downhill).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub slope_downhill_slip_m_s: Option<f64>,
    /// Least-squares fit of (p1 … p6) over all moving samples (minimum norm:
    /// parameters the run does not excite are 0).
    pub fit_parameters: [f64; 6],
    /// RMS residual of that fit, m/s (rad/s in the yaw rows).
    pub fit_residual_rms: f64,
    /// RMS of the slip itself over the same rows.
    pub slip_rms: f64,
    /// fit_residual_rms / slip_rms, –.
    pub fit_residual_ratio: f64,
}

impl SlipMetrics {
    /// The one-line summary the runners print.
    pub fn summary_line(&self) -> String {
        let mut line = String::from("slip vs Eq. (4.2)/Table 4.1: ");
        match (self.flat_longitudinal_slip_m_s, self.flat_ratio) {
            (Some(slip), Some(ratio)) => {
                let _ = write!(line, "flat {slip:.4} m/s = {ratio:.3} × p2·ν");
            }
            _ => line.push_str("no flat-ground samples"),
        }
        line.push_str("; ");
        match (
            self.slope_lateral_slip_m_s,
            self.slope_lateral_eq_4_2_m_s,
            self.slope_longitudinal_slip_m_s,
            self.slope_longitudinal_eq_4_2_m_s,
        ) {
            (Some(lat), Some(lat_eq), Some(lon), Some(lon_eq)) => {
                let percent = |e: Option<f64>| {
                    e.map_or_else(
                        || "Eq. (4.2) is 0".into(),
                        |e| format!("{:.1} %", 100.0 * e),
                    )
                };
                let _ = write!(
                    line,
                    "slope lateral {lat:.4} vs {lat_eq:.4} m/s ({}), longitudinal {lon:.4} vs {lon_eq:.4} m/s ({})",
                    percent(self.slope_lateral_relative_error),
                    percent(self.slope_longitudinal_relative_error),
                );
            }
            _ => {
                let _ = write!(line, "no slope segment (tilt > {SLOPE_TILT_DEG}°)");
            }
        }
        let _ = write!(
            line,
            "; linear-fit residual {:.3} of the slip RMS",
            self.fit_residual_ratio
        );
        line
    }
}

/// One moving sample.
#[derive(Debug, Clone, Copy)]
struct SlipSample {
    observation: SlipObservation,
    tilt: f64,
    downhill_y: f64,
}

fn json_array<const N: usize>(v: &serde_json::Value, key: &str) -> Option<[f64; N]> {
    let a = v.get(key)?.as_array()?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    (a.len() == N).then_some(out)
}

fn samples(recording: &Recording, settle_s: f64) -> Result<Vec<SlipSample>, String> {
    let model = PlatformModel::lru();
    let odometry = WheelOdometry::new(&model).map_err(|e| e.to_string())?;
    let mut wheels: HashMap<u64, ([f64; N_WHEELS], [f64; N_WHEELS])> = HashMap::new();
    for m in recording.on_topic("etna/hal/platform_state") {
        let v: serde_json::Value = serde_json::from_slice(&m.payload)
            .map_err(|e| format!("platform state message {} is not JSON: {e}", m.sequence))?;
        let tick = v.pointer("/header/tick").and_then(|t| t.as_u64());
        let (Some(tick), Some(speed), Some(steer)) = (
            tick,
            json_array::<N_WHEELS>(&v, "wheel_speed"),
            json_array::<N_WHEELS>(&v, "steering_angle"),
        ) else {
            return Err(format!(
                "platform state message {} lacks wheel fields",
                m.sequence
            ));
        };
        wheels.insert(tick, (speed, steer));
    }
    let mut out = Vec::new();
    for m in recording.on_topic("etna/hal/ground_truth") {
        let v: serde_json::Value = serde_json::from_slice(&m.payload)
            .map_err(|e| format!("ground truth message {} is not JSON: {e}", m.sequence))?;
        let (Some(tick), Some(actual), Some(rpy)) = (
            v.pointer("/header/tick").and_then(|t| t.as_u64()),
            json_array::<3>(&v, "body_velocity"),
            json_array::<3>(&v, "orientation_rpy"),
        ) else {
            return Err(format!(
                "ground truth message {} lacks pose fields",
                m.sequence
            ));
        };
        if etna_contracts::seconds_from_ticks(tick) < settle_s {
            continue;
        }
        let Some((speed, steer)) = wheels.get(&tick) else {
            continue;
        };
        let measured = odometry.estimate(steer, speed).velocity;
        let attitude = Attitude::new(rpy[0], rpy[1]);
        // The simulated chassis lies in the wheel plane: ρ̄ = 0.
        let observation = SlipObservation::from_attitude(measured, actual, &attitude, 0.0);
        if observation.state.nu < MIN_SPEED {
            continue;
        }
        out.push(SlipSample {
            observation,
            tilt: attitude.tilt(),
            // Downhill in the driving frame is along the horizontal gravity component.
            downhill_y: observation.state.force[1].signum(),
        });
    }
    Ok(out)
}

/// Mean of `xs`, `None` for no values.
fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    (n > 0).then(|| s / n as f64)
}

/// `a / b`, `None` unless both exist and b ≠ 0.
fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) if b != 0.0 => Some(a / b),
        _ => None,
    }
}

/// |measured − predicted| / |predicted|.
fn relative_error(measured: Option<f64>, predicted: Option<f64>) -> Option<f64> {
    ratio(
        measured.zip(predicted).map(|(m, p)| (m - p).abs()),
        predicted.map(f64::abs),
    )
}

/// Slip metrics of the moving samples `all`, or `None` if they show no slip.
fn metrics_of(all: &[SlipSample]) -> Option<SlipMetrics> {
    let slip_rms_all = mean(all.iter().map(|s| {
        let slip = s.observation.slip;
        slip[0] * slip[0] + slip[1] * slip[1]
    }))?
    .sqrt();
    if slip_rms_all.is_nan() || slip_rms_all <= NO_SLIP_RMS {
        return None;
    }
    let flat: Vec<&SlipObservation> = all
        .iter()
        .filter(|s| s.tilt < FLAT_TILT_DEG.to_radians())
        .map(|s| &s.observation)
        .collect();
    let slope: Vec<&SlipSample> = all
        .iter()
        .filter(|s| s.tilt > SLOPE_TILT_DEG.to_radians())
        .collect();
    let predicted = |o: &SlipObservation| body_slip(&TABLE_4_1, &o.state);
    let flat_slip = mean(flat.iter().map(|o| o.slip[0]));
    let flat_p2 = mean(flat.iter().map(|o| TABLE_4_1[1] * o.state.nu));
    let lat = mean(slope.iter().map(|s| s.observation.slip[1]));
    let lat_pred = mean(slope.iter().map(|s| predicted(&s.observation)[1]));
    let lon = mean(slope.iter().map(|s| s.observation.slip[0]));
    let lon_pred = mean(slope.iter().map(|s| predicted(&s.observation)[0]));
    // v_y⃗,slip = v̄_y − v_y: the body moves against the slip sign.
    let downhill = mean(slope.iter().map(|s| -s.observation.slip[1] * s.downhill_y));

    let mut fit = SlipFit::default();
    for s in all {
        fit.add(&s.observation);
    }
    let fit = fit.solve()?;
    Some(SlipMetrics {
        flat_samples: flat.len(),
        flat_longitudinal_slip_m_s: flat_slip,
        flat_p2_nu_m_s: flat_p2,
        flat_ratio: ratio(flat_slip, flat_p2),
        slope_samples: slope.len(),
        slope_lateral_slip_m_s: lat,
        slope_lateral_eq_4_2_m_s: lat_pred,
        slope_lateral_relative_error: relative_error(lat, lat_pred),
        slope_longitudinal_slip_m_s: lon,
        slope_longitudinal_eq_4_2_m_s: lon_pred,
        slope_longitudinal_relative_error: relative_error(lon, lon_pred),
        slope_downhill_slip_m_s: downhill,
        fit_parameters: fit.parameters,
        fit_residual_rms: fit.residual_rms,
        slip_rms: fit.slip_rms,
        fit_residual_ratio: fit.residual_rms / fit.slip_rms,
    })
}

/// Slip metrics of `recording` after `settle_s`, or `None` if the run shows no slip.
pub fn from_recording(recording: &Recording, settle_s: f64) -> Result<Option<SlipMetrics>, String> {
    Ok(metrics_of(&samples(recording, settle_s)?))
}

/// Computes the slip metrics of `recording` and, if there are any, writes
/// `slip_metrics.json` and adds them as `slip` to the `metrics.json` in `out_dir`.
pub fn write(
    recording: &Recording,
    settle_s: f64,
    out_dir: &Path,
) -> Result<Option<SlipMetrics>, String> {
    let Some(m) = from_recording(recording, settle_s)? else {
        return Ok(None);
    };
    let value = serde_json::to_value(&m).map_err(|e| e.to_string())?;
    crate::metrics_file::write_metrics_block(out_dir, "slip", &value)?;
    Ok(Some(m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_model::slip::DrivingState;

    /// A flat-ground sample driving straight at `nu` with longitudinal slip `slip_x`.
    fn flat_sample(nu: f64, slip_x: f64) -> SlipSample {
        SlipSample {
            observation: SlipObservation {
                state: DrivingState {
                    nu,
                    omega: 0.0,
                    force: [0.0, 0.0, -1.0],
                },
                slip: [slip_x, 0.0, 0.0],
            },
            tilt: 0.0,
            downhill_y: 0.0,
        }
    }

    #[test]
    fn flat_ground_only_reports_no_slope_segment_and_writes_no_nan() {
        // ν = 0.2 m/s, slip 0.0218 m/s: p2 ν = 0.02178, ratio ≈ 1.0009.
        let all: Vec<SlipSample> = (0..20).map(|_| flat_sample(0.2, 0.0218)).collect();
        let m = metrics_of(&all).expect("the run slips");
        assert_eq!((m.flat_samples, m.slope_samples), (20, 0));
        let ratio = m.flat_ratio.unwrap();
        assert!((ratio - 0.0218 / (0.1089 * 0.2)).abs() < 1e-12, "{m:?}");
        assert_eq!(m.slope_lateral_slip_m_s, None);
        assert_eq!(m.slope_longitudinal_relative_error, None);
        assert_eq!(m.slope_downhill_slip_m_s, None);
        let json = serde_json::to_string(&m).unwrap();
        assert!(!json.contains("null") && !json.contains("NaN"), "{json}");
        assert!(!json.contains("slope_lateral"), "{json}");
        assert!(json.contains("\"slope_samples\":0"), "{json}");
        let line = m.summary_line();
        assert!(!line.contains("NaN"), "{line}");
        assert!(line.contains("no slope segment (tilt > 14°)"), "{line}");
        assert!(line.contains("flat 0.0218 m/s = 1.001 × p2·ν"), "{line}");
        // A constant p2-like slip is explained exactly by the fit.
        assert!((m.fit_parameters[1] - 0.109).abs() < 1e-9, "{m:?}");
        assert!(m.fit_residual_ratio < 1e-6, "{m:?}");
    }

    #[test]
    fn a_slope_segment_is_compared_against_eq_4_2() {
        // 15° across the slope, downhill to +y⃗: F_y⃗/F_z⃗ = −tan 15°, so
        // Eq. (4.2) gives the lateral slip p3 (F_y⃗/F_z⃗) ν < 0.
        let fy = 15f64.to_radians().tan();
        let state = DrivingState {
            nu: 0.2,
            omega: 0.0,
            force: [0.0, fy, -1.0],
        };
        let eq = body_slip(&TABLE_4_1, &state);
        let slope = SlipSample {
            observation: SlipObservation {
                state,
                slip: [eq[0], 1.1 * eq[1], 0.0],
            },
            tilt: 15f64.to_radians(),
            downhill_y: fy.signum(),
        };
        let mut all: Vec<SlipSample> = (0..10).map(|_| slope).collect();
        all.extend((0..10).map(|_| flat_sample(0.2, 0.02)));
        let m = metrics_of(&all).unwrap();
        assert_eq!((m.flat_samples, m.slope_samples), (10, 10));
        assert!(
            (m.slope_lateral_relative_error.unwrap() - 0.1).abs() < 1e-12,
            "{m:?}"
        );
        assert!((m.slope_lateral_eq_4_2_m_s.unwrap() - eq[1]).abs() < 1e-15);
        // Eq. (4.2) predicts no longitudinal slope slip here beyond p2 ν.
        assert!(m.slope_longitudinal_relative_error.unwrap() < 1e-12);
        // The measured lateral slip is negative (v̄_y < v_y): the body moved downhill.
        assert!(m.slope_downhill_slip_m_s.unwrap() > 0.0, "{m:?}");
        let line = m.summary_line();
        assert!(
            line.contains("slope lateral") && line.contains("(10.0 %)"),
            "{line}"
        );
    }

    #[test]
    fn exact_odometry_shows_no_slip() {
        let all: Vec<SlipSample> = (0..5).map(|_| flat_sample(0.2, 0.0)).collect();
        assert_eq!(metrics_of(&all), None);
        assert_eq!(metrics_of(&[]), None);
    }
}
