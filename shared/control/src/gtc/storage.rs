//! Storage functions of the GTC closed loop (3.96)–(3.97), published for
//! diagnostics.

use nalgebra::{DMatrix, DVector};

/// V_GTC and V*_GTC at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Storage {
    /// V_GTC = ½ σᵀ M_m σ + ½ η̃ᵀ K_m η̃, Eq. (3.98).
    pub v_gtc: f64,
    /// V*_GTC = V_GTC + η̃ᵀ H̄_m Ω_m η̃, Eq. (3.105); defined only for a
    /// constant diagonal H_m (`None` otherwise).
    pub v_gtc_star: Option<f64>,
}

/// xᵀ A y for a square A (no allocation).
pub(crate) fn bilinear(x: &DVector<f64>, a: &DMatrix<f64>, y: &DVector<f64>) -> f64 {
    let n = x.len();
    let mut s = 0.0;
    for i in 0..n {
        let mut row = 0.0;
        for j in 0..n {
            row += a[(i, j)] * y[j];
        }
        s += x[i] * row;
    }
    s
}

/// V_GTC, Eq. (3.98), for the mass matrix `m`, stiffness `k`, sliding
/// variable `sigma` and position error `e`.
pub fn v_gtc(m: &DMatrix<f64>, k: &DMatrix<f64>, sigma: &DVector<f64>, e: &DVector<f64>) -> f64 {
    0.5 * bilinear(sigma, m, sigma) + 0.5 * bilinear(e, k, e)
}

/// V*_GTC, Eq. (3.105), with the constant diagonal H̄_m = diag(`h_bar`) and
/// Ω_m = diag(`omega`).
pub fn v_gtc_star(
    m: &DMatrix<f64>,
    k: &DMatrix<f64>,
    h_bar: &DVector<f64>,
    omega: &DVector<f64>,
    sigma: &DVector<f64>,
    e: &DVector<f64>,
) -> f64 {
    let mut extra = 0.0;
    for i in 0..e.len() {
        extra += e[i] * h_bar[i] * omega[i] * e[i];
    }
    v_gtc(m, k, sigma, e) + extra
}
