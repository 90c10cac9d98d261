//! etna-train: trains the residual network NN(Γ_k) of the learning-based MPC
//! (§4.2.1, Eq. 4.54 and 4.58–4.61) on board, from recorded drives, with candle.
//!
//! - [`recording`] reads the `etna/obc/lbmpc` channel of MCAP recordings and
//!   refuses NaN rows, missing fields and recordings without the channel;
//! - [`features`] builds the feature sequences Γ_k (4.58–4.59) and the
//!   targets E_i of each training window;
//! - [`dataset`] cuts the recordings into windows, splits them into a
//!   training and a validation part and standardises them;
//! - [`network`] is the LSTM network of §4.2.2 in candle, with PyTorch's
//!   parameter names;
//! - [`training`] runs AdamW on mini-batches with early stopping;
//! - [`weights_file`] writes and reads the safetensors file
//!   (`etna.lbmpc_residual.v1`) that `dnn_inference` loads;
//! - [`learning_curve`] draws the training and validation loss per epoch;
//! - [`synthetic_drive`] writes recordings of a simulated error process with
//!   a known slope-dependent bias, for the tests and the training benchmark.

pub mod dataset;
pub mod features;
pub mod inference;
pub mod learning_curve;
pub mod network;
pub mod recording;
pub mod standardization;
pub mod synthetic_drive;
pub mod training;
pub mod weights_file;

pub use dataset::{Dataset, DatasetError, SplitOptions};
pub use network::{NetworkShape, ResidualNetwork};
pub use recording::{read_lbmpc_records, LbmpcRecord, RecordingError, LBMPC_TOPIC};
pub use training::{train, EpochLosses, TrainOptions, TrainOutcome};
pub use weights_file::{read_weights, write_weights, TrainingProvenance, WeightsFile};
