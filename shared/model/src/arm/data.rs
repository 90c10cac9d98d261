//! Preallocated workspace of the arm algorithms (Pinocchio's `Data`). Every
//! buffer is sized in [`ArmData::new`]; the algorithms only write into it.

use super::model::ArmModel;
use super::spatial::{Force, Inertia, Motion, Pose};
use nalgebra::{DMatrix, DVector, Matrix6};

/// Workspace and results of the algorithms over one [`ArmModel`].
#[derive(Debug, Clone)]
pub struct ArmData {
    /// Pose of joint frame i in its parent joint frame at the current q.
    pub li_m_i: Vec<Pose>,
    /// Pose of joint frame i in the base frame.
    pub o_m_i: Vec<Pose>,
    /// Pose of every frame in the base frame (after `update_frame_placements`).
    pub o_m_f: Vec<Pose>,
    /// Body twists / accelerations / wrenches in the joint frames (RNEA).
    pub v: Vec<Motion>,
    pub a: Vec<Motion>,
    pub f: Vec<Force>,
    /// Joint torques of the last `rnea`.
    pub tau: DVector<f64>,
    /// C(q, q̇) q̇ + g(q) of the last `nonlinear_effects`.
    pub nonlinear_effects: DVector<f64>,
    /// g(q) of the last `gravity`.
    pub gravity: DVector<f64>,
    /// M(q) of the last `crba` (both triangles filled).
    pub mass_matrix: DMatrix<f64>,
    /// C(q, q̇) of the last `coriolis_matrix`.
    pub coriolis_matrix: DMatrix<f64>,
    /// 6×n frame Jacobian (rows: linear, angular), world-aligned axes,
    /// reference point at the frame origin.
    pub jacobian: DMatrix<f64>,
    /// Its time derivative (after `frame_jacobian_time_variation`).
    pub jacobian_dot: DMatrix<f64>,
    pub(crate) ycrb: Vec<Inertia>,
    pub(crate) o_s: Vec<Motion>,
    pub(crate) o_ds: Vec<Motion>,
    pub(crate) o_v: Vec<Motion>,
    pub(crate) o_ycrb: Vec<Matrix6<f64>>,
    pub(crate) o_bcrb: Vec<Matrix6<f64>>,
}

impl ArmData {
    /// Allocates every buffer for `model`; the algorithms do not allocate.
    pub fn new(model: &ArmModel) -> Self {
        let n = model.nq();
        Self {
            li_m_i: vec![Pose::identity(); n],
            o_m_i: vec![Pose::identity(); n],
            o_m_f: vec![Pose::identity(); model.frames.len()],
            v: vec![Motion::zero(); n],
            a: vec![Motion::zero(); n],
            f: vec![Force::zero(); n],
            tau: DVector::zeros(n),
            nonlinear_effects: DVector::zeros(n),
            gravity: DVector::zeros(n),
            mass_matrix: DMatrix::zeros(n, n),
            coriolis_matrix: DMatrix::zeros(n, n),
            jacobian: DMatrix::zeros(6, n),
            jacobian_dot: DMatrix::zeros(6, n),
            ycrb: vec![Inertia::zero(); n],
            o_s: vec![Motion::zero(); n],
            o_ds: vec![Motion::zero(); n],
            o_v: vec![Motion::zero(); n],
            o_ycrb: vec![Matrix6::zeros(); n],
            o_bcrb: vec![Matrix6::zeros(); n],
        }
    }
}
