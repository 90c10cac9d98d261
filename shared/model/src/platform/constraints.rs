//! Nonholonomic rolling constraints of the platform (§2.2.1): the Pfaffian
//! constraint matrix A(φ) (2.10, 2.12), the constraint-consistent velocity
//! basis Σ(β, κ) (2.13–2.14) with its steering angles (2.16), and the SVD
//! null-space projector N_A = I − A⁺A (2.23, App. A.1.6–A.1.7).

use super::geometry::{PlatformModel, N_WHEELS};
use nalgebra::{Matrix3, SMatrix, Vector3};

/// A(φ) ∈ R^{n_w×3}.
pub type ConstraintMatrix = SMatrix<f64, N_WHEELS, 3>;

/// Default relative rank tolerance: singular values below
/// `RANK_TOLERANCE · σ₁` count as zero.
pub const RANK_TOLERANCE: f64 = 1e-9;

/// Row αᵢ(φᵢ) of the Pfaffian constraint, Eq. (2.10).
pub fn constraint_row(l_x: f64, l_y: f64, phi: f64) -> [f64; 3] {
    let (s, c) = phi.sin_cos();
    [-s, c, l_x * c + l_y * s]
}

/// Nonholonomic constraint matrix A(φ) with A v_plf = 0, Eq. (2.12).
pub fn constraint_matrix(model: &PlatformModel, steering: &[f64; N_WHEELS]) -> ConstraintMatrix {
    let mut a = ConstraintMatrix::zeros();
    for (i, (&[l_x, l_y], &phi)) in model.wheel_positions.iter().zip(steering).enumerate() {
        let row = constraint_row(l_x, l_y, phi);
        for (k, v) in row.into_iter().enumerate() {
            a[(i, k)] = v;
        }
    }
    a
}

/// Σ(φ) of Eq. (2.13) for the (β, κ) parameterisation (2.14):
/// v_plf = (cos β, sin β, κ)ᵀ ν.
pub fn velocity_basis(beta: f64, kappa: f64) -> Vector3<f64> {
    let (s, c) = beta.sin_cos();
    Vector3::new(c, s, kappa)
}

/// ∂Σ/∂(β, κ) · (β̇, κ̇): the rate of Σ for a changing steering
/// configuration (needed for Ṡ in (2.33)).
pub fn velocity_basis_rate(beta: f64, beta_dot: f64, kappa_dot: f64) -> Vector3<f64> {
    let (s, c) = beta.sin_cos();
    Vector3::new(-s * beta_dot, c * beta_dot, kappa_dot)
}

/// Steering angles consistent with (β, κ), Eq. (2.16), for forward motion
/// (ν > 0): φᵢ = atan2(sin β + l_x,i κ, cos β − l_y,i κ). A wheel sitting on
/// the ICR (both terms zero) gets angle 0.
pub fn steering_from_icr(model: &PlatformModel, beta: f64, kappa: f64) -> [f64; N_WHEELS] {
    let (s, c) = beta.sin_cos();
    let mut phi = [0.0; N_WHEELS];
    for (p, &[l_x, l_y]) in phi.iter_mut().zip(&model.wheel_positions) {
        let (y, x) = (s + l_x * kappa, c - l_y * kappa);
        *p = if y.hypot(x) > 1e-12 { y.atan2(x) } else { 0.0 };
    }
    phi
}

/// Result of [`null_space_projector`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NullSpace {
    /// N_A = I − A⁺A = V₂V₂ᵀ: orthogonal projector onto 𝒩(A), Eq. (2.23),
    /// (A.22).
    pub projector: Matrix3<f64>,
    /// A⁺ by SVD, Eq. (A.31)–(A.32).
    pub pseudo_inverse: SMatrix<f64, 3, N_WHEELS>,
    /// Numerical rank of A (singular values > tolerance · σ₁).
    pub rank: usize,
    /// Singular values, descending.
    pub singular_values: Vector3<f64>,
}

/// Moore–Penrose pseudo-inverse and null-space projector of A by SVD
/// (App. A.1.6–A.1.7). `rel_tol` is the relative rank tolerance (use
/// [`RANK_TOLERANCE`]): without it, a consistent steering configuration
/// (rank 2) would numerically look like rank 3 and N_A would vanish.
pub fn null_space_projector(a: &ConstraintMatrix, rel_tol: f64) -> NullSpace {
    let svd = a.svd(true, true);
    let (u, v_t) = (svd.u.expect("u requested"), svd.v_t.expect("vᵀ requested"));
    let sigma = svd.singular_values;
    let sigma_max = sigma.max();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| sigma[j].total_cmp(&sigma[i]));
    let mut pinv = SMatrix::<f64, 3, N_WHEELS>::zeros();
    let mut range = Matrix3::zeros();
    let mut rank = 0;
    for k in 0..3 {
        if sigma[k] > rel_tol * sigma_max && sigma[k] > 0.0 {
            rank += 1;
            let vk = v_t.row(k).transpose();
            pinv += vk * u.column(k).transpose() / sigma[k];
            range += vk * vk.transpose();
        }
    }
    NullSpace {
        projector: Matrix3::identity() - range,
        pseudo_inverse: pinv,
        rank,
        singular_values: Vector3::new(sigma[order[0]], sigma[order[1]], sigma[order[2]]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lru() -> PlatformModel {
        PlatformModel::lru()
    }

    #[test]
    fn consistent_steering_makes_sigma_a_null_vector() {
        let m = lru();
        for &(beta, kappa) in &[(0.0, 0.0), (0.4, 0.8), (-1.2, -2.5), (2.0, 0.3), (0.1, 5.0)] {
            let phi = steering_from_icr(&m, beta, kappa);
            let a = constraint_matrix(&m, &phi);
            let sigma = velocity_basis(beta, kappa);
            assert!((a * sigma).amax() < 1e-12, "A Σ ≠ 0 at β={beta}, κ={kappa}");
            let ns = null_space_projector(&a, RANK_TOLERANCE);
            assert_eq!(ns.rank, 2, "consistent steering has rank r = 2");
            // N_A projects onto span{Σ}: N_A Σ = Σ and N_A = ΣΣᵀ/|Σ|².
            assert!((ns.projector * sigma - sigma).amax() < 1e-12);
            let expected = sigma * sigma.transpose() / sigma.norm_squared();
            assert!((ns.projector - expected).amax() < 1e-12);
        }
    }

    #[test]
    fn null_space_projector_properties() {
        let m = lru();
        // Inconsistent steering (rank 3) and consistent steering (rank 2).
        for phi in [
            [0.3, -0.2, 1.0, 0.5],
            steering_from_icr(&m, 0.7, 1.1),
            [0.5; 4],
        ] {
            let a = constraint_matrix(&m, &phi);
            let ns = null_space_projector(&a, RANK_TOLERANCE);
            let n = ns.projector;
            assert!((a * n).amax() < 1e-12, "A N_A = 0");
            assert!((n * n - n).amax() < 1e-12, "N_A² = N_A");
            assert!((n - n.transpose()).amax() < 1e-15, "N_A symmetric");
            // Moore–Penrose conditions (A.25)–(A.28).
            let p = ns.pseudo_inverse;
            assert!((a * p * a - a).amax() < 1e-12);
            assert!((p * a * p - p).amax() < 1e-12);
            assert!(((a * p).transpose() - a * p).amax() < 1e-12);
            assert!((n - (Matrix3::identity() - p * a)).amax() < 1e-12, "(2.23)");
            assert_eq!(3 - ns.rank, (n.trace().round()) as usize, "(A.11)");
        }
        let rank3 = null_space_projector(
            &constraint_matrix(&m, &[0.3, -0.2, 1.0, 0.5]),
            RANK_TOLERANCE,
        );
        assert_eq!(rank3.rank, 3);
        assert!(
            rank3.projector.amax() < 1e-12,
            "no motion possible at rank 3"
        );
    }

    #[test]
    fn straight_driving_rows_match_eq_2_10() {
        let m = lru();
        let a = constraint_matrix(&m, &[0.0; 4]);
        for (i, &[l_x, _]) in m.wheel_positions.iter().enumerate() {
            assert_eq!([a[(i, 0)], a[(i, 1)], a[(i, 2)]], [0.0, 1.0, l_x]);
        }
    }
}
