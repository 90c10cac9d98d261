//! A dense convex QP of fixed size,
//! minimise ½ zᵀ H z + gᵀ z subject to l ≤ C z ≤ u,
//! with H symmetric positive definite, `rows ≤ M` rows of C in use and
//! infinite bounds allowed; and its KKT residual, the exactness measure
//! every solver here is held to.

/// The QP ½ zᵀ H z + gᵀ z, l ≤ C z ≤ u (rows `0..rows` of C in use).
#[derive(Debug, Clone, PartialEq)]
pub struct DenseQp<const NV: usize, const M: usize> {
    /// Hessian H, symmetric positive definite.
    pub h: [[f64; NV]; NV],
    /// Linear term g.
    pub g: [f64; NV],
    /// Constraint rows C.
    pub c: [[f64; NV]; M],
    /// Lower bounds l (−∞: none).
    pub lower: [f64; M],
    /// Upper bounds u (+∞: none).
    pub upper: [f64; M],
    /// Rows of C in use.
    pub rows: usize,
}

impl<const NV: usize, const M: usize> Default for DenseQp<NV, M> {
    fn default() -> Self {
        Self {
            h: [[0.0; NV]; NV],
            g: [0.0; NV],
            c: [[0.0; NV]; M],
            lower: [f64::NEG_INFINITY; M],
            upper: [f64::INFINITY; M],
            rows: 0,
        }
    }
}

/// Parts of the KKT conditions at (z, y), each as a max-norm; y_i > 0 is the
/// multiplier of an active upper bound, y_i < 0 of an active lower bound
/// (the sign convention of OSQP), so stationarity reads H z + g + Cᵀ y = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KktResidual {
    /// ‖H z + g + Cᵀ y‖∞.
    pub stationarity: f64,
    /// max_i max(l_i − c_iᵀz, c_iᵀz − u_i, 0).
    pub primal: f64,
    /// Multipliers of the wrong sign for a bound that does not exist
    /// (y_i > 0 with u_i = +∞, y_i < 0 with l_i = −∞).
    pub dual: f64,
    /// max_i max(y_i⁺ |u_i − c_iᵀz|, y_i⁻ |c_iᵀz − l_i|).
    pub complementarity: f64,
}

impl KktResidual {
    /// The largest part.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.primal)
            .max(self.dual)
            .max(self.complementarity)
    }
}

impl<const NV: usize, const M: usize> DenseQp<NV, M> {
    /// c_iᵀ z.
    pub fn row_value(&self, i: usize, z: &[f64; NV]) -> f64 {
        self.c[i].iter().zip(z).map(|(a, b)| a * b).sum()
    }

    /// ½ zᵀ H z + gᵀ z.
    pub fn objective(&self, z: &[f64; NV]) -> f64 {
        let mut v = 0.0;
        for i in 0..NV {
            let hz: f64 = self.h[i].iter().zip(z).map(|(a, b)| a * b).sum();
            v += z[i] * (0.5 * hz + self.g[i]);
        }
        v
    }

    /// KKT residual of the primal–dual pair (z, y), Eq. in [`KktResidual`].
    pub fn kkt_residual(&self, z: &[f64; NV], y: &[f64; M]) -> KktResidual {
        let mut grad = self.g;
        for (i, gi) in grad.iter_mut().enumerate() {
            *gi += self.h[i].iter().zip(z).map(|(a, b)| a * b).sum::<f64>();
        }
        let mut out = KktResidual {
            stationarity: 0.0,
            primal: 0.0,
            dual: 0.0,
            complementarity: 0.0,
        };
        for i in 0..self.rows {
            let yi = y[i];
            for (gj, cj) in grad.iter_mut().zip(&self.c[i]) {
                *gj += cj * yi;
            }
            let v = self.row_value(i, z);
            let (l, u) = (self.lower[i], self.upper[i]);
            out.primal = out.primal.max(l - v).max(v - u);
            if yi > 0.0 {
                if u.is_finite() {
                    out.complementarity = out.complementarity.max(yi * (u - v).abs());
                } else {
                    out.dual = out.dual.max(yi);
                }
            } else if yi < 0.0 {
                if l.is_finite() {
                    out.complementarity = out.complementarity.max(-yi * (v - l).abs());
                } else {
                    out.dual = out.dual.max(-yi);
                }
            }
        }
        out.stationarity = grad.iter().fold(0.0, |m, v| m.max(v.abs()));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residual_of_a_hand_solved_qp_is_zero() {
        // min ½ (z₀² + z₁²) − z₀ − z₁ s.t. z₀ + z₁ ≤ 1: z = (½, ½), y = ½.
        let mut qp = DenseQp::<2, 1> {
            h: [[1.0, 0.0], [0.0, 1.0]],
            g: [-1.0, -1.0],
            rows: 1,
            ..Default::default()
        };
        qp.c[0] = [1.0, 1.0];
        qp.upper[0] = 1.0;
        let r = qp.kkt_residual(&[0.5, 0.5], &[0.5]);
        assert_eq!(r.max(), 0.0);
        assert_eq!(qp.objective(&[0.5, 0.5]), -0.75);
        // Wrong multiplier sign and an infeasible point are seen.
        let r = qp.kkt_residual(&[1.0, 1.0], &[-0.5]);
        assert!(r.primal == 1.0 && r.dual == 0.5 && r.stationarity == 0.5);
    }
}
