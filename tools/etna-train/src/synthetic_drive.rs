//! Recordings of a simulated LB-MPC error process with a known,
//! slope-dependent bias: the tracking error follows the nominal linear
//! dynamics of the MPC plus a drift that depends on the attitude (downhill
//! slip on the 15° slope of the PEL, §4.2.2) and white noise. The nominal
//! predictions omit the drift, so E_i holds it: a residual that the network
//! can learn from the telemetry in γ, Eq. (4.59), up to the noise.

use crate::recording::{LbmpcRecord, LBMPC_TOPIC};
use etna_learning::{CycleRecord, HORIZON};
use etna_telemetry::mcap_writer::RecorderError;
use etna_telemetry::McapRecorder;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde_json::json;
use std::path::Path;

/// Slope of the rear part of the test bed, rad (15°, §4.2.2).
pub const SLOPE_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;
/// Duration of one lap, s.
const LAP_S: f64 = 40.0;
/// Desired forward velocity, m/s (§4.2.2).
const V_DES: f64 = 0.3;
/// Drift per unit sine of the attitude, (m/s, m/s, rad/s): forward from pitch,
/// lateral and heading from roll.
pub const DRIFT_GAIN: [f64; 3] = [-0.15, -0.25, 0.2];
/// NLC gains K_x, K_y, K_θ of §4.2.2.
const NLC_GAINS: [f64; 3] = [0.045, 3.529, 1.258];

/// Parameters of a simulated drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticDrive {
    /// MPC cycles.
    pub cycles: usize,
    /// MPC rate, Hz.
    pub rate_hz: f64,
    /// Standard deviation of the per-cycle error noise, m (rad for θ̃) per √s.
    pub noise: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl SyntheticDrive {
    /// `seconds` of driving at `rate_hz`.
    pub fn of_duration(seconds: f64, rate_hz: f64, seed: u64) -> Self {
        Self {
            cycles: (seconds * rate_hz).round() as usize,
            rate_hz,
            noise: 0.003,
            seed,
        }
    }
}

/// Attitude and bogie angles π(t) = (θ, φ, ρ₁, ρ₂) and the reference yaw
/// rate of a figure-of-eight lap that climbs the slope in its rear half.
fn course(t: f64) -> ([f64; 4], f64) {
    let phase = 2.0 * std::f64::consts::PI * t / LAP_S;
    let on_slope = (0.5 + 0.5 * (3.0 * phase.sin()).tanh()).clamp(0.0, 1.0);
    let heading = phase + 0.9 * (2.0 * phase).sin();
    let pitch = SLOPE_RAD * on_slope * heading.cos();
    let roll = SLOPE_RAD * on_slope * heading.sin();
    let rho1 = 0.05 * (3.0 * phase).sin();
    let omega = 2.0 * std::f64::consts::PI / LAP_S * (1.0 + 1.8 * (2.0 * phase).cos());
    ([pitch, roll, rho1, -0.8 * rho1], omega)
}

/// Nominal error dynamics A_d of one cycle at (v_des, ω_des): the
/// linearised closed loop of (4.47)–(4.51) to first order in Δt.
fn nominal(dt: f64, omega: f64) -> [[f64; 3]; 3] {
    let [kx, ky, kt] = NLC_GAINS;
    [
        [1.0 - kx * dt, omega * dt, 0.0],
        [-omega * dt, 1.0, V_DES * dt],
        [0.0, -V_DES * ky * dt, 1.0 - V_DES * kt * dt],
    ]
}

fn apply(a: &[[f64; 3]; 3], x: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| (0..3).map(|c| a[r][c] * x[c]).sum())
}

/// Simulates the cycles of `drive`.
pub fn simulate(drive: &SyntheticDrive) -> Vec<LbmpcRecord> {
    let dt = 1.0 / drive.rate_hz;
    let mut rng = ChaCha8Rng::seed_from_u64(drive.seed);
    let noise = Normal::new(0.0, drive.noise * dt.sqrt()).expect("finite noise");
    let imu = Normal::new(0.0, 0.002).expect("finite noise");
    let total = drive.cycles + HORIZON;
    let mut errors = Vec::with_capacity(total);
    let mut xi = [0.05, -0.04, 0.03];
    for k in 0..total {
        errors.push(xi);
        let t = k as f64 * dt;
        let (pi, omega) = course(t);
        let a = nominal(dt, omega);
        let drift = [
            DRIFT_GAIN[0] * pi[0].sin(),
            DRIFT_GAIN[1] * pi[1].sin(),
            DRIFT_GAIN[2] * pi[1].sin(),
        ];
        let next = apply(&a, &xi);
        xi = std::array::from_fn(|c| next[c] + drift[c] * dt + noise.sample(&mut rng));
    }
    (0..drive.cycles)
        .map(|k| {
            let t = k as f64 * dt;
            let (mut telemetry, _) = course(t);
            telemetry
                .iter_mut()
                .for_each(|x| *x += imu.sample(&mut rng));
            let error = errors[k];
            let mut predicted = [0.0; 3 * HORIZON];
            let mut v_des = [0.0; 2 * HORIZON];
            let mut p = error;
            for i in 0..HORIZON {
                let (_, omega) = course(t + i as f64 * dt);
                v_des[2 * i] = V_DES;
                v_des[2 * i + 1] = omega;
                p = apply(&nominal(dt, course(t).1), &p);
                predicted[3 * i..3 * i + 3].copy_from_slice(&p);
            }
            let [kx, ky, kt] = NLC_GAINS;
            let u_nlc = [
                V_DES * error[2].cos() + kx * error[0],
                v_des[1] + V_DES * (ky * error[1] + kt * error[2].sin()),
            ];
            LbmpcRecord {
                t,
                mode: 1,
                flags: if rng.random::<f64>() < 0.001 { 4 } else { 0 },
                cycle: CycleRecord {
                    error,
                    predicted,
                    u_nlc,
                    v_des,
                    telemetry,
                },
            }
        })
        .collect()
}

/// The JSON of one cycle as the recorder writes an `LbmpcStatus` (NaN and
/// ±∞ as `null`).
pub fn status_json(record: &LbmpcRecord, seq: u64) -> String {
    let stamp_ns = (record.t * 1e9).round() as u64;
    json!({
        "header": {"seq": seq, "stamp_ns": stamp_ns, "tick": stamp_ns / 1_000_000,
                   "input_stamp_ns": stamp_ns, "source_id": 0, "flags": 1},
        "mode": record.mode,
        "flags": record.flags,
        "error": record.cycle.error,
        "u_nlc": record.cycle.u_nlc,
        "u_mpc": [0.0, 0.0],
        "v_des": record.cycle.v_des,
        "telemetry": record.cycle.telemetry,
        "predicted": record.cycle.predicted,
        "nn_offset": vec![0.0f64; 3 * HORIZON],
        "qp_iterations": 3,
        "solve_time_us": 12.5,
    })
    .to_string()
}

/// Writes `records` as the `etna/obc/lbmpc` channel of a new MCAP recording.
pub fn write_recording(path: &Path, records: &[LbmpcRecord]) -> Result<(), RecorderError> {
    write_channel(path, LBMPC_TOPIC, records)
}

/// As [`write_recording`] but on `topic` (to test a recording without the
/// `etna/obc/lbmpc` channel).
pub fn write_channel(
    path: &Path,
    topic: &str,
    records: &[LbmpcRecord],
) -> Result<(), RecorderError> {
    let mut recorder = McapRecorder::create(path)?;
    let channel = recorder.add_channel(topic, "etna.LbmpcStatus", r#"{"type": "object"}"#)?;
    for (i, r) in records.iter().enumerate() {
        let stamp_ns = (r.t * 1e9).round() as u64;
        recorder.write(
            channel,
            stamp_ns,
            stamp_ns,
            status_json(r, i as u64 + 1).as_bytes(),
            i as u32 + 1,
        )?;
    }
    recorder.finish()
}
