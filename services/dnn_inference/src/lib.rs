//! dnn_inference: the server of `etna/obc/nn`. It answers each request for
//! NN(Γ_k) (Eq. 4.58–4.60) with the allocation-free forward pass of
//! [`etna_learning::Network`], and swaps in new weights while it runs: when
//! the weights file changes (its modification time and size, polled at a low
//! rate) or on an [`etna_contracts::NnReloadCmd`] on `etna/obc/nn_reload`. A
//! loader thread reads and validates the file; the serving thread only swaps
//! the finished network in between two requests. A refused file (wrong
//! names, shapes, dtype, NaN, std ≤ 0) is logged, counted, and the running
//! network stays.
//!
//! The process shell (`main.rs`) adds diagnostics and the lockstep
//! announcement; [`Server`] is the whole service, so that tests run it in
//! process over real iceoryx2.

mod config;
mod reloader;
mod server;

pub use config::DnnInferenceConfig;
pub use server::{DnnCounters, Server, ServerEvent};
