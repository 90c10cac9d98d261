//! Simplified allocation problem of Remark 3, Eq. (3.8)–(3.10): one weight
//! Q_e on the total wrench error e = B f_w − τ_plf,des.

use super::cost::{scale_rows, QuadraticCost};
use etna_model::platform::wrench::WheelForceMatrix;
use nalgebra::{Matrix4, Vector3, Vector4};

/// Cost (3.8) with (3.9) substituted: P = Q_f + Bᵀ Q_e B,
/// q = −Bᵀ Q_e τ_des, c = ½ τ_desᵀ Q_e τ_des (Q_f = diag(`q_f`),
/// Q_e = diag(`q_e`)).
pub fn simplified_cost(
    b: &WheelForceMatrix,
    tau_des: &Vector3<f64>,
    q_f: &Vector4<f64>,
    q_e: &Vector3<f64>,
) -> QuadraticCost {
    let qe_b = scale_rows(b, q_e);
    QuadraticCost {
        p: Matrix4::from_diagonal(q_f) + b.transpose() * qe_b,
        q: -(qe_b.transpose() * tau_des),
        c: 0.5 * tau_des.dot(&q_e.component_mul(tau_des)),
    }
}
