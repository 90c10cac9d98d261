//! Body-level slip of a recorded run against the six-parameter slip model
//! (4.2) with the values of Table 4.1 (§4.1.1).
//!
//! The slip the odometry sees is the wheel-odometry body velocity (the
//! least-squares solution of Eq. (2.9) from the recorded wheel speeds and
//! steering angles, nominal LRU geometry) minus the true body velocity
//! (ground truth), rotated into the driving frame of Eq. (4.3)–(4.4) (x⃗
//! along the measured translational velocity). The forces of (4.2) are the
//! gravity components m g_b in that frame, g_b from the recorded roll and pitch.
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

use etna_model::{PlatformModel, N_WHEELS};
use etna_telemetry::mcap_reader::Recording;
use serde::Serialize;
use std::collections::HashMap;
use std::path::Path;

/// Table 4.1: p1, p2, p3 (–), p4, p5 (rad/m), p6 (–).
pub const TABLE_4_1: [f64; 6] = [0.6367, 0.1089, 0.2465, -0.0076, 0.0061, 0.0733];

/// Standard gravity, m/s².
const GRAVITY: f64 = 9.80665;
/// Below this speed ν a sample is not driving, m/s.
const MIN_SPEED: f64 = 0.05;

/// Slip metrics of a run (`slip` in `metrics.json`, and `slip_metrics.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlipMetrics {
    /// Flat-ground samples (tilt < 0.5°).
    pub flat_samples: usize,
    /// Mean measured longitudinal slip on flat ground, m/s.
    pub flat_longitudinal_slip_m_s: f64,
    /// Mean p2 ν on flat ground, m/s.
    pub flat_p2_nu_m_s: f64,
    /// Measured / (p2 ν) on flat ground, –.
    pub flat_ratio: f64,
    /// Slope samples (tilt > 14°).
    pub slope_samples: usize,
    /// Mean measured lateral slip on the slope, m/s (negative: downhill for this run's geometry).
    pub slope_lateral_slip_m_s: f64,
    /// Mean Eq. (4.2) lateral slip on the slope, m/s.
    pub slope_lateral_eq_4_2_m_s: f64,
    /// |measured − Eq. (4.2)| / |Eq. (4.2)|, lateral, –.
    pub slope_lateral_relative_error: f64,
    /// Mean measured longitudinal slip on the slope, m/s.
    pub slope_longitudinal_slip_m_s: f64,
    /// Mean Eq. (4.2) longitudinal slip on the slope, m/s.
    pub slope_longitudinal_eq_4_2_m_s: f64,
    /// |measured − Eq. (4.2)| / |Eq. (4.2)|, longitudinal, –.
    pub slope_longitudinal_relative_error: f64,
    /// Mean lateral slip towards the downhill side on the slope, m/s (> 0: downhill).
    pub slope_downhill_slip_m_s: f64,
    /// Least-squares fit of (p1 … p6) over all moving samples.
    pub fit_parameters: [f64; 6],
    /// RMS residual of that fit, m/s (rad/s in the yaw rows).
    pub fit_residual_rms: f64,
    /// RMS of the slip itself over the same rows.
    pub slip_rms: f64,
    /// fit_residual_rms / slip_rms, –.
    pub fit_residual_ratio: f64,
}

/// One moving sample.
#[derive(Debug, Clone, Copy)]
struct SlipSample {
    nu: f64,
    omega: f64,
    force: [f64; 3],
    slip: [f64; 3],
    tilt: f64,
    downhill_y: f64,
}

fn to_drive_frame(beta: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = beta.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
}

/// Least-squares body velocity of Eq. (2.9) from wheel speeds and steering angles.
fn wheel_odometry(
    model: &PlatformModel,
    speed: &[f64; N_WHEELS],
    steer: &[f64; N_WHEELS],
) -> [f64; 3] {
    let mut ata = [[0.0; 3]; 3];
    let mut atb = [0.0; 3];
    for i in 0..N_WHEELS {
        let [lx, ly] = model.wheel_positions[i];
        let v = speed[i] * model.wheel_radius;
        let (sn, cs) = steer[i].sin_cos();
        for (a, b) in [([1.0, 0.0, -ly], v * cs), ([0.0, 1.0, lx], v * sn)] {
            for r in 0..3 {
                for c in 0..3 {
                    ata[r][c] += a[r] * a[c];
                }
                atb[r] += a[r] * b;
            }
        }
    }
    let x = solve::<3>(ata, atb);
    [x[0], x[1], x[2]]
}

/// Gaussian elimination with partial pivoting (small dense systems).
fn solve<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> [f64; N] {
    for k in 0..N {
        let p = (k..N)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .unwrap_or(k);
        a.swap(k, p);
        b.swap(k, p);
        if a[k][k].abs() < 1e-300 {
            continue;
        }
        let pivot = a[k];
        for i in k + 1..N {
            let f = a[i][k] / pivot[k];
            for (aij, pj) in a[i][k..].iter_mut().zip(&pivot[k..]) {
                *aij -= f * pj;
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = [0.0; N];
    for k in (0..N).rev() {
        let s: f64 = (k + 1..N).map(|j| a[k][j] * x[j]).sum();
        x[k] = if a[k][k].abs() < 1e-300 {
            0.0
        } else {
            (b[k] - s) / a[k][k]
        };
    }
    x
}

/// Eq. (4.2): slip (x⃗, y⃗, ω) for the driving-frame ν, ω̄ and forces F.
pub fn slip_model_4_2(p: &[f64; 6], nu: f64, omega: f64, f: [f64; 3]) -> [f64; 3] {
    let rows = influence_rows(nu, omega, f);
    rows.map(|row| row.iter().zip(p).map(|(a, b)| a * b).sum())
}

/// Rows of the parameter influence matrix (4.29) for (x⃗, y⃗, ω).
fn influence_rows(nu: f64, omega: f64, f: [f64; 3]) -> [[f64; 6]; 3] {
    let (fx, fy) = (f[0] / f[2], f[1] / f[2]);
    [
        [fx * nu, nu, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, fy * nu, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, fy * nu, nu, omega],
    ]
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
        if (tick as f64) * 1e-3 < settle_s {
            continue;
        }
        let Some((speed, steer)) = wheels.get(&tick) else {
            continue;
        };
        let measured = wheel_odometry(&model, speed, steer);
        let beta = measured[1].atan2(measured[0]);
        let md = to_drive_frame(beta, measured);
        if md[0] < MIN_SPEED {
            continue;
        }
        let slip = to_drive_frame(
            beta,
            [
                measured[0] - actual[0],
                measured[1] - actual[1],
                measured[2] - actual[2],
            ],
        );
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let g = [GRAVITY * sp, -GRAVITY * sr * cp, -GRAVITY * cr * cp];
        let f = to_drive_frame(beta, [model.mass * g[0], model.mass * g[1], 0.0]);
        // Downhill in the driving frame is along the horizontal gravity component.
        let downhill_y = f[1].signum();
        out.push(SlipSample {
            nu: md[0],
            omega: md[2],
            force: [f[0], f[1], model.mass * g[2]],
            slip,
            tilt: (cr * cp).clamp(-1.0, 1.0).acos(),
            downhill_y,
        });
    }
    Ok(out)
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// Slip metrics of `recording` after `settle_s`, or `None` if the run shows no slip.
pub fn from_recording(recording: &Recording, settle_s: f64) -> Result<Option<SlipMetrics>, String> {
    let all = samples(recording, settle_s)?;
    let slip_rms_all = (mean(
        all.iter()
            .map(|s| s.slip[0] * s.slip[0] + s.slip[1] * s.slip[1]),
    ))
    .sqrt();
    if all.is_empty() || slip_rms_all.is_nan() || slip_rms_all <= 1e-4 {
        return Ok(None);
    }
    let flat: Vec<&SlipSample> = all
        .iter()
        .filter(|s| s.tilt < 0.5f64.to_radians())
        .collect();
    let slope: Vec<&SlipSample> = all.iter().filter(|s| s.tilt > 14f64.to_radians()).collect();
    let predicted = |s: &SlipSample| slip_model_4_2(&TABLE_4_1, s.nu, s.omega, s.force);
    let flat_slip = mean(flat.iter().map(|s| s.slip[0]));
    let flat_p2 = mean(flat.iter().map(|s| TABLE_4_1[1] * s.nu));
    let lat = mean(slope.iter().map(|s| s.slip[1]));
    let lat_pred = mean(slope.iter().map(|s| predicted(s)[1]));
    let lon = mean(slope.iter().map(|s| s.slip[0]));
    let lon_pred = mean(slope.iter().map(|s| predicted(s)[0]));
    // v_y⃗,slip = v̄_y − v_y: the body moves against the slip sign.
    let downhill = mean(slope.iter().map(|s| -s.slip[1] * s.downhill_y));

    let mut ata = [[0.0; 6]; 6];
    let mut atb = [0.0; 6];
    let mut rows = Vec::with_capacity(3 * all.len());
    for s in &all {
        for (row, b) in influence_rows(s.nu, s.omega, s.force).iter().zip(s.slip) {
            for r in 0..6 {
                for c in 0..6 {
                    ata[r][c] += row[r] * row[c];
                }
                atb[r] += row[r] * b;
            }
            rows.push((*row, b));
        }
    }
    // A straight drive does not excite every parameter (ω ≈ 0): a tiny ridge
    // keeps the normal equations regular without biasing the identified ones.
    let trace: f64 = (0..6).map(|k| ata[k][k]).sum();
    for (k, row) in ata.iter_mut().enumerate() {
        row[k] += 1e-9 * trace.max(1e-300);
    }
    let p = solve::<6>(ata, atb);
    let residual = mean(rows.iter().map(|(row, b)| {
        let r = b - row.iter().zip(&p).map(|(a, x)| a * x).sum::<f64>();
        r * r
    }))
    .sqrt();
    let slip_rms = mean(rows.iter().map(|(_, b)| b * b)).sqrt();
    let rel = |m: f64, p: f64| (m - p).abs() / p.abs();
    Ok(Some(SlipMetrics {
        flat_samples: flat.len(),
        flat_longitudinal_slip_m_s: flat_slip,
        flat_p2_nu_m_s: flat_p2,
        flat_ratio: flat_slip / flat_p2,
        slope_samples: slope.len(),
        slope_lateral_slip_m_s: lat,
        slope_lateral_eq_4_2_m_s: lat_pred,
        slope_lateral_relative_error: rel(lat, lat_pred),
        slope_longitudinal_slip_m_s: lon,
        slope_longitudinal_eq_4_2_m_s: lon_pred,
        slope_longitudinal_relative_error: rel(lon, lon_pred),
        slope_downhill_slip_m_s: downhill,
        fit_parameters: p,
        fit_residual_rms: residual,
        slip_rms,
        fit_residual_ratio: residual / slip_rms,
    }))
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
    crate::results::write_metrics_block(out_dir, "slip", &value)?;
    Ok(Some(m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn odometry_recovers_a_constraint_consistent_twist() {
        let model = PlatformModel::lru();
        let twist = [0.2, -0.05, 0.1];
        let mut speed = [0.0; N_WHEELS];
        let mut steer = [0.0; N_WHEELS];
        for i in 0..N_WHEELS {
            let [lx, ly] = model.wheel_positions[i];
            let (vx, vy) = (twist[0] - twist[2] * ly, twist[1] + twist[2] * lx);
            steer[i] = vy.atan2(vx);
            speed[i] = vx.hypot(vy) / model.wheel_radius;
        }
        let v = wheel_odometry(&model, &speed, &steer);
        for k in 0..3 {
            assert!((v[k] - twist[k]).abs() < 1e-12, "{v:?}");
        }
    }

    #[test]
    fn eq_4_2_on_flat_ground_is_p2_nu_and_the_fit_recovers_exact_parameters() {
        let f_flat = [0.0, 0.0, -42.0 * GRAVITY];
        let s = slip_model_4_2(&TABLE_4_1, 0.2, 0.0, f_flat);
        assert!((s[0] - 0.1089 * 0.2).abs() < 1e-15 && s[1] == 0.0);
        // Noise-free samples of (4.2) over varied conditions: the normal
        // equations return Table 4.1.
        let mut ata = [[0.0; 6]; 6];
        let mut atb = [0.0; 6];
        for k in 0..50 {
            let t = k as f64;
            let (nu, om) = (0.1 + 0.005 * t, 0.3 * (0.7 * t).sin());
            let f = [40.0 * (0.3 * t).sin(), 60.0 * (0.5 * t).cos(), -400.0];
            let y = slip_model_4_2(&TABLE_4_1, nu, om, f);
            for (row, b) in influence_rows(nu, om, f).iter().zip(y) {
                for r in 0..6 {
                    for c in 0..6 {
                        ata[r][c] += row[r] * row[c];
                    }
                    atb[r] += row[r] * b;
                }
            }
        }
        let p = solve::<6>(ata, atb);
        for k in 0..6 {
            assert!((p[k] - TABLE_4_1[k]).abs() < 1e-9, "{p:?}");
        }
    }
}
