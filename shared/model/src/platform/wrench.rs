//! Mapping from wheel forces to the platform body wrench, B(φ) of
//! Eq. (2.18)–(2.19), and its split into the acting part (in the null space
//! of the rolling constraints) and the passive part that only creates
//! internal tension, Eq. (2.20)–(2.22).

use super::constraints::{constraint_matrix, null_space_projector};
use super::geometry::{PlatformModel, N_WHEELS};
use nalgebra::{SMatrix, Vector3};

/// B(φ) ∈ R^{3×n_w}.
pub type WheelForceMatrix = SMatrix<f64, 3, N_WHEELS>;

/// B(φ) with columns (cos φᵢ, sin φᵢ, Δᵢ), Δᵢ = −l_y,i cos φᵢ + l_x,i sin φᵢ,
/// so that ᵇτ_plf = (F_x, F_y, M_z) = B f_w, Eq. (2.18)–(2.19).
pub fn wheel_force_matrix(model: &PlatformModel, steering: &[f64; N_WHEELS]) -> WheelForceMatrix {
    let mut b = WheelForceMatrix::zeros();
    for (i, (&[l_x, l_y], &phi)) in model.wheel_positions.iter().zip(steering).enumerate() {
        let (s, c) = phi.sin_cos();
        b[(0, i)] = c;
        b[(1, i)] = s;
        b[(2, i)] = -l_y * c + l_x * s;
    }
    b
}

/// Body wrench split τ_plf = τ∥ + τ⊥, Eq. (2.20).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WrenchSplit {
    /// τ_plf = B f_w.
    pub total: Vector3<f64>,
    /// τ∥ = N_A B f_w, the part that moves the platform, Eq. (2.21).
    pub acting: Vector3<f64>,
    /// τ⊥ = (I − N_A) B f_w, internal tension, Eq. (2.22).
    pub passive: Vector3<f64>,
}

/// Splits the wrench of the wheel forces `f_w` at steering `steering`
/// (`rel_tol`: rank tolerance of the SVD, see
/// [`super::constraints::RANK_TOLERANCE`]).
pub fn split_wrench(
    model: &PlatformModel,
    steering: &[f64; N_WHEELS],
    f_w: &[f64; N_WHEELS],
    rel_tol: f64,
) -> WrenchSplit {
    let a = constraint_matrix(model, steering);
    let n = null_space_projector(&a, rel_tol).projector;
    let total =
        wheel_force_matrix(model, steering) * SMatrix::<f64, N_WHEELS, 1>::from_column_slice(f_w);
    let acting = n * total;
    WrenchSplit {
        total,
        acting,
        passive: total - acting,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::platform::constraints::{steering_from_icr, velocity_basis, RANK_TOLERANCE};

    #[test]
    fn torque_row_is_the_moment_of_the_wheel_forces() {
        let m = PlatformModel::lru();
        let phi = [0.3, -0.4, 1.2, 2.0];
        let f = [1.0, -2.0, 0.5, 3.0];
        let tau = wheel_force_matrix(&m, &phi) * SMatrix::<f64, 4, 1>::from_column_slice(&f);
        let (mut fx, mut fy, mut mz) = (0.0, 0.0, 0.0);
        for i in 0..4 {
            let (fxi, fyi) = (f[i] * phi[i].cos(), f[i] * phi[i].sin());
            let [l_x, l_y] = m.wheel_positions[i];
            fx += fxi;
            fy += fyi;
            mz += l_x * fyi - l_y * fxi; // planar cross product r × F
        }
        assert!((tau - Vector3::new(fx, fy, mz)).amax() < 1e-12);
    }

    #[test]
    fn power_identities_of_eq_2_24() {
        let m = PlatformModel::lru();
        for &(beta, kappa, nu) in &[(0.0, 0.0, 1.0), (0.5, 1.2, -0.7), (-1.0, -0.4, 0.3)] {
            let phi = steering_from_icr(&m, beta, kappa);
            // Any feasible body velocity v_plf = Σ ν, Eq. (2.13).
            let v = velocity_basis(beta, kappa) * nu;
            for f in [
                [10.0, -3.0, 4.0, 1.0],
                [1.0, 1.0, 1.0, 1.0],
                [-5.0, 2.0, 0.0, 7.0],
            ] {
                let w = split_wrench(&m, &phi, &f, RANK_TOLERANCE);
                assert!((v.dot(&w.acting) - v.dot(&w.total)).abs() < 1e-12);
                assert!(v.dot(&w.passive).abs() < 1e-12);
                assert!((w.acting + w.passive - w.total).amax() < 1e-15);
                assert!(w.acting.dot(&w.passive).abs() < 1e-10, "orthogonal split");
            }
        }
    }
}
