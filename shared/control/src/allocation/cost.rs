//! The quadratic cost J(f_w) = ½ f_wᵀ P f_w + qᵀ f_w + c that each allocation
//! form condenses to once its error variable is substituted.

use nalgebra::{Matrix4, Vector4};

/// J(f_w) = ½ f_wᵀ P f_w + qᵀ f_w + c; P symmetric positive (semi)definite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadraticCost {
    /// Hessian P.
    pub p: Matrix4<f64>,
    /// Linear term q.
    pub q: Vector4<f64>,
    /// Constant c, so that J equals the thesis' cost (3.4), (3.8) or (3.12).
    pub c: f64,
}

impl QuadraticCost {
    /// J(f_w).
    pub fn value(&self, f: &Vector4<f64>) -> f64 {
        0.5 * f.dot(&(self.p * f)) + self.q.dot(f) + self.c
    }

    /// ∇J(f_w) = P f_w + q.
    pub fn gradient(&self, f: &Vector4<f64>) -> Vector4<f64> {
        self.p * f + self.q
    }
}

/// diag(w) M: weights the rows of a 3×4 matrix without forming diag(w).
pub(crate) fn scale_rows(
    m: &nalgebra::SMatrix<f64, 3, 4>,
    w: &nalgebra::Vector3<f64>,
) -> nalgebra::SMatrix<f64, 3, 4> {
    let mut out = *m;
    for (r, &wr) in w.iter().enumerate() {
        for c in 0..4 {
            out[(r, c)] *= wr;
        }
    }
    out
}
