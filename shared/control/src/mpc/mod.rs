//! Linear MPC on the closed-loop error dynamics of the NLC, §4.2.1,
//! Eq. (4.45)–(4.57): error model, exact ZOH discretisation, DARE terminal
//! cost, condensed QP and its exact dual active-set solver. The NN term of
//! (4.54) enters as additive offsets on the predicted states.

// Small dense matrix code: explicit indices read like the equations.
#![allow(clippy::needless_range_loop)]

pub mod condensed_qp;
pub mod config;
pub mod controller;
pub mod dare;
pub mod dense;
pub mod dense_qp;
pub mod discretisation;
pub mod error_dynamics;
pub mod goldfarb_idnani;
pub mod matrix_exponential;

pub use condensed_qp::{MpcQp, Prediction, HORIZON, MAX_ROWS, N_VARIABLES};
pub use config::{MpcConfig, TerminalCost};
pub use controller::{
    predict_without_mpc, prepare, solve, MpcModel, MpcSolution, MpcStatus, MpcWorkspace,
};
pub use dense_qp::{DenseQp, KktResidual};
pub use goldfarb_idnani::{GoldfarbIdnani, QpOutcome, QpSettings, QpStatus};
