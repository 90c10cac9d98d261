//! How much of the MPC's prediction error the DNN explains (Exp. 4.2,
//! Fig. 4.11), computed offline from the `etna/obc/lbmpc` channel of an
//! LB-MPC run (open or closed loop).
//!
//! For each MPC cycle k whose DNN answered, the MPC's actual prediction
//! errors are E_i = ξ̃_{k+i} − ξ̂_{k+i|k}, i = 1..N (the training target of
//! `etna_learning::training_target`), and the DNN's prediction of them is
//! NN(Γ_k) (`LbmpcStatus::nn_offset`). Per component (x, y, θ) the report
//! gives the coefficient of determination
//! R² = 1 − Σ (E − NN)² / Σ (E − Ē)², for the next step (i = 1, what
//! Fig. 4.11 plots) and pooled over the whole horizon. R² = 1 is a perfect
//! prediction, 0 is no better than the mean error, negative is worse.
//!
//! Only cycles after the settling time count, and only windows k … k + N of
//! consecutive MPC cycles (no stale feedback, no gap in the tick sequence).

use etna_contracts::{lbmpc_flags, lbmpc_mode, LbmpcStatus, Sample, LBMPC_HORIZON};
use etna_learning::features::{training_target, CycleRecord};
use etna_telemetry::mcap_reader::Recording;
use serde::Serialize;
use std::path::Path;

/// The LB-MPC status channel.
pub const LBMPC_TOPIC: &str = "etna/obc/lbmpc";

/// R² of the DNN's predictions of the MPC prediction errors (Fig. 4.11).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PredictionMetrics {
    /// MPC cycles with a DNN answer and a full target window after the settling time.
    pub cycles: usize,
    /// R² of (x, y, θ) for the next step, i = 1.
    pub r2_next_step: [f64; 3],
    /// R² of (x, y, θ) pooled over i = 1..N.
    pub r2_horizon: [f64; 3],
    /// RMS of the actual prediction errors E_1 (x, y in m, θ in rad).
    pub rms_error_next_step: [f64; 3],
    /// RMS of E_1 − NN_1 (what remains after the DNN's correction).
    pub rms_residual_next_step: [f64; 3],
}

/// Sums of one component for R².
#[derive(Debug, Default, Clone, Copy)]
struct Moments {
    n: f64,
    sum: f64,
    sum_sq: f64,
    residual_sq: f64,
}

impl Moments {
    fn add(&mut self, actual: f64, predicted: f64) {
        self.n += 1.0;
        self.sum += actual;
        self.sum_sq += actual * actual;
        self.residual_sq += (actual - predicted) * (actual - predicted);
    }
    /// 1 − SS_res / SS_tot; NaN without variance.
    fn r2(&self) -> f64 {
        let ss_tot = self.sum_sq - self.sum * self.sum / self.n;
        if self.n < 2.0 || ss_tot <= 0.0 {
            return f64::NAN;
        }
        1.0 - self.residual_sq / ss_tot
    }
    fn rms(&self) -> f64 {
        (self.sum_sq / self.n).sqrt()
    }
    fn rms_residual(&self) -> f64 {
        (self.residual_sq / self.n).sqrt()
    }
}

fn record(s: &LbmpcStatus) -> CycleRecord {
    CycleRecord {
        error: s.error,
        predicted: s.predicted,
        u_nlc: s.u_nlc,
        v_des: s.v_des,
        telemetry: s.telemetry,
    }
}

/// Whether cycle `s` ran an LB-MPC mode with a DNN answer.
fn answered(s: &LbmpcStatus) -> bool {
    (s.mode == lbmpc_mode::LBMPC_OPEN || s.mode == lbmpc_mode::LBMPC_CLOSED)
        && s.flags & (lbmpc_flags::NN_LATE | lbmpc_flags::NN_WARMUP | lbmpc_flags::STALE_FEEDBACK)
            == 0
        && s.nn_offset.iter().any(|v| *v != 0.0)
}

/// The metrics of `statuses` (in tick order), counting cycles stamped at or
/// after `settle_s`; `None` when no cycle had a DNN answer and a target.
pub fn compute(statuses: &[LbmpcStatus], settle_s: f64) -> Option<PredictionMetrics> {
    let period = statuses
        .windows(2)
        .map(|w| w[1].header.tick.saturating_sub(w[0].header.tick))
        .filter(|d| *d > 0)
        .min()?;
    let records: Vec<CycleRecord> = statuses.iter().map(record).collect();
    let settle_tick = etna_contracts::ticks_from_seconds(settle_s.max(0.0));
    let mut next = [Moments::default(); 3];
    let mut horizon = [Moments::default(); 3];
    let mut cycles = 0;
    for k in 0..statuses.len() {
        let s = &statuses[k];
        if s.header.tick < settle_tick || !answered(s) || k + LBMPC_HORIZON >= statuses.len() {
            continue;
        }
        // The window must be consecutive MPC cycles with fresh feedback.
        let window = &statuses[k..=k + LBMPC_HORIZON];
        let consecutive = window.windows(2).all(|w| {
            w[1].header.tick == w[0].header.tick + period
                && w[1].flags & lbmpc_flags::STALE_FEEDBACK == 0
        });
        if !consecutive {
            continue;
        }
        let Some(target) = training_target(&records, k) else {
            continue;
        };
        cycles += 1;
        for i in 0..LBMPC_HORIZON {
            for (a, m) in horizon.iter_mut().enumerate() {
                m.add(target[3 * i + a], s.nn_offset[3 * i + a]);
            }
        }
        for (a, m) in next.iter_mut().enumerate() {
            m.add(target[a], s.nn_offset[a]);
        }
    }
    (cycles > 0).then(|| PredictionMetrics {
        cycles,
        r2_next_step: next.map(|m| m.r2()),
        r2_horizon: horizon.map(|m| m.r2()),
        rms_error_next_step: next.map(|m| m.rms()),
        rms_residual_next_step: next.map(|m| m.rms_residual()),
    })
}

/// The metrics of the recording's `etna/obc/lbmpc` channel.
pub fn from_recording(
    recording: &Recording,
    settle_s: f64,
) -> Result<Option<PredictionMetrics>, String> {
    let mut statuses = Vec::new();
    for m in recording.on_topic(LBMPC_TOPIC) {
        let text = std::str::from_utf8(&m.payload).map_err(|e| format!("{LBMPC_TOPIC}: {e}"))?;
        statuses.push(LbmpcStatus::from_json(text).map_err(|e| format!("{LBMPC_TOPIC}: {e}"))?);
    }
    statuses.sort_by_key(|s| s.header.tick);
    Ok(compute(&statuses, settle_s))
}

/// Computes the metrics and, when there are any, writes them as the
/// `lbmpc_prediction` block of `metrics.json` (and
/// `lbmpc_prediction_metrics.json`).
pub fn write(
    recording: &Recording,
    settle_s: f64,
    out_dir: &Path,
) -> Result<Option<PredictionMetrics>, String> {
    let Some(m) = from_recording(recording, settle_s)? else {
        return Ok(None);
    };
    let value = serde_json::to_value(&m).map_err(|e| e.to_string())?;
    crate::metrics_file::write_metrics_block(out_dir, "lbmpc_prediction", &value)?;
    Ok(Some(m))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// MPC cycles every 100 ticks whose error grows by `drift` per cycle in
    /// x while the nominal prediction stays at zero: E_i = error_{k+i}.
    fn drifting_run(n: usize, nn: impl Fn(usize, usize) -> f64) -> Vec<LbmpcStatus> {
        (0..n)
            .map(|k| {
                let mut s = LbmpcStatus::zeroed();
                s.header.tick = 100 * k as u64;
                s.mode = lbmpc_mode::LBMPC_OPEN;
                // A varying error so that E has variance.
                s.error = [0.01 * (k as f64 * 0.3).sin(), 0.002 * k as f64, 0.0];
                for i in 0..LBMPC_HORIZON {
                    s.nn_offset[3 * i] = nn(k, i);
                    s.nn_offset[3 * i + 1] = 1e-9;
                }
                s
            })
            .collect()
    }

    #[test]
    fn a_perfect_prediction_has_r2_one_and_none_has_r2_zero_or_below() {
        let errors: Vec<f64> = (0..60).map(|k| 0.01 * (k as f64 * 0.3).sin()).collect();
        let perfect = drifting_run(60, |k, i| errors.get(k + i + 1).copied().unwrap_or(0.0));
        let m = compute(&perfect, 0.0).unwrap();
        assert_eq!(m.cycles, 60 - LBMPC_HORIZON);
        assert!((m.r2_next_step[0] - 1.0).abs() < 1e-12, "{m:?}");
        assert!((m.r2_horizon[0] - 1.0).abs() < 1e-12, "{m:?}");
        assert!(m.rms_residual_next_step[0] < 1e-12);
        // A constant (the mean is ~0, so R² ≤ 0 up to the mean's offset).
        let constant = drifting_run(60, |_, _| 1e-6);
        let m = compute(&constant, 0.0).unwrap();
        assert!(m.r2_next_step[0] <= 0.01, "{m:?}");
        // y grows linearly and the DNN says ~0: R² well below zero.
        assert!(m.r2_next_step[1] < 0.0, "{m:?}");
    }

    #[test]
    fn cycles_before_settling_late_answers_and_gaps_do_not_count() {
        let mut run = drifting_run(60, |_, _| 0.001);
        run[20].flags |= lbmpc_flags::NN_LATE;
        // A gap: cycle 40 missing.
        run.remove(40);
        let all = compute(&run, 0.0).unwrap().cycles;
        // Settling at 1 s = 1000 ticks drops cycles 0..9.
        let settled = compute(&run, 1.0).unwrap().cycles;
        assert_eq!(all - settled, 10);
        // 59 cycles, 10 without a full window at the end, 1 late, 10 whose window spans the gap.
        assert_eq!(all, 59 - LBMPC_HORIZON - 1 - LBMPC_HORIZON);
    }

    #[test]
    fn a_run_without_dnn_answers_has_no_metrics() {
        let mut run = drifting_run(30, |_, _| 0.0);
        for s in &mut run {
            s.nn_offset = [0.0; 3 * LBMPC_HORIZON];
        }
        assert!(compute(&run, 0.0).is_none());
        for s in &mut run {
            s.mode = lbmpc_mode::MPC;
            s.nn_offset[0] = 0.5;
        }
        assert!(compute(&run, 0.0).is_none());
    }
}
