//! Range and null space of the task, §3.2.1: the dynamically consistent
//! pseudoinverse J^{M+} (3.19), the task inertia Λ = M_c (3.17) and the
//! dynamically consistent null-space projector N (3.31), plus the
//! null-space reference torque of the joint impedance (Exp. 3.3–3.5).

use super::config::{N_ARM, N_TASK, N_V};
use super::impedance::{JointMatrix, TaskJacobian, TaskPseudoInverse};
use etna_model::task::{TaskError, TaskProjections};
use nalgebra::{DMatrix, Matrix6, SVector};

/// Preallocated projections of a 6 × n_v task in v = (ν, η̇).
#[derive(Debug, Clone)]
pub struct NullSpaceProjection {
    projections: TaskProjections,
    j: DMatrix<f64>,
    m: DMatrix<f64>,
    /// J^{M+} = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, Eq. (3.19).
    pub pseudo_inverse: TaskPseudoInverse,
    /// Λ = (J M⁻¹ Jᵀ)⁻¹ = M_c, Eq. (3.17).
    pub task_inertia: Matrix6<f64>,
    /// Dynamically consistent null-space projector, Eq. (3.31):
    /// N = I − Jᵀ (J^{M+})ᵀ, so N Jᵀ = 0 and J M⁻¹ N = 0. (The printed
    /// "Jᵀ (Jᵀ M⁺)⁻¹ J" lost its transposes, see `etna_model::task`.)
    pub projector: JointMatrix,
}

impl Default for NullSpaceProjection {
    fn default() -> Self {
        Self::new()
    }
}

impl NullSpaceProjection {
    pub fn new() -> Self {
        Self {
            projections: TaskProjections::new(N_TASK, N_V),
            j: DMatrix::zeros(N_TASK, N_V),
            m: DMatrix::zeros(N_V, N_V),
            pseudo_inverse: TaskPseudoInverse::zeros(),
            task_inertia: Matrix6::zeros(),
            projector: JointMatrix::zeros(),
        }
    }

    /// J^{M+}, Λ and N for the task Jacobian `j` and the reduced inertia `m`
    /// (W = M in Eq. 3.22–3.23 gives 3.19 and 3.31).
    pub fn compute(&mut self, j: &TaskJacobian, m: &JointMatrix) -> Result<(), TaskError> {
        self.j.copy_from(j);
        self.m.copy_from(m);
        self.projections.compute(&self.j, &self.m)?;
        self.pseudo_inverse
            .copy_from(&self.projections.pseudo_inverse);
        self.task_inertia.copy_from(&self.projections.task_inertia);
        self.projector
            .copy_from(&self.projections.null_space_projector);
        Ok(())
    }
}

/// Null-space reference torque τ_N,des of Eq. (3.30), the joint impedance of
/// Exp. 3.3: zero on ν, −K_N (η − η_des) − D_N η̇ on the arm (angle errors
/// wrapped to (−π, π]: all Jaco2 joints are revolute).
pub fn posture_torque(
    stiffness: &[f64; N_ARM],
    damping: &[f64; N_ARM],
    eta: &[f64],
    eta_dot: &[f64],
    posture: &[f64; N_ARM],
) -> SVector<f64, N_V> {
    let mut t = SVector::<f64, N_V>::zeros();
    for i in 0..N_ARM {
        let e = crate::parameter::wrap_angle(eta[i] - posture[i]);
        t[1 + i] = -stiffness[i] * e - damping[i] * eta_dot[i];
    }
    t
}
