//! Where the DNN term NN(Γ_k) of (4.54) comes from. In a process graph the
//! node asks `dnn_inference` over iceoryx2 with a deadline; in the
//! in-process runner it runs the same network directly, so both give the
//! same numbers. Either answers `None` when it has no answer in time: the
//! cycle then runs the plain MPC (counted, said in diagnostics).

use etna_contracts::samples::nn::{NN_FEATURES, NN_SEQUENCE};
use etna_contracts::LBMPC_HORIZON;
use etna_runtime::ClockMode;

/// Γ_k of (4.58): the l last feature vectors γ_s (4.59), oldest first.
pub type FeatureMatrix = [[f32; NN_FEATURES]; NN_SEQUENCE];

/// A source of the DNN residual.
pub trait ResidualSource: Send {
    /// NN(Γ_k), step-major (Δx̂, Δŷ, Δθ̂ of step 1, then step 2, …), or
    /// `None` when late or absent. `clock` says whether a deadline in wall
    /// time applies (real time) or the answer is waited for (lockstep).
    fn predict(&mut self, features: &FeatureMatrix, clock: ClockMode)
        -> Option<[f64; 3 * LBMPC_HORIZON]>;
    /// What the source is, for diagnostics.
    fn describe(&self) -> &'static str;
}

/// No network configured: every cycle is a plain MPC cycle.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoResidual;

impl ResidualSource for NoResidual {
    fn predict(
        &mut self,
        _features: &FeatureMatrix,
        _clock: ClockMode,
    ) -> Option<[f64; 3 * LBMPC_HORIZON]> {
        None
    }
    fn describe(&self) -> &'static str {
        "none (no [controller.lbmpc] weights)"
    }
}

/// The l last feature vectors γ_s (4.59) of the MPC cycles, a ring.
#[derive(Debug, Clone)]
pub struct FeatureHistory {
    ring: FeatureMatrix,
    /// Vectors pushed so far (saturating at l).
    filled: usize,
    /// Index of the oldest vector.
    head: usize,
}

impl Default for FeatureHistory {
    fn default() -> Self {
        Self {
            ring: [[0.0; NN_FEATURES]; NN_SEQUENCE],
            filled: 0,
            head: 0,
        }
    }
}

impl FeatureHistory {
    /// Appends γ_k = (ᵇξ̃_k, ξ̂ of the previous cycle (3N), u_nlc,k, v_des (2N), π_k), Eq. (4.59).
    pub fn push(
        &mut self,
        error: &[f64; 3],
        previous_prediction: &[f64; 3 * LBMPC_HORIZON],
        u_nlc: &[f64; 2],
        v_des: &[f64; 2 * LBMPC_HORIZON],
        telemetry: &[f64; 4],
    ) {
        let slot = if self.filled < NN_SEQUENCE {
            self.filled += 1;
            (self.head + self.filled - 1) % NN_SEQUENCE
        } else {
            let s = self.head;
            self.head = (self.head + 1) % NN_SEQUENCE;
            s
        };
        let g = &mut self.ring[slot];
        let parts = error
            .iter()
            .chain(previous_prediction)
            .chain(u_nlc)
            .chain(v_des)
            .chain(telemetry);
        for (dst, src) in g.iter_mut().zip(parts) {
            *dst = *src as f32;
        }
    }

    /// Γ_k, oldest first, once l vectors were pushed.
    pub fn matrix(&self, out: &mut FeatureMatrix) -> bool {
        if self.filled < NN_SEQUENCE {
            return false;
        }
        for (i, row) in out.iter_mut().enumerate() {
            *row = self.ring[(self.head + i) % NN_SEQUENCE];
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_matrix_is_the_last_l_vectors_oldest_first() {
        let mut h = FeatureHistory::default();
        let mut m = [[0.0; NN_FEATURES]; NN_SEQUENCE];
        for k in 0..13 {
            assert_eq!(h.matrix(&mut m), k >= NN_SEQUENCE);
            let e = [k as f64, 0.0, 0.0];
            h.push(&e, &[0.5; 30], &[0.3, 0.1], &[0.2; 20], &[0.0, 0.1, 0.2, 0.3]);
        }
        assert!(h.matrix(&mut m));
        // Pushed 0..=12: the window holds 3..=12.
        for (i, row) in m.iter().enumerate() {
            assert_eq!(row[0], (3 + i) as f32);
            assert_eq!(row[3], 0.5);
            assert_eq!(row[33], 0.3);
            assert_eq!(row[35], 0.2);
            assert_eq!(row[58], 0.3);
        }
    }
}
