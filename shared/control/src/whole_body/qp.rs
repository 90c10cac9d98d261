//! The redundancy resolution of §3.2.2 as one dense QP, Eq. (3.24)–(3.30).
//!
//! The equalities (3.25)–(3.26) define F and τ_N from τ: since J has full
//! row rank and (I − N) = Jᵀ (J^{M+})ᵀ, (3.25) gives F = (J^{M+})ᵀ τ, and
//! (3.26) gives τ_N = N τ. Substituting both leaves a QP in τ alone,
//!
//! min ½ τᵀ H τ + hᵀ τ,  l ≤ τ ≤ u,
//! H = Q_u + J^{M+} Q_R (J^{M+})ᵀ + Nᵀ Q_N N (+ ε max diag · I),
//! h = −J^{M+} Q_R F_imp − Nᵀ Q_N N τ_N,des,
//!
//! where τ is the control torque on v = (ν, η̇) without the gravity
//! compensation (3.20): the actuators get g + τ, so the limits (3.27) on
//! the actuator torque become l = τ_min − g, u = τ_max − g (the open bounds
//! of 3.27 taken as closed). The same [`DenseQp`] goes to the exact
//! active-set solver (Goldfarb–Idnani) in the cycle and to clarabel as the
//! reference ([`super::reference`]).

use super::config::{N_TASK, N_V};
use super::impedance::{JointMatrix, TaskPseudoInverse};
use crate::mpc::DenseQp;
use nalgebra::{SVector, Vector6};

/// The whole-body QP: n_v variables, n_v box rows.
pub type WholeBodyQp = DenseQp<N_V, N_V>;

/// The data the QP (3.24)–(3.30) is built from.
#[derive(Debug, Clone, Copy)]
pub struct QpTerms<'a> {
    /// J^{M+}, Eq. (3.19).
    pub pseudo_inverse: &'a TaskPseudoInverse,
    /// N, Eq. (3.31).
    pub projector: &'a JointMatrix,
    /// F_imp, Eq. (3.15).
    pub wrench: &'a Vector6<f64>,
    /// τ_N,des of Eq. (3.30).
    pub null_space_reference: &'a SVector<f64, N_V>,
    /// Diagonal of Q_u (3.28), Q_R (3.29), Q_N (3.30).
    pub q_u: &'a SVector<f64, N_V>,
    pub q_r: &'a [f64; N_TASK],
    pub q_n: &'a [f64; N_V],
    /// Bounds on τ (already shifted by the gravity torque).
    pub lower: &'a [f64; N_V],
    pub upper: &'a [f64; N_V],
    /// Relative Tikhonov term ε.
    pub regularization: f64,
}

/// The cost terms (3.28)–(3.30) at one τ.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpCosts {
    /// J_u, Eq. (3.28).
    pub input: f64,
    /// J_R, Eq. (3.29).
    pub range: f64,
    /// J_N, Eq. (3.30).
    pub null_space: f64,
}

/// Writes the QP of (3.24)–(3.30) into `qp`.
pub fn formulate(t: &QpTerms<'_>, qp: &mut WholeBodyQp) {
    let p = t.pseudo_inverse;
    let n = t.projector;
    // N τ_N,des and Q_N N τ_N,des.
    let n_ref = n * t.null_space_reference;
    let mut h_max: f64 = 0.0;
    for r in 0..N_V {
        for c in 0..=r {
            let mut v = 0.0;
            for k in 0..N_TASK {
                v += p[(r, k)] * t.q_r[k] * p[(c, k)];
            }
            for k in 0..N_V {
                v += n[(k, r)] * t.q_n[k] * n[(k, c)];
            }
            if r == c {
                v += t.q_u[r];
                h_max = h_max.max(v);
            }
            qp.h[r][c] = v;
            qp.h[c][r] = v;
        }
        let mut g = 0.0;
        for k in 0..N_TASK {
            g -= p[(r, k)] * t.q_r[k] * t.wrench[k];
        }
        for k in 0..N_V {
            g -= n[(k, r)] * t.q_n[k] * n_ref[k];
        }
        qp.g[r] = g;
    }
    let eps = t.regularization * h_max.max(f64::MIN_POSITIVE);
    for r in 0..N_V {
        qp.h[r][r] += eps;
        qp.c[r] = [0.0; N_V];
        qp.c[r][r] = 1.0;
        qp.lower[r] = t.lower[r];
        qp.upper[r] = t.upper[r];
    }
    qp.rows = N_V;
}

/// J_u, J_R and J_N of Eq. (3.28)–(3.30) at `tau`, with the achieved
/// wrench F = (J^{M+})ᵀ τ and τ_N = N τ.
pub fn costs(t: &QpTerms<'_>, tau: &SVector<f64, N_V>) -> QpCosts {
    let f = t.pseudo_inverse.transpose() * tau;
    let e_n = t.projector * (t.null_space_reference - tau);
    let mut c = QpCosts::default();
    for k in 0..N_V {
        c.input += 0.5 * t.q_u[k] * tau[k] * tau[k];
        c.null_space += 0.5 * t.q_n[k] * e_n[k] * e_n[k];
    }
    for k in 0..N_TASK {
        let e = t.wrench[k] - f[k];
        c.range += 0.5 * t.q_r[k] * e * e;
    }
    c
}
