//! Feature sequences Γ_k (Eq. 4.58–4.59) and training targets E_i of a run
//! of consecutive recorded MPC cycles.
//!
//! Provisional: the same definitions as `etna_learning::features` (h_nn),
//! which replaces this module once it is merged.

use etna_contracts::samples::nn::{NN_FEATURES, NN_OUTPUTS, NN_SEQUENCE};

/// Prediction horizon N of the MPC, §4.2.2.
pub const HORIZON: usize = 10;
/// n_γ, Eq. (4.59).
pub const FEATURES: usize = NN_FEATURES;
/// l, Eq. (4.58).
pub const SEQUENCE: usize = NN_SEQUENCE;
/// Length of Γ_k (l × n_γ, oldest γ first).
pub const INPUTS: usize = SEQUENCE * FEATURES;
/// 3N, Eq. (4.60).
pub const OUTPUTS: usize = NN_OUTPUTS;

/// One MPC cycle as the network sees it (the `LbmpcStatus` fields of the same names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleRecord {
    /// ᵇξ̃_k = (ᵇx̃, ᵇỹ, θ̃), Eq. (4.34).
    pub error: [f64; 3],
    /// Nominal predicted errors ξ̂_{k+1..k+N|k}, step-major.
    pub predicted: [f64; 3 * HORIZON],
    /// u_nlc,k, Eq. (4.44).
    pub u_nlc: [f64; 2],
    /// (v_x,des, ω_des) at j = k … k+N−1, step-major pairs.
    pub v_des: [f64; 2 * HORIZON],
    /// Telemetry π_k = (θ, φ, ρ₁, ρ₂).
    pub telemetry: [f64; 4],
}

/// γ_s, Eq. (4.59): (ᵇξ̃_s, the previous cycle's predictions, u_nlc,s, v_des, π_s).
pub fn feature_vector(
    current: &CycleRecord,
    previous_predicted: &[f64; 3 * HORIZON],
    out: &mut [f32; FEATURES],
) {
    let parts: [&[f64]; 5] = [
        &current.error,
        previous_predicted,
        &current.u_nlc,
        &current.v_des,
        &current.telemetry,
    ];
    for (o, v) in out.iter_mut().zip(parts.into_iter().flatten()) {
        *o = *v as f32;
    }
}

/// E_i = ξ̃_{k+i} − ξ̂_{k+i|k}, i = 1..N, step-major; `None` past the end.
pub fn training_target(records: &[CycleRecord], k: usize) -> Option<[f64; OUTPUTS]> {
    if k + HORIZON >= records.len() {
        return None;
    }
    let mut e = [0.0; OUTPUTS];
    for i in 1..=HORIZON {
        for a in 0..3 {
            e[3 * (i - 1) + a] = records[k + i].error[a] - records[k].predicted[3 * (i - 1) + a];
        }
    }
    Some(e)
}

/// Every training sample of a run, in order: `sample(k, Γ_k, E)` for each k
/// with l cycles up to it (k ≥ l − 1; the first γ's previous prediction is
/// zero, as online after a gap) and N after it.
pub fn for_each_training_sample(
    records: &[CycleRecord],
    mut sample: impl FnMut(usize, &[f32; INPUTS], &[f64; OUTPUTS]),
) {
    let mut gamma = [0.0f32; INPUTS];
    let mut row = [0.0f32; FEATURES];
    for k in SEQUENCE - 1..records.len() {
        let Some(target) = training_target(records, k) else {
            break;
        };
        for (r, s) in (k + 1 - SEQUENCE..=k).enumerate() {
            let previous = if s == 0 {
                [0.0; 3 * HORIZON]
            } else {
                records[s - 1].predicted
            };
            feature_vector(&records[s], &previous, &mut row);
            gamma[r * FEATURES..(r + 1) * FEATURES].copy_from_slice(&row);
        }
        sample(k, &gamma, &target);
    }
}
