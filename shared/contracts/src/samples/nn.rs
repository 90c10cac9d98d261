//! Request-response samples between lbmpc and dnn_inference (`etna/obc/nn`), Eq. (4.58)–(4.60).

use crate::sample;
use crate::sample::RangeCheck;
use iceoryx2::prelude::ZeroCopySend;

/// Feature vector length n_γ, §4.2.2.
pub const NN_FEATURES: usize = 59;
/// Number of feature sequences l, §4.2.2.
pub const NN_SEQUENCE: usize = 10;
/// Output size 3 × N with N = 10, Eq. (4.60).
pub const NN_OUTPUTS: usize = 30;

sample! {
    /// Feature matrix Γ_k, Eq. (4.58), row-major (sequence × feature).
    pub struct NnRequest = "etna.NnRequest", size 2408 {
        /// Sequence length used (≤ 10).
        seq_len: u32 => "",
        /// Features per step used (≤ 59).
        n_features: u32 => "",
        /// Γ_k, row-major.
        features: [f32; NN_FEATURES * NN_SEQUENCE] => "",
    }
}

sample! {
    /// Predicted error sequence NN(Γ_k), Eq. (4.60), row-major (3 × N).
    pub struct NnResponse = "etna.NnResponse", size 168 {
        /// Outputs used (≤ 30).
        n_outputs: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
        /// Δx̂, Δŷ, Δθ̂ over the horizon.
        output: [f32; NN_OUTPUTS] => "m, m, rad",
    }
}

impl RangeCheck for NnRequest {}
impl RangeCheck for NnResponse {}
