//! etna-evaluation: what an experiment run produced, computed from its
//! recording. Both runners (the process graph and the in-process run) hand
//! their MCAP to [`scenario_results::evaluate`], so their `metrics.json` are
//! comparable byte for byte.
//!
//! - [`tracking`]: tracking errors of Eq. (4.34) and their RMSEs;
//! - [`slip`]: body-level slip against Eq. (4.2) / Table 4.1 (the model and
//!   its fit are [`etna_model::slip`]);
//! - [`allocation`]: the torque interface of §3.1.2 (Exp. 3.1, 3.2);
//! - [`odometry_distance`]: WO distance error against distance (Fig. 4.6);
//! - [`lbmpc_prediction`]: R² of the DNN's predictions of the MPC's
//!   prediction errors (Exp. 4.2, Fig. 4.11);
//! - [`metrics_file`]: `metrics.json` and its blocks;
//! - [`scenario_results`]: all of it for one run, plus the tracking plots.
//!
//! No IPC and no process control here; `etna-deploy` starts and supervises
//! the runs and calls this.

pub mod allocation;
pub mod arm_tracking;
pub mod lbmpc_prediction;
pub mod metrics_file;
pub mod odometry_distance;
pub mod scenario_results;
pub mod slip;
pub mod tracking;
pub mod whole_body;
pub mod whole_body_tracking;

pub use scenario_results::{evaluate, ScenarioResults};
pub use tracking::TrackingMetrics;
