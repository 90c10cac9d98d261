//! Terminal cost P of (4.53): the stabilising solution of the discrete
//! algebraic Riccati equation
//! P = A_dᵀ P A_d − A_dᵀ P B_d (R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d + Q,
//! by the structure-preserving doubling algorithm (Chu et al. 2005):
//! quadratic convergence, a handful of 3×3 solves, no heap.

use super::dense::{add_scaled, identity, inf_norm, mat_mul, solve, symmetrise, transpose};

/// Why the DARE has no (numerically found) stabilising solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DareError {
    /// R or I + G H was singular, or an iterate not finite.
    Singular,
    /// No convergence within the iteration limit: typically (A_d, B_d) is
    /// not stabilisable (v_x,des = ω_des = 0 leaves ᵇỹ uncontrolled).
    NotConverged,
}

/// Relative change of P at which the doubling stops.
pub const DARE_TOLERANCE: f64 = 1e-13;

/// Doubling steps allowed; each doubles the horizon of the equivalent
/// Riccati recursion, so 60 cover 2⁶⁰ steps.
pub const DARE_MAX_ITERATIONS: usize = 60;

/// Solves the DARE for (A_d, B_d, Q, R); returns P and the doubling steps.
pub fn solve_dare(
    a: &[[f64; 3]; 3],
    b: &[[f64; 2]; 3],
    q: &[[f64; 3]; 3],
    r: &[[f64; 2]; 2],
) -> Result<([[f64; 3]; 3], usize), DareError> {
    let r_inv_bt = solve(r, &transpose(b)).ok_or(DareError::Singular)?;
    let mut g = symmetrise(&mat_mul(b, &r_inv_bt));
    let mut h = *q;
    let mut ak = *a;
    let eye = identity::<3>();
    for iteration in 1..=DARE_MAX_ITERATIONS {
        let w = add_scaled(&eye, 1.0, &mat_mul(&g, &h));
        // W⁻¹ A and W⁻¹ G.
        let winv_a = solve(&w, &ak).ok_or(DareError::Singular)?;
        let winv_g = solve(&w, &g).ok_or(DareError::Singular)?;
        let at = transpose(&ak);
        let h_next = symmetrise(&add_scaled(&h, 1.0, &mat_mul(&at, &mat_mul(&h, &winv_a))));
        let g_next = symmetrise(&add_scaled(&g, 1.0, &mat_mul(&ak, &mat_mul(&winv_g, &at))));
        let a_next = mat_mul(&ak, &winv_a);
        let change = inf_norm(&add_scaled(&h_next, -1.0, &h));
        let size = inf_norm(&h_next);
        if !size.is_finite() {
            return Err(DareError::Singular);
        }
        h = h_next;
        g = g_next;
        ak = a_next;
        if change <= DARE_TOLERANCE * size {
            return Ok((h, iteration));
        }
    }
    Err(DareError::NotConverged)
}

#[cfg(test)]
mod tests {
    use super::super::discretisation::zero_order_hold;
    use super::super::error_dynamics::{error_system_matrix, NlcGains, ERROR_INPUT_MATRIX};
    use super::*;
    use crate::nlc::NlcConfig;

    fn riccati_rhs(
        a: &[[f64; 3]; 3],
        b: &[[f64; 2]; 3],
        q: &[[f64; 3]; 3],
        r: &[[f64; 2]; 2],
        p: &[[f64; 3]; 3],
    ) -> [[f64; 3]; 3] {
        let at = transpose(a);
        let bt = transpose(b);
        let pa = mat_mul(p, a);
        let btpa = mat_mul(&bt, &pa);
        let s = add_scaled(r, 1.0, &mat_mul(&bt, &mat_mul(p, b)));
        let k = solve(&s, &btpa).unwrap();
        add_scaled(
            &add_scaled(&mat_mul(&at, &pa), -1.0, &mat_mul(&transpose(&btpa), &k)),
            1.0,
            q,
        )
    }

    #[test]
    fn solves_the_riccati_equation_of_the_error_system() {
        let g = NlcGains::of(&NlcConfig::default());
        let q = identity::<3>();
        let r = [[10.0, 0.0], [0.0, 10.0]];
        for (v, w) in [(0.3, 0.0), (0.3, 0.6), (0.1, -1.0), (0.6, 0.2), (0.0, 0.5)] {
            let d =
                zero_order_hold(&error_system_matrix(&g, v, w), &ERROR_INPUT_MATRIX, 0.02).unwrap();
            let (p, iterations) = solve_dare(&d.a, &d.b, &q, &r).unwrap();
            let residual = add_scaled(&p, -1.0, &riccati_rhs(&d.a, &d.b, &q, &r, &p));
            assert!(
                inf_norm(&residual) <= 1e-10 * inf_norm(&p),
                "v {v} ω {w}: {residual:?}"
            );
            assert!(iterations < 30, "{iterations}");
            // Plain value iteration converges to the same P (slowly).
            let mut pv = q;
            for _ in 0..200_000 {
                pv = riccati_rhs(&d.a, &d.b, &q, &r, &pv);
            }
            assert!(inf_norm(&add_scaled(&p, -1.0, &pv)) <= 1e-8 * inf_norm(&p));
            assert_eq!(p, symmetrise(&p));
        }
    }

    #[test]
    fn reports_the_unstabilisable_standstill() {
        let g = NlcGains::of(&NlcConfig::default());
        let d = zero_order_hold(
            &error_system_matrix(&g, 0.0, 0.0),
            &ERROR_INPUT_MATRIX,
            0.02,
        )
        .unwrap();
        let r = [[10.0, 0.0], [0.0, 10.0]];
        assert_eq!(
            solve_dare(&d.a, &d.b, &identity::<3>(), &r),
            Err(DareError::NotConverged)
        );
    }
}
