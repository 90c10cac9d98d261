//! Passivity-based tracking control of the arm, §3.4: the generalized
//! robot tracking controller (GTC, Eq. 3.95) with its corner cases PD+
//! (3.86) and Slotine–Li (3.89), the storage functions V_GTC (3.98) and
//! V*_GTC (3.105), the task-space variant (Remark 14), and the momentum-based external-torque observer of
//! Exp. 3.11.
//!
//! Model + workspace, as the arm dynamics: [`Gtc`] is built once from an
//! [`etna_model::arm::ArmModel`] and a [`GtcConfig`]; [`GtcWorkspace`] holds
//! every buffer, and [`Gtc::step`] does not allocate.

pub mod config;
pub mod controller;
pub mod observer;
pub mod outcome;
pub mod storage;
pub mod task_space;

pub use config::{DampingGain, GtcConfig, Law, StiffnessGain};
pub use controller::{ArmState, Gtc, GtcDesired, GtcStep, GtcWorkspace};
pub use observer::{MomentumObserver, ObserverWorkspace, EXP_3_11_OBSERVER_GAIN};
pub use outcome::{GtcFault, GtcFaultCounters, GtcOutcome};
pub use storage::Storage;
pub use task_space::{
    TaskDesired, TaskSpaceGtc, TaskSpaceGtcConfig, TaskSpaceStep, TaskSpaceWorkspace,
};
