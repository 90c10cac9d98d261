//! Fallback when the QP solver fails: the weighted pseudo-inverse solution
//! clipped to the force limits (§3.1.1). Never returns a non-finite force.

use super::cost::QuadraticCost;
use nalgebra::Vector4;

/// Unconstrained minimiser f = −P⁻¹ q of the condensed cost, clipped to
/// `[lower, upper]`.
///
/// For the simplified form this is the weighted (damped) pseudo-inverse
/// solution f = (Q_f + Bᵀ Q_e B)⁻¹ Bᵀ Q_e τ = Q_f⁻¹ Bᵀ (B Q_f⁻¹ Bᵀ + Q_e⁻¹)⁻¹ τ,
/// the exact QP solution whenever no limit is active. P is solved by
/// Cholesky; if it is not positive definite, by its SVD pseudo-inverse
/// (minimum-norm minimiser). Clipping wheel by wheel changes the realised
/// wrench, which is why this is only the fallback. Any non-finite value
/// (which only bad data can produce) becomes zero force.
pub fn clipped_minimiser(cost: &QuadraticCost, lower: &[f64; 4], upper: &[f64; 4]) -> [f64; 4] {
    if !(cost.p.iter().chain(cost.q.iter()).all(|v| v.is_finite())) {
        // Also keeps the SVD below from iterating on NaN.
        return [0.0; 4];
    }
    let rhs = -cost.q;
    let f: Vector4<f64> = match cost.p.cholesky() {
        Some(ch) => ch.solve(&rhs),
        None => match cost.p.pseudo_inverse(1e-12) {
            Ok(p_inv) => p_inv * rhs,
            Err(_) => Vector4::zeros(),
        },
    };
    let mut out = [0.0; 4];
    for i in 0..4 {
        out[i] = if f[i].is_finite() {
            f[i].clamp(lower[i], upper[i])
        } else {
            0.0
        };
    }
    out
}
