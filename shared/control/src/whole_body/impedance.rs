//! The Cartesian impedance law of §3.2.1: the impedance wrench (3.15) with
//! the double-diagonalisation damping (3.16) and the feed-forward terms
//! (3.17)–(3.18) built from the dynamically consistent pseudoinverse (3.19).
//! Everything works on fixed-size matrices: nothing allocates.

use super::config::{N_TASK, N_V};
use etna_model::task::euler_rate_matrix;
use nalgebra::{Cholesky, Matrix3, Matrix6, SMatrix, SymmetricEigen, Vector3, Vector6};

/// 6 × n_v task Jacobian in v = (ν, η̇).
pub type TaskJacobian = SMatrix<f64, N_TASK, N_V>;
/// n_v × 6, e.g. J^{M+}.
pub type TaskPseudoInverse = SMatrix<f64, N_V, N_TASK>;
/// n_v × n_v.
pub type JointMatrix = SMatrix<f64, N_V, N_V>;

/// Cartesian error x̃ = x − x_des of Eq. (3.15) for x = (p, ψ, θ, ϕ); the
/// angle differences are wrapped to (−π, π] so that a desired yaw of π and a
/// measured one of −π are no error.
pub fn pose_error(x: &Vector6<f64>, x_des: &Vector6<f64>) -> Vector6<f64> {
    let mut e = x - x_des;
    for k in 3..6 {
        e[k] = crate::parameter::wrap_angle(e[k]);
    }
    e
}

/// One fixed-size function per task dimension: nalgebra's eigen
/// decomposition cannot be written generically over a const size without
/// naming its type-level dimension arithmetic.
macro_rules! double_diagonalization {
    ($(#[$doc:meta])* $name:ident, $k:literal) => {
        $(#[$doc])*
        pub fn $name(
            task_inertia: &SMatrix<f64, $k, $k>,
            stiffness: &SMatrix<f64, $k, $k>,
            damping_ratio: &[f64; $k],
        ) -> Option<SMatrix<f64, $k, $k>> {
            let chol = Cholesky::new(*task_inertia)?;
            let l = chol.l();
            let l_inv = l.try_inverse()?;
            let mut a = l_inv * stiffness * l_inv.transpose();
            a = 0.5 * (a + a.transpose());
            let eig = SymmetricEigen::new(a);
            let mut d = SMatrix::<f64, $k, $k>::zeros();
            let q = l * eig.eigenvectors;
            for j in 0..$k {
                let k0 = eig.eigenvalues[j];
                if k0.is_nan() || k0 < -1e-12 * eig.eigenvalues.amax() {
                    return None;
                }
                let u = eig.eigenvectors.column(j);
                let dir = u.iamax();
                let c = 2.0 * damping_ratio[dir] * k0.max(0.0).sqrt();
                let qj = q.column(j);
                d += c * qj * qj.transpose();
            }
            Some(d)
        }
    };
}

double_diagonalization!(
    /// Damping matrix of the double diagonalisation [Alb+03], Eq. (3.16):
    /// with Λ = L Lᵀ (Cholesky) and L⁻¹ K Lᵀ⁻¹ = U K₀ Uᵀ (symmetric
    /// eigen-decomposition), Q = L U gives Λ = Q Qᵀ, K = Q K₀ Qᵀ and
    /// D = Q diag(2 ζ_j √k₀_j) Qᵀ, so every decoupled mode j of
    /// Λ ẍ̃ + D ẋ̃ + K x̃ = 0 has the damping ratio ζ_j. The ratio of mode j
    /// is that of the Cartesian direction its normalised eigenvector U e_j
    /// points along most (for uncoupled Λ and K: exactly the direction).
    /// `None` if Λ is not positive definite or K not symmetric positive
    /// semi-definite.
    double_diagonalization_damping,
    6
);
double_diagonalization!(
    /// [`double_diagonalization_damping`] for the locked-steering extended
    /// task (x, η_6) of §3.3.3 on the seven v.
    double_diagonalization_damping_7,
    7
);
double_diagonalization!(
    /// [`double_diagonalization_damping`] for the tracking extended task
    /// (x, η_4..6) of §3.3.2 on the nine q.
    double_diagonalization_damping_9,
    9
);

/// ∂E/∂ψ ψ̇ + ∂E/∂θ θ̇ for the yaw-pitch-roll rate map E of
/// [`euler_rate_matrix`].
fn euler_rate_matrix_rate(yaw: f64, pitch: f64, yaw_dot: f64, pitch_dot: f64) -> Matrix3<f64> {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let d_yaw = Matrix3::new(0.0, -cy, -sy * cp, 0.0, -sy, cy * cp, 0.0, 0.0, 0.0);
    let d_pitch = Matrix3::new(0.0, 0.0, -cy * sp, 0.0, 0.0, -sy * sp, 0.0, 0.0, -cp);
    d_yaw * yaw_dot + d_pitch * pitch_dot
}

/// Time derivative of the analytical Jacobian (2.38) in place: on entry
/// `jacobian_dot` holds the geometric J̇_g (rows ṗ, ω) and `jacobian` the
/// analytical J_a (rows 3..6 = E⁻¹ J_ω) at x with rate ẋ; on exit
/// `jacobian_dot` is J̇_a, whose angular rows are
/// d(E⁻¹ J_ω)/dt = E⁻¹ (J̇_ω − Ė J_a,ω). `false` at the Euler singularity.
pub fn analytical_jacobian_rate<const C: usize>(
    jacobian: &SMatrix<f64, N_TASK, C>,
    jacobian_dot: &mut SMatrix<f64, N_TASK, C>,
    x: &Vector6<f64>,
    x_dot: &Vector6<f64>,
) -> bool {
    let Some(e_inv) = euler_rate_matrix(x[3], x[4]).try_inverse() else {
        return false;
    };
    let e_dot = euler_rate_matrix_rate(x[3], x[4], x_dot[3], x_dot[4]);
    for c in 0..C {
        let w_dot = Vector3::new(
            jacobian_dot[(3, c)],
            jacobian_dot[(4, c)],
            jacobian_dot[(5, c)],
        );
        let ja = Vector3::new(jacobian[(3, c)], jacobian[(4, c)], jacobian[(5, c)]);
        let r = e_inv * (w_dot - e_dot * ja);
        jacobian_dot[(3, c)] = r.x;
        jacobian_dot[(4, c)] = r.y;
        jacobian_dot[(5, c)] = r.z;
    }
    true
}

/// Task-space Coriolis/centrifugal matrix, Eq. (3.18), as
/// C_c = (J^{M+})ᵀ C J^{M+} − Λ J̇ J^{M+}. (The printed second term
/// "(J^{M+})ᵀ M J̇" is not 6 × 6; the form here follows from
/// Λ ẍ = Λ (J v̇ + J̇ v) with v = J^{M+} ẋ [Kha87], and Λ = (J^{M+})ᵀ M J^{M+}
/// is M_c of Eq. (3.17).)
pub fn task_coriolis(
    pinv: &TaskPseudoInverse,
    coriolis: &JointMatrix,
    task_inertia: &Matrix6<f64>,
    jacobian_dot: &TaskJacobian,
) -> Matrix6<f64> {
    pinv.transpose() * coriolis * pinv - task_inertia * (jacobian_dot * pinv)
}

/// The impedance wrench of Eq. (3.15),
/// F_imp = −K_x x̃ − D (ẋ − ẋ_des) [+ M_c ẍ_des + C_c ẋ_des].
/// The thesis damps ẋ; with ẋ_des = 0 (regulation, Exp. 3.3–3.5) the two
/// agree, and damping the velocity error keeps the damper from braking a
/// tracked trajectory when the feed-forward is on.
pub fn impedance_wrench(
    stiffness: &Matrix6<f64>,
    damping: &Matrix6<f64>,
    error: &Vector6<f64>,
    velocity_error: &Vector6<f64>,
) -> Vector6<f64> {
    -(stiffness * error) - damping * velocity_error
}
