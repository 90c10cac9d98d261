//! Exact zero-order-hold discretisation, Eq. (4.50)–(4.52):
//! A_d = e^{AΔt} and B_d = ∫₀^Δt e^{Aτ} dτ B, both read off the exponential
//! of the augmented matrix [[A, B], [0, 0]] Δt (Van Loan), which also holds
//! for a singular A (v_x,des = 0), where −A⁻¹(I − Φ)B of (4.52) does not exist.

use super::matrix_exponential::expm;

/// A discretised error system (A_d, B_d) of one horizon step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteErrorSystem {
    /// A_d = Φ(Δt), Eq. (4.51).
    pub a: [[f64; 3]; 3],
    /// B_d, Eq. (4.52).
    pub b: [[f64; 2]; 3],
}

/// ZOH discretisation of ẋ = A x + B u over Δt, Eq. (4.51)–(4.52).
/// `None` for non-finite input.
pub fn zero_order_hold(
    a: &[[f64; 3]; 3],
    b: &[[f64; 2]; 3],
    dt: f64,
) -> Option<DiscreteErrorSystem> {
    let mut m = [[0.0; 5]; 5];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = a[i][j] * dt;
        }
        for j in 0..2 {
            m[i][3 + j] = b[i][j] * dt;
        }
    }
    let e = expm(&m)?;
    let mut out = DiscreteErrorSystem {
        a: [[0.0; 3]; 3],
        b: [[0.0; 2]; 3],
    };
    for i in 0..3 {
        out.a[i].copy_from_slice(&e[i][..3]);
        out.b[i].copy_from_slice(&e[i][3..]);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::super::dense::{add_scaled, identity, mat_mul, solve};
    use super::super::error_dynamics::{error_system_matrix, NlcGains, ERROR_INPUT_MATRIX};
    use super::*;
    use crate::nlc::NlcConfig;

    #[test]
    fn invertible_a_gives_the_closed_form_of_4_52() {
        let g = NlcGains::of(&NlcConfig::default());
        let a = error_system_matrix(&g, 0.3, 0.25);
        let dt = 0.02;
        let d = zero_order_hold(&a, &ERROR_INPUT_MATRIX, dt).unwrap();
        // B_d = −A⁻¹ (I − Φ) B.
        let i_minus_phi = add_scaled(&identity::<3>(), -1.0, &d.a);
        let rhs = mat_mul(&i_minus_phi, &ERROR_INPUT_MATRIX);
        let x = solve(&a, &rhs).unwrap();
        for i in 0..3 {
            for j in 0..2 {
                assert!((d.b[i][j] + x[i][j]).abs() < 1e-13, "{:?} vs {x:?}", d.b);
            }
        }
    }

    #[test]
    fn singular_a_at_standstill_is_handled() {
        // v_x,des = ω_des = 0: A = diag(−k_x, 0, −k_θ), singular.
        let g = NlcGains::of(&NlcConfig::default());
        let a = error_system_matrix(&g, 0.0, 0.0);
        let dt = 0.02;
        let d = zero_order_hold(&a, &ERROR_INPUT_MATRIX, dt).unwrap();
        let kx = g.k_x;
        let kt = g.k_theta;
        assert!((d.a[0][0] - (-kx * dt).exp()).abs() < 1e-15);
        assert!((d.a[1][1] - 1.0).abs() < 1e-15);
        assert!((d.a[2][2] - (-kt * dt).exp()).abs() < 1e-15);
        assert!((d.b[0][0] - (1.0 - (-kx * dt).exp()) / kx).abs() < 1e-15);
        assert!((d.b[2][1] - (1.0 - (-kt * dt).exp()) / kt).abs() < 1e-15);
        assert_eq!(d.b[1], [0.0, 0.0]);
    }

    #[test]
    fn b_d_is_the_integral_of_the_transition_matrix() {
        let g = NlcGains::of(&NlcConfig::default());
        let a = error_system_matrix(&g, 0.3, -0.8);
        let dt = 0.1;
        let d = zero_order_hold(&a, &ERROR_INPUT_MATRIX, dt).unwrap();
        // Composite Simpson over e^{Aτ} with each e^{Aτ} from the Padé
        // exponential of the 3×3 matrix alone.
        let n = 200;
        let mut integral = [[0.0; 3]; 3];
        for k in 0..=n {
            let tau = dt * k as f64 / n as f64;
            let w = if k == 0 || k == n {
                1.0
            } else if k % 2 == 1 {
                4.0
            } else {
                2.0
            };
            let at: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| a[i][j] * tau));
            let phi = expm(&at).unwrap();
            integral = add_scaled(&integral, w * dt / (3.0 * n as f64), &phi);
        }
        let b = mat_mul(&integral, &ERROR_INPUT_MATRIX);
        for i in 0..3 {
            for j in 0..2 {
                assert!((d.b[i][j] - b[i][j]).abs() < 1e-12);
            }
        }
    }
}
