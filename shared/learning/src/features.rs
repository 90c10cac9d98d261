//! The DNN's input and training target, Eq. (4.58)–(4.60).
//!
//! One MPC cycle k is a [`CycleRecord`] (the fields of lbmpc's
//! `LbmpcStatus` the network uses). Its feature vector γ_k (Eq. 4.59) holds
//! what is known before cycle k's QP: the error ᵇξ̃_k, the predicted states
//! ξ̂_{k+1..k+N|k−1} of the previous cycle, u_nlc,k, the reference
//! velocities v_des at k … k+N−1 and the telemetry (θ, φ, ρ₁, ρ₂).
//! [`FeatureHistory`] keeps the last l = 10 of them without allocating and
//! yields Γ_k, oldest first (Eq. 4.58).
//!
//! Online, lbmpc pushes cycle k before its QP (the predictions of cycle k
//! are not known yet and are not used by γ_k), asks the network, solves, and
//! then hands cycle k's predictions over with
//! [`FeatureHistory::set_last_predicted`]. Offline, etna-train pushes
//! recorded cycles, predictions included: both give the same Γ_k.

use crate::{FEATURES, HORIZON, INPUTS, OUTPUTS, SEQUENCE};

/// One MPC cycle as the network sees it (the `LbmpcStatus` fields of the same names).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleRecord {
    /// ᵇξ̃_k = (ᵇx̃, ᵇỹ, θ̃), Eq. (4.34).
    pub error: [f64; 3],
    /// Nominal predicted errors ξ̂_{k+1..k+N|k} of this cycle (without the
    /// NN offset), step-major.
    pub predicted: [f64; 3 * HORIZON],
    /// u_nlc,k = (v_x,nlc, ω_nlc), Eq. (4.44).
    pub u_nlc: [f64; 2],
    /// (v_x,des, ω_des) at j = k … k+N−1, step-major pairs.
    pub v_des: [f64; 2 * HORIZON],
    /// Telemetry π_k = (θ pitch, φ roll, ρ₁, ρ₂).
    pub telemetry: [f64; 4],
}

impl CycleRecord {
    /// All zeros.
    pub const ZERO: CycleRecord = CycleRecord {
        error: [0.0; 3],
        predicted: [0.0; 3 * HORIZON],
        u_nlc: [0.0; 2],
        v_des: [0.0; 2 * HORIZON],
        telemetry: [0.0; 4],
    };
}

impl Default for CycleRecord {
    fn default() -> Self {
        Self::ZERO
    }
}

/// Offsets of the parts of γ_s, Eq. (4.59).
mod layout {
    use crate::HORIZON;
    pub const ERROR: usize = 0;
    pub const PREDICTED: usize = ERROR + 3;
    pub const U_NLC: usize = PREDICTED + 3 * HORIZON;
    pub const V_DES: usize = U_NLC + 2;
    pub const TELEMETRY: usize = V_DES + 2 * HORIZON;
    pub const END: usize = TELEMETRY + 4;
}
const _: () = assert!(layout::END == FEATURES);

/// The feature vector γ_s of cycle `current`, Eq. (4.59):
/// (ᵇξ̃_s, ξ̂ of the previous cycle (`previous_predicted`), u_nlc,s, v_des,
/// π_s). `current.predicted` is not used.
pub fn feature_vector(
    current: &CycleRecord,
    previous_predicted: &[f64; 3 * HORIZON],
    out: &mut [f32; FEATURES],
) {
    fn put(out: &mut [f32], at: usize, values: &[f64]) {
        for (o, v) in out[at..at + values.len()].iter_mut().zip(values) {
            *o = *v as f32;
        }
    }
    put(out, layout::ERROR, &current.error);
    put(out, layout::PREDICTED, previous_predicted);
    put(out, layout::U_NLC, &current.u_nlc);
    put(out, layout::V_DES, &current.v_des);
    put(out, layout::TELEMETRY, &current.telemetry);
}

/// The last l = 10 feature vectors γ (a ring, no allocation) and the
/// predictions of the newest cycle, from which the next γ takes its
/// "previous predicted" part.
#[derive(Debug, Clone)]
pub struct FeatureHistory {
    ring: [[f32; FEATURES]; SEQUENCE],
    /// Index of the slot the next γ goes to.
    next: usize,
    len: usize,
    last_predicted: [f64; 3 * HORIZON],
}

impl Default for FeatureHistory {
    fn default() -> Self {
        Self::new()
    }
}

impl FeatureHistory {
    /// An empty history; the first cycle's "previous predicted" is zero.
    pub const fn new() -> Self {
        Self {
            ring: [[0.0; FEATURES]; SEQUENCE],
            next: 0,
            len: 0,
            last_predicted: [0.0; 3 * HORIZON],
        }
    }

    /// Forgets every cycle (after a gap, e.g. a mode switch or a lost cycle).
    pub fn clear(&mut self) {
        *self = Self::new();
    }

    /// Appends cycle `record`: its γ (Eq. 4.59) with the predictions of the
    /// previously pushed cycle, and remembers `record.predicted` for the next.
    pub fn push(&mut self, record: &CycleRecord) {
        let previous = self.last_predicted;
        feature_vector(record, &previous, &mut self.ring[self.next]);
        self.next = (self.next + 1) % SEQUENCE;
        self.len = (self.len + 1).min(SEQUENCE);
        self.last_predicted = record.predicted;
    }

    /// Replaces the predictions of the newest cycle (online: known only after
    /// its QP, which needed Γ_k first).
    pub fn set_last_predicted(&mut self, predicted: &[f64; 3 * HORIZON]) {
        self.last_predicted = *predicted;
    }

    /// Cycles held (≤ l).
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` before the first push.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// `true` once l cycles are held, i.e. Γ_k exists.
    pub fn is_full(&self) -> bool {
        self.len == SEQUENCE
    }

    /// Γ_k = (γ_{k−l+1} … γ_k), Eq. (4.58), oldest first, row-major
    /// (sequence × feature) as `NnRequest.features`; `false` (and `out`
    /// untouched) while fewer than l cycles are held.
    pub fn feature_matrix(&self, out: &mut [f32; INPUTS]) -> bool {
        if !self.is_full() {
            return false;
        }
        for (s, row) in out.chunks_exact_mut(FEATURES).enumerate() {
            row.copy_from_slice(&self.ring[(self.next + s) % SEQUENCE]);
        }
        true
    }
}

/// Training target of cycle `k`: E_i = ξ̃_{k+i} − ξ̂_{k+i|k}, i = 1..N, the
/// actual error i MPC cycles later minus cycle k's nominal prediction,
/// step-major; `None` when `records` ends before k + N.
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

/// Every training sample of a contiguous run of cycles, in order: for each
/// cycle k with a full history (k ≥ l − 1) and a target (k + N <
/// `records.len()`), `sample(k, Γ_k, E)`. The same [`FeatureHistory`] as
/// online, so training and inference see identical features.
pub fn for_each_training_sample(
    records: &[CycleRecord],
    mut sample: impl FnMut(usize, &[f32; INPUTS], &[f64; OUTPUTS]),
) {
    let mut history = FeatureHistory::new();
    let mut gamma = [0.0f32; INPUTS];
    for (k, record) in records.iter().enumerate() {
        history.push(record);
        let Some(target) = training_target(records, k) else {
            break;
        };
        if history.feature_matrix(&mut gamma) {
            sample(k, &gamma, &target);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record whose every field encodes its cycle `k` and position, so
    /// that a misplaced value is recognisable.
    fn record(k: usize) -> CycleRecord {
        let base = 1000.0 * k as f64;
        let mut r = CycleRecord::ZERO;
        r.error = [base + 1.0, base + 2.0, base + 3.0];
        for (i, p) in r.predicted.iter_mut().enumerate() {
            *p = base + 100.0 + i as f64;
        }
        r.u_nlc = [base + 200.0, base + 201.0];
        for (i, v) in r.v_des.iter_mut().enumerate() {
            *v = base + 300.0 + i as f64;
        }
        r.telemetry = [base + 400.0, base + 401.0, base + 402.0, base + 403.0];
        r
    }

    #[test]
    fn gamma_stacks_error_previous_prediction_u_nlc_v_des_and_telemetry() {
        let current = record(2);
        let previous = record(1).predicted;
        let mut g = [0.0f32; FEATURES];
        feature_vector(&current, &previous, &mut g);
        assert_eq!(&g[0..3], &[2001.0, 2002.0, 2003.0]);
        // ξ̂ of cycle 1: x̃, ỹ, θ̃ of step 1 are 1100, 1101, 1102.
        assert_eq!(&g[3..6], &[1100.0, 1101.0, 1102.0]);
        assert_eq!(g[32], 1129.0);
        assert_eq!(&g[33..35], &[2200.0, 2201.0]);
        assert_eq!(&g[35..37], &[2300.0, 2301.0]);
        assert_eq!(g[54], 2319.0);
        assert_eq!(&g[55..59], &[2400.0, 2401.0, 2402.0, 2403.0]);
    }

    #[test]
    fn the_feature_matrix_holds_the_last_ten_cycles_oldest_first() {
        let mut h = FeatureHistory::new();
        let mut m = [0.0f32; INPUTS];
        for k in 0..9 {
            h.push(&record(k));
            assert!(!h.feature_matrix(&mut m), "only {} cycles", k + 1);
        }
        for k in 9..13 {
            h.push(&record(k));
        }
        assert!(h.feature_matrix(&mut m));
        // Cycles 3..=12: the oldest row is cycle 3, whose previous prediction is cycle 2's.
        assert_eq!(m[0], 3001.0);
        assert_eq!(m[3], 2100.0);
        let last = &m[9 * FEATURES..];
        assert_eq!(last[0], 12001.0);
        assert_eq!(last[3], 11100.0);
        assert_eq!(last[58], 12403.0);
    }

    #[test]
    fn the_first_cycle_has_no_previous_prediction_and_online_equals_offline() {
        let mut offline = FeatureHistory::new();
        let mut online = FeatureHistory::new();
        for k in 0..12 {
            offline.push(&record(k));
            // Online the prediction is unknown when the cycle is pushed.
            let mut before_qp = record(k);
            before_qp.predicted = [f64::NAN; 3 * HORIZON];
            online.push(&before_qp);
            online.set_last_predicted(&record(k).predicted);
        }
        let (mut a, mut b) = ([0.0f32; INPUTS], [0.0f32; INPUTS]);
        assert!(offline.feature_matrix(&mut a) && online.feature_matrix(&mut b));
        assert_eq!(a, b);

        let mut first = FeatureHistory::new();
        first.push(&record(5));
        assert_eq!(first.ring[0][3..33], [0.0; 30]);
    }

    #[test]
    fn the_target_is_the_later_error_minus_this_cycles_prediction() {
        let records: Vec<_> = (0..12).map(record).collect();
        let e = training_target(&records, 1).unwrap();
        // E_1 = ξ̃_2 − ξ̂_{2|1}: (2001 − 1100, 2002 − 1101, 2003 − 1102).
        assert_eq!(&e[0..3], &[901.0, 901.0, 901.0]);
        // E_10 = ξ̃_11 − ξ̂_{11|1} (the last three predictions, 1127..1129).
        assert_eq!(
            &e[27..30],
            &[11001.0 - 1127.0, 11002.0 - 1128.0, 11003.0 - 1129.0]
        );
        assert!(training_target(&records, 2).is_none());
    }

    #[test]
    fn training_samples_need_a_full_history_and_a_target() {
        let records: Vec<_> = (0..25).map(record).collect();
        let mut ks = Vec::new();
        for_each_training_sample(&records, |k, gamma, target| {
            assert_eq!(gamma[9 * FEATURES], (1000 * k + 1) as f32);
            assert_eq!(*target, training_target(&records, k).unwrap());
            ks.push(k);
        });
        // k from l − 1 = 9 to len − N − 1 = 14.
        assert_eq!(ks, (9..=14).collect::<Vec<_>>());
        let mut none = 0;
        for_each_training_sample(&records[..19], |_, _, _| none += 1);
        assert_eq!(none, 0);
    }
}
