//! Task space of the end effector (§2.2.4) and the projections of §3.2.1.
//!
//! - x(q) = (p, ψ, θ, ϕ): position and yaw-pitch-roll angles
//!   (R = R_z(ψ) R_y(θ) R_x(ϕ)), with the analytical Jacobian
//!   J = ∂x/∂q of Eq. (2.38) obtained from the geometric one.
//! - [`TaskProjections`]: the weighted pseudo-inverse J^{W+} (3.23), its
//!   dynamically consistent form J^{M+} (3.19), the task inertia
//!   Λ = (J M⁻¹ Jᵀ)⁻¹ = (J^{M+})ᵀ M J^{M+} (3.17) and the null-space
//!   projector N = I − Jᵀ (J^{W+})ᵀ (3.22) / (3.31) with W = M. (The
//!   printed (3.22) and (3.31) lost the transpose: "Jᵀ (Jᵀ W⁺)⁻¹ J" is not
//!   dimensionally consistent; the projector of [Kha87] / [Die15] meant
//!   there satisfies N Jᵀ = 0 and, for W = M, J M⁻¹ N = 0, which the tests
//!   check.)
//!
//! All buffers are preallocated in `new`; the Cholesky factorisations run in
//! place, so nothing allocates per call.

use crate::arm::spatial::rpy_from_rotation;
use crate::arm::Pose;
use nalgebra::{Cholesky, DMatrix, Dyn, Matrix3, Vector3, Vector6};

/// Errors of the task-space projections.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskError {
    /// W (or M) is not positive definite.
    WeightNotPositiveDefinite,
    /// J W⁻¹ Jᵀ is singular: the task Jacobian lost rank (kinematic
    /// singularity).
    SingularTask,
    /// Pitch θ = ±π/2: the yaw-pitch-roll rate map is singular.
    EulerSingularity,
}

impl std::fmt::Display for TaskError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            TaskError::WeightNotPositiveDefinite => "weighting matrix is not positive definite",
            TaskError::SingularTask => "task Jacobian is rank deficient (J W⁻¹ Jᵀ singular)",
            TaskError::EulerSingularity => "yaw-pitch-roll angles are singular at pitch = ±90°",
        })
    }
}

impl std::error::Error for TaskError {}

/// Task coordinates x = (p_x, p_y, p_z, ψ, θ, ϕ) of a pose.
pub fn pose_coordinates(pose: &Pose) -> Vector6<f64> {
    let rpy = rpy_from_rotation(&pose.rotation);
    let p = pose.translation;
    Vector6::new(p.x, p.y, p.z, rpy.z, rpy.y, rpy.x)
}

/// E(ψ, θ) with ω = E (ψ̇, θ̇, ϕ̇) for R = R_z(ψ) R_y(θ) R_x(ϕ):
/// columns e_z, R_z e_y, R_z R_y e_x.
pub fn euler_rate_matrix(yaw: f64, pitch: f64) -> Matrix3<f64> {
    let (sy, cy) = yaw.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    Matrix3::new(0.0, -sy, cy * cp, 0.0, cy, sy * cp, 1.0, 0.0, -sp)
}

/// Analytical Jacobian ∂x/∂q (Eq. 2.38) from the geometric Jacobian
/// `geometric` (rows ṗ, ω) at the yaw-pitch-roll angles of `x`:
/// rows 3..6 become E⁻¹ ω. Writes into `out` (6×n).
pub fn analytical_jacobian(
    geometric: &DMatrix<f64>,
    x: &Vector6<f64>,
    out: &mut DMatrix<f64>,
) -> Result<(), TaskError> {
    let (yaw, pitch) = (x[3], x[4]);
    if pitch.cos().abs() < 1e-9 {
        return Err(TaskError::EulerSingularity);
    }
    let e_inv = euler_rate_matrix(yaw, pitch)
        .try_inverse()
        .ok_or(TaskError::EulerSingularity)?;
    out.copy_from(geometric);
    for c in 0..geometric.ncols() {
        let w = Vector3::new(geometric[(3, c)], geometric[(4, c)], geometric[(5, c)]);
        let r = e_inv * w;
        out[(3, c)] = r.x;
        out[(4, c)] = r.y;
        out[(5, c)] = r.z;
    }
    Ok(())
}

/// Preallocated weighted pseudo-inverse, task inertia and null-space
/// projector of an m×n task Jacobian (m ≤ n).
#[derive(Debug, Clone)]
pub struct TaskProjections {
    /// J^{W+} (n×m), Eq. (3.23); J^{M+} (3.19) for W = M.
    pub pseudo_inverse: DMatrix<f64>,
    /// Λ = (J W⁻¹ Jᵀ)⁻¹ (m×m); the task-space inertia M_c of (3.17) for W = M.
    pub task_inertia: DMatrix<f64>,
    /// N = I − Jᵀ (J^{W+})ᵀ (n×n), Eq. (3.22); (3.31) for W = M.
    pub null_space_projector: DMatrix<f64>,
    w_chol: DMatrix<f64>,
    w_inv_jt: DMatrix<f64>,
    lambda_chol: DMatrix<f64>,
    pinv_t: DMatrix<f64>,
}

impl TaskProjections {
    pub fn new(m: usize, n: usize) -> Self {
        assert!(
            m <= n,
            "a task of dimension {m} > n = {n} has no null space"
        );
        Self {
            pseudo_inverse: DMatrix::zeros(n, m),
            task_inertia: DMatrix::zeros(m, m),
            null_space_projector: DMatrix::zeros(n, n),
            w_chol: DMatrix::zeros(n, n),
            w_inv_jt: DMatrix::zeros(n, m),
            lambda_chol: DMatrix::zeros(m, m),
            pinv_t: DMatrix::zeros(m, n),
        }
    }

    /// Computes J^{W+}, Λ and N for the task Jacobian `j` (m×n) and the
    /// s.p.d. weight `w` (n×n): W = M gives the dynamically consistent
    /// versions (3.19), (3.31); W = I the Moore–Penrose ones.
    pub fn compute(&mut self, j: &DMatrix<f64>, w: &DMatrix<f64>) -> Result<(), TaskError> {
        let (m, n) = (j.nrows(), j.ncols());
        assert_eq!(
            (m, n),
            (self.pseudo_inverse.ncols(), self.pseudo_inverse.nrows()),
            "J has the wrong size"
        );
        assert_eq!((w.nrows(), w.ncols()), (n, n), "W must be n×n");
        // X = W⁻¹ Jᵀ.
        self.w_chol.copy_from(w);
        let w_chol = take(&mut self.w_chol);
        let chol_w = Cholesky::new(w_chol);
        let Some(chol_w) = chol_w else {
            self.w_chol = DMatrix::zeros(n, n);
            return Err(TaskError::WeightNotPositiveDefinite);
        };
        self.w_inv_jt.tr_copy_from(j);
        chol_w.solve_mut(&mut self.w_inv_jt);
        self.w_chol = chol_w.unpack();
        // Λ⁻¹ = J W⁻¹ Jᵀ.
        small_gemm(&mut self.lambda_chol, 1.0, j, &self.w_inv_jt, 0.0);
        // Symmetrise against rounding before factorising.
        for r in 0..m {
            for c in 0..r {
                let s = 0.5 * (self.lambda_chol[(r, c)] + self.lambda_chol[(c, r)]);
                self.lambda_chol[(r, c)] = s;
                self.lambda_chol[(c, r)] = s;
            }
        }
        // (`diagonal()` would allocate a vector.)
        let scale = (0..m)
            .map(|k| self.lambda_chol[(k, k)].abs())
            .fold(f64::MIN_POSITIVE, f64::max);
        let lambda = take(&mut self.lambda_chol);
        let Some(chol_l) = Cholesky::new(lambda) else {
            self.lambda_chol = DMatrix::zeros(m, m);
            return Err(TaskError::SingularTask);
        };
        let l = chol_l.l_dirty();
        let min_pivot = (0..m)
            .map(|k| l[(k, k)].abs())
            .fold(f64::INFINITY, f64::min);
        if min_pivot * min_pivot < 1e-12 * scale {
            self.lambda_chol = chol_l.unpack();
            return Err(TaskError::SingularTask);
        }
        // (J^{W+})ᵀ = Λ Xᵀ (Λ symmetric).
        self.pinv_t.tr_copy_from(&self.w_inv_jt);
        chol_l.solve_mut(&mut self.pinv_t);
        self.pseudo_inverse.tr_copy_from(&self.pinv_t);
        self.task_inertia.fill_with_identity();
        chol_l.solve_mut(&mut self.task_inertia);
        self.lambda_chol = chol_l.unpack();
        // N = I − Jᵀ (J^{W+})ᵀ.
        self.null_space_projector.fill_with_identity();
        self.null_space_projector
            .gemm_tr(-1.0, j, &self.pinv_t, 1.0);
        Ok(())
    }
}

/// Moves a matrix out without allocating (leaves a 0×0 matrix behind).
fn take(m: &mut DMatrix<f64>) -> DMatrix<f64> {
    std::mem::replace(m, DMatrix::<f64>::zeros_generic(Dyn(0), Dyn(0)))
}

/// `out = alpha · a · b + beta · out` by plain loops. nalgebra's `gemm` on
/// dynamic matrices hands larger products to matrixmultiply, which allocates
/// packing buffers per call; for the ≤ 12×12 matrices of the WMM model the
/// plain loop is as fast and allocation-free.
pub fn small_gemm(
    out: &mut DMatrix<f64>,
    alpha: f64,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    beta: f64,
) {
    assert_eq!(a.ncols(), b.nrows(), "inner dimensions differ");
    assert_eq!(
        (out.nrows(), out.ncols()),
        (a.nrows(), b.ncols()),
        "output has the wrong size"
    );
    for c in 0..b.ncols() {
        for r in 0..a.nrows() {
            let mut acc = 0.0;
            for k in 0..a.ncols() {
                acc += a[(r, k)] * b[(k, c)];
            }
            out[(r, c)] = alpha * acc + if beta == 0.0 { 0.0 } else { beta * out[(r, c)] };
        }
    }
}
