//! etna-train: trains the residual network NN(Γ_k) of the learning-based MPC
//! (§4.2.1, Eq. 4.54 and 4.58–4.61) on board, from recorded drives, with candle.
//!
//! - [`recording`] reads the `etna/obc/lbmpc` channel of MCAP recordings and
//!   refuses NaN rows, missing fields and recordings without the channel;
//! - [`dataset`] cuts the recordings into windows (Γ_k and the targets
//!   E_i of [`etna_learning::for_each_training_sample`], the same features
//!   as online), splits them into a training and a validation part and
//!   standardises them;
//! - [`network`] is the LSTM network of §4.2.2 in candle, with
//!   etna-learning's tensor names and shapes;
//! - [`training`] runs AdamW on mini-batches with early stopping;
//! - [`provenance`] records the recordings and hyper-parameters in the
//!   weights file (etna-learning's safetensors format
//!   `etna.lbmpc_residual.v1`, which `dnn_inference` loads);
//! - [`inference`] is candle's forward pass over trained parameters, the
//!   reference of etna-learning's;
//! - [`learning_curve`] draws the training and validation loss per epoch;
//! - [`synthetic_drive`] writes recordings of a simulated error process with
//!   a known slope-dependent bias, for the tests and the training benchmark.

pub mod dataset;
pub mod inference;
pub mod learning_curve;
pub mod network;
pub mod provenance;
pub mod recording;
pub mod standardization;
pub mod synthetic_drive;
pub mod training;

pub use dataset::{Dataset, DatasetError, SplitOptions};
pub use network::ResidualNetwork;
pub use provenance::{read_trained_weights, write_trained_weights, TrainingProvenance};
pub use recording::{read_lbmpc_records, LbmpcRecord, RecordingError, LBMPC_TOPIC};
pub use training::{train, EpochLosses, TrainOptions, TrainOutcome};
