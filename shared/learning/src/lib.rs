//! etna-learning: the DNN term NN(Γ_k) of the learning-based MPC, §4.2.1.
//!
//! - [`features`]: the feature vectors γ_s (Eq. 4.59), the feature matrix
//!   Γ_k (Eq. 4.58) from a fixed-capacity history of MPC cycles, and the
//!   training target E_i: one implementation for lbmpc (online) and
//!   etna-train (offline).
//! - [`network`]: the LSTM residual network (immutable weights, preallocated
//!   workspace, allocation-free f32 forward pass).
//! - [`weights_file`]: safetensors loading (PyTorch `state_dict` names) with
//!   validation, and writing.
//! - [`client`]: [`NnClient`], the iceoryx2 request-response client of
//!   dnn_inference on `etna/obc/nn`, with a deadline.

pub mod activation;
pub mod client;
pub mod features;
pub mod network;
pub mod weights_file;

pub use client::{
    create_nn_node, create_nn_node_with, open_nn_event, open_nn_service, NnAnswer, NnClient,
    NnClientCounters, NnIpc, NnNode, NnService,
};
pub use features::{
    feature_vector, for_each_training_sample, training_target, CycleRecord, FeatureHistory,
};
pub use network::{Network, NetworkParameters, Workspace, TENSOR_SHAPES, TRAINABLE_TENSORS};
pub use weights_file::{
    load_weights, parse_weights, read_parameters, weights_bytes, weights_override, write_weights,
    WeightsError, WEIGHTS_FORMAT, WEIGHTS_OVERRIDE_ENV,
};

use etna_contracts::samples::nn::{NN_FEATURES, NN_OUTPUTS, NN_SEQUENCE};

/// Prediction horizon N of the MPC, §4.2.2.
pub const HORIZON: usize = 10;
/// Feature vector length n_γ = 3 + 3N + 2 + 2N + 4 = 59, Eq. (4.59).
pub const FEATURES: usize = NN_FEATURES;
/// Number of feature vectors l in Γ_k, Eq. (4.58).
pub const SEQUENCE: usize = NN_SEQUENCE;
/// Length of Γ_k as sent to dnn_inference (l × n_γ, oldest γ first).
pub const INPUTS: usize = SEQUENCE * FEATURES;
/// Network output 3 × N, step-major, Eq. (4.60).
pub const OUTPUTS: usize = NN_OUTPUTS;
/// LSTM hidden units (§4.2.1: "about 25").
pub const HIDDEN: usize = 25;
/// LSTM gate rows 4 × hidden (PyTorch order i, f, g, o).
pub const GATES: usize = 4 * HIDDEN;
/// Units of the first dense layer (ReLU).
pub const DENSE: usize = 64;

const _: () = assert!(FEATURES == 3 + 3 * HORIZON + 2 + 2 * HORIZON + 4);
const _: () = assert!(OUTPUTS == 3 * HORIZON);
