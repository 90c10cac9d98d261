//! Whole-body Cartesian impedance control with redundancy resolution by
//! quadratic optimisation, §3.2 (Eq. 3.15–3.31), on the reduced WMM model
//! with a static steering configuration: the platform is one more,
//! torque-controlled joint ν beside the arm joints η.
//!
//! Model + workspace: [`WholeBodyImpedance`] is built once from a
//! [`etna_model::wmm::WmmModel`] and a [`WholeBodyImpedanceConfig`];
//! [`WholeBodyWorkspace`] holds every buffer and the results, and
//! [`WholeBodyImpedance::step`] does not allocate (the QP is solved by the
//! exact Goldfarb–Idnani active-set method on fixed-size arrays). With the
//! `clarabel` feature, [`reference`] solves the same QP by interior points.

pub mod config;
pub mod controller;
pub mod impedance;
pub mod null_space;
pub mod outcome;
pub mod qp;
#[cfg(feature = "clarabel")]
pub mod reference;
pub mod section;

pub use config::{TorqueLimitOverride, WholeBodyImpedanceConfig, N_ARM, N_TASK, N_V};
pub use controller::{
    StaticSteering, WholeBodyDesired, WholeBodyImpedance, WholeBodyInput, WholeBodyState,
    WholeBodyStep, WholeBodyWorkspace,
};
pub use impedance::{double_diagonalization_damping, JointMatrix, TaskJacobian, TaskPseudoInverse};
pub use null_space::{posture_torque, NullSpaceProjection};
pub use outcome::{WholeBodyFault, WholeBodyFaultCounters, WholeBodyOutcome};
pub use qp::{QpCosts, QpTerms, WholeBodyQp};
pub use section::{SetpointOffset, WholeBodySection};
