//! Reduced allocation problem of Remark 4, Eq. (3.11)–(3.14): the wheel
//! forces realise the constraint-consistent input τ^r = Σᵀ B f_w (scalar,
//! since r = 2) for the steering configuration (β, κ) of (2.14).

use super::cost::QuadraticCost;
use etna_model::platform::constraints::velocity_basis;
use etna_model::platform::wrench::WheelForceMatrix;
use nalgebra::{Matrix4, Vector4};

/// Row Σᵀ B of (3.11) as a column vector, Σ = (cos β, sin β, κ)ᵀ (2.14).
pub fn reduced_map(b: &WheelForceMatrix, beta: f64, kappa: f64) -> Vector4<f64> {
    b.transpose() * velocity_basis(beta, kappa)
}

/// Cost (3.12) with (3.13) substituted, g = Bᵀ Σ: P = Q_f^r + Q_e^r g gᵀ,
/// q = −Q_e^r τ^r_des g, c = ½ Q_e^r (τ^r_des)².
pub fn reduced_cost(
    g: &Vector4<f64>,
    tau_r_des: f64,
    q_f: &Vector4<f64>,
    q_e_r: f64,
) -> QuadraticCost {
    QuadraticCost {
        p: Matrix4::from_diagonal(q_f) + g * g.transpose() * q_e_r,
        q: -g * (q_e_r * tau_r_des),
        c: 0.5 * q_e_r * tau_r_des * tau_r_des,
    }
}
