//! Full allocation problem, Eq. (3.4)–(3.7): the acting wrench
//! τ∥ = N_A B f_w (3.1) and the passive wrench τ⊥ = (I − N_A) B f_w (3.2)
//! are weighted separately by Q_∥ and Q_⊥.

use super::config::PassiveTarget;
use super::cost::{scale_rows, QuadraticCost};
use etna_model::platform::constraints::ConstraintMatrix;
use etna_model::platform::wrench::WheelForceMatrix;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};

/// Null-space projector N_A (2.23) of the nearest constraint-consistent
/// steering configuration: N_A = n nᵀ with n the right singular vector of
/// A(φ) for its smallest singular value (the eigenvector of AᵀA with the
/// smallest eigenvalue).
///
/// Why not I − A⁺A with a rank tolerance: the measured steering is only
/// consistent within the Remark 1 tolerance (2°), so A(φ_meas) has full
/// rank 3 numerically and the tolerance-based projector would be zero — no
/// acting wrench at all. With 3 − r = 1 feasible direction (r = 2, §2.2.1),
/// the projector onto the least-constrained direction is the projector of
/// the closest rank-2 A (Eckart–Young), and equals I − A⁺A exactly when the
/// steering is consistent.
pub fn acting_projector(a: &ConstraintMatrix) -> Matrix3<f64> {
    let eig = (a.transpose() * a).symmetric_eigen();
    let mut k = 0;
    for i in 1..3 {
        if eig.eigenvalues[i] < eig.eigenvalues[k] {
            k = i;
        }
    }
    let n: Vector3<f64> = eig.eigenvectors.column(k).into();
    n * n.transpose()
}

/// Targets of (3.5)–(3.6): τ∥_des = N_A τ_des, and τ⊥_des = 0 or (I − N_A) τ_des.
pub fn wrench_targets(
    n_a: &Matrix3<f64>,
    tau_des: &Vector3<f64>,
    passive: PassiveTarget,
) -> (Vector3<f64>, Vector3<f64>) {
    let acting = n_a * tau_des;
    let passive = match passive {
        PassiveTarget::Zero => Vector3::zeros(),
        PassiveTarget::Projected => tau_des - acting,
    };
    (acting, passive)
}

/// Weights of the full form: Q_f, Q_∥, Q_⊥ (diagonals).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FullWeights {
    /// diag(Q_f).
    pub q_f: Vector4<f64>,
    /// diag(Q_∥).
    pub q_parallel: Vector3<f64>,
    /// diag(Q_⊥).
    pub q_perp: Vector3<f64>,
}

/// Cost (3.4) with (3.5)–(3.6) substituted. With B∥ = N_A B and
/// B⊥ = (I − N_A) B: P = Q_f + B∥ᵀ Q_∥ B∥ + B⊥ᵀ Q_⊥ B⊥,
/// q = −B∥ᵀ Q_∥ τ∥_des − B⊥ᵀ Q_⊥ τ⊥_des,
/// c = ½ τ∥_desᵀ Q_∥ τ∥_des + ½ τ⊥_desᵀ Q_⊥ τ⊥_des.
pub fn full_cost(
    b: &WheelForceMatrix,
    n_a: &Matrix3<f64>,
    acting_des: &Vector3<f64>,
    passive_des: &Vector3<f64>,
    w: &FullWeights,
) -> QuadraticCost {
    let b_par = n_a * b;
    let b_perp = b - b_par;
    let qb_par = scale_rows(&b_par, &w.q_parallel);
    let qb_perp = scale_rows(&b_perp, &w.q_perp);
    QuadraticCost {
        p: Matrix4::from_diagonal(&w.q_f)
            + b_par.transpose() * qb_par
            + b_perp.transpose() * qb_perp,
        q: -(qb_par.transpose() * acting_des) - qb_perp.transpose() * passive_des,
        c: 0.5 * acting_des.dot(&w.q_parallel.component_mul(acting_des))
            + 0.5 * passive_des.dot(&w.q_perp.component_mul(passive_des)),
    }
}
