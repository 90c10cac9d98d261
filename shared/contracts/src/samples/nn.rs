//! Request-response samples between lbmpc and dnn_inference (`etna/obc/nn`),
//! Eq. (4.58)–(4.60), and the reload command of dnn_inference
//! (`etna/obc/nn_reload`).

use crate::sample;
use crate::sample::{RangeCheck, SampleError};
use iceoryx2::prelude::ZeroCopySend;

/// Feature vector length n_γ, §4.2.2.
pub const NN_FEATURES: usize = 59;
/// Number of feature sequences l, §4.2.2.
pub const NN_SEQUENCE: usize = 10;
/// Output size 3 × N with N = 10, Eq. (4.60).
pub const NN_OUTPUTS: usize = 30;

sample! {
    /// Feature matrix Γ_k, Eq. (4.58): l = 10 feature vectors γ_s, oldest
    /// first, each n_γ = 59 long (row-major: sequence × feature).
    pub struct NnRequest = "etna.NnRequest", size 2408 {
        /// Sequence length used (must be 10).
        seq_len: u32 => "",
        /// Features per step used (must be 59).
        n_features: u32 => "",
        /// Γ_k, row-major, oldest γ first.
        features: [f32; NN_FEATURES * NN_SEQUENCE] => "",
    }
}

sample! {
    /// Predicted error sequence NN(Γ_k), Eq. (4.60), step-major: (Δx̂, Δŷ,
    /// Δθ̂) of horizon step 1, then step 2, … step N: the de-standardised
    /// cumulative prediction errors E_i, i = 1..N.
    pub struct NnResponse = "etna.NnResponse", size 168 {
        /// Outputs used: 30, or 0 when the request was refused.
        n_outputs: u32 => "",
        /// Weights generation that answered: 1 for the file loaded at start,
        /// + 1 per hot reload.
        generation: u32 => "",
        /// (Δx̂, Δŷ, Δθ̂) of step 1, then step 2, …, step-major.
        output: [f32; NN_OUTPUTS] => "m, m, rad",
    }
}

sample! {
    /// Command to dnn_inference: reload the weights file now (as a change of
    /// its modification time would), keeping the running network if the file
    /// is refused.
    pub struct NnReloadCmd = "etna.NnReloadCmd", size 48 {
        /// Reserved, zero.
        reserved: u64 => "",
    }
}

impl RangeCheck for NnRequest {
    fn check_ranges(&self) -> Result<(), SampleError> {
        let refuse = |field, reason: String| SampleError {
            type_name: "etna.NnRequest",
            field,
            reason,
        };
        if self.seq_len as usize != NN_SEQUENCE {
            return Err(refuse(
                "seq_len",
                format!("{} ≠ l = {NN_SEQUENCE}", self.seq_len),
            ));
        }
        if self.n_features as usize != NN_FEATURES {
            return Err(refuse(
                "n_features",
                format!("{} ≠ n_γ = {NN_FEATURES}", self.n_features),
            ));
        }
        Ok(())
    }
}

impl RangeCheck for NnResponse {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.n_outputs != 0 && self.n_outputs as usize != NN_OUTPUTS {
            return Err(SampleError {
                type_name: "etna.NnResponse",
                field: "n_outputs",
                reason: format!("{} is neither 0 nor {NN_OUTPUTS}", self.n_outputs),
            });
        }
        Ok(())
    }
}

impl RangeCheck for NnReloadCmd {}
