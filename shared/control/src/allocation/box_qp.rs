//! The box-constrained QP that every allocation form reduces to,
//! min ½ f_wᵀ P f_w + qᵀ f_w s.t. f_w,min ≤ f_w ≤ f_w,max, on clarabel.
//!
//! Substituting the error definitions (3.5)–(3.6), (3.9) or (3.13) into
//! the costs (3.4), (3.8) or (3.12) leaves a QP in f_w alone with the same
//! sparsity for all three forms: a dense 4×4 P and the bounds (3.7), (3.10),
//! (3.14). The solver is therefore built once (presolve off, so that its
//! data may be updated) and each cycle only P and q are overwritten.

use super::config::SolverSettings;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT::NonnegativeConeT,
};
use nalgebra::{Matrix4, Vector4};

/// Entries of the upper triangle of a 4×4 matrix in CSC order.
const P_NNZ: usize = 10;

/// Outcome of [`BoxQp::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxQpSolution {
    /// Minimiser f_w, N (undefined unless `status` is solved).
    pub force: [f64; 4],
    /// Solver status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
}

impl BoxQpSolution {
    /// Solved to full or reduced accuracy, with a finite result.
    pub fn usable(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ) && self.force.iter().all(|f| f.is_finite())
    }
}

/// Clarabel solver for the box QP, with its preallocated update buffers.
///
/// The problem is solved in normalised variables x = f_w / s (s: the largest
/// bound magnitude) with the cost divided by max(diag P) · s², so that the
/// solver's absolute tolerances mean the same for force and power weighting
/// and for Q_e from 0.1 to 1000 (Exp. 3.2). Clarabel's own equilibration is
/// off: it would be computed once from the first data and then reapplied to
/// data of a very different scale.
pub struct BoxQp {
    solver: DefaultSolver<f64>,
    lower: [f64; 4],
    upper: [f64; 4],
    scale: f64,
    p_values: Vec<f64>,
    q_values: Vec<f64>,
}

impl std::fmt::Debug for BoxQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BoxQp")
            .field("lower", &self.lower)
            .field("upper", &self.upper)
            .finish_non_exhaustive()
    }
}

fn upper_triangle_pattern() -> (Vec<usize>, Vec<usize>) {
    let mut colptr = vec![0];
    let mut rowval = Vec::with_capacity(P_NNZ);
    for col in 0..4 {
        rowval.extend(0..=col);
        colptr.push(rowval.len());
    }
    (colptr, rowval)
}

impl BoxQp {
    /// Builds the solver for the bounds `lower < upper` (N).
    pub fn new(
        lower: [f64; 4],
        upper: [f64; 4],
        settings: &SolverSettings,
    ) -> Result<Self, String> {
        if lower
            .iter()
            .zip(&upper)
            .any(|(l, u)| !(l.is_finite() && u.is_finite() && l < u))
        {
            return Err(format!(
                "force bounds must be finite with lower < upper, got {lower:?} / {upper:?}"
            ));
        }
        let scale = lower
            .iter()
            .chain(&upper)
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let (colptr, rowval) = upper_triangle_pattern();
        // Identity as the structural placeholder: every entry of the upper
        // triangle is stored explicitly, so the pattern holds any P later.
        let mut p_values = vec![0.0; P_NNZ];
        for (col, &start) in colptr.iter().take(4).enumerate() {
            p_values[start + col] = 1.0;
        }
        let p = CscMatrix::new(4, 4, colptr, rowval, p_values.clone());
        // A = [I; −I], b = [u/s; −l/s], s = A x + slack ∈ R⁸₊.
        let a = CscMatrix::new(
            8,
            4,
            vec![0, 2, 4, 6, 8],
            vec![0, 4, 1, 5, 2, 6, 3, 7],
            vec![1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0],
        );
        let mut b = vec![0.0; 8];
        for i in 0..4 {
            b[i] = upper[i] / scale;
            b[4 + i] = -lower[i] / scale;
        }
        let q_values = vec![0.0; 4];
        let cones = [NonnegativeConeT(8)];
        let s = DefaultSettings::<f64> {
            verbose: false,
            presolve_enable: false,
            input_sparse_dropzeros: false,
            equilibrate_enable: false,
            max_iter: settings.max_iter,
            tol_gap_abs: settings.tolerance,
            tol_gap_rel: settings.tolerance,
            tol_feas: settings.tolerance,
            ..DefaultSettings::default()
        };
        let solver = DefaultSolver::new(&p, &q_values, &a, &b, &cones, s)
            .map_err(|e| format!("clarabel setup failed: {e}"))?;
        if !solver.is_data_update_allowed() {
            return Err("clarabel refuses data updates (presolve or dropped zeros)".into());
        }
        Ok(Self {
            solver,
            lower,
            upper,
            scale,
            p_values,
            q_values,
        })
    }

    /// Lower force bounds, N.
    pub fn lower(&self) -> &[f64; 4] {
        &self.lower
    }

    /// Upper force bounds, N.
    pub fn upper(&self) -> &[f64; 4] {
        &self.upper
    }

    /// Solves min ½ fᵀ P f + qᵀ f within the bounds. `p` must be symmetric
    /// positive semidefinite and finite (only its upper triangle is read).
    /// Allocation-free on our side; see the crate's allocation test for
    /// what clarabel itself does per solve.
    pub fn solve(&mut self, p: &Matrix4<f64>, q: &Vector4<f64>) -> BoxQpSolution {
        let mut out = BoxQpSolution {
            force: [0.0; 4],
            status: SolverStatus::NumericalError,
            iterations: 0,
        };
        let s2 = self.scale * self.scale;
        let norm = (0..4).map(|i| p[(i, i)]).fold(0.0f64, f64::max) * s2;
        if !(norm.is_finite() && norm > 0.0 && q.iter().all(|v| v.is_finite())) {
            return out;
        }
        let mut k = 0;
        for col in 0..4 {
            for row in 0..=col {
                self.p_values[k] = p[(row, col)] * s2 / norm;
                k += 1;
            }
        }
        for i in 0..4 {
            self.q_values[i] = q[i] * self.scale / norm;
        }
        if self.solver.update_P(&self.p_values).is_err()
            || self.solver.update_q(&self.q_values).is_err()
        {
            return out;
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        out.status = sol.status;
        out.iterations = sol.iterations;
        for (f, x) in out.force.iter_mut().zip(&sol.x) {
            *f = x * self.scale;
        }
        if out.usable() {
            if let Some(exact) = polish(p, q, &out.force, &self.lower, &self.upper) {
                out.force = exact;
            }
        }
        out
    }
}

/// Exact solution on the active set the interior-point iterate points to.
///
/// An interior-point iterate stays a barrier distance away from the bounds
/// and is only accurate to the tolerance. Starting from the active set it
/// suggests, the KKT system is solved exactly (a 4×4 Cholesky); a free
/// wheel outside its box is fixed at the bound, an active bound whose
/// multiplier has the wrong sign is released, for a few rounds (a small
/// active-set method). The result is taken only if it verifies the KKT
/// conditions, otherwise the iterate stays.
fn polish(
    p: &Matrix4<f64>,
    q: &Vector4<f64>,
    x: &[f64; 4],
    lower: &[f64; 4],
    upper: &[f64; 4],
) -> Option<[f64; 4]> {
    // −1 at lower, +1 at upper, 0 free.
    let mut active = [0i8; 4];
    for i in 0..4 {
        let band = 1e-4 * (upper[i] - lower[i]);
        if x[i] <= lower[i] + band {
            active[i] = -1;
        } else if x[i] >= upper[i] - band {
            active[i] = 1;
        }
    }
    for _round in 0..8 {
        let f = solve_on_active_set(p, q, &active, lower, upper)?;
        let grad = p * f + q;
        let tol = 1e-9 * (1.0 + q.amax() + (p * f).amax());
        // Worst violation: (index, amount, new state).
        let mut worst: Option<(usize, f64, i8)> = None;
        let mut note = |i: usize, amount: f64, state: i8| {
            if amount > worst.map_or(0.0, |w| w.1) {
                worst = Some((i, amount, state));
            }
        };
        for i in 0..4 {
            match active[i] {
                0 if f[i] > upper[i] => note(i, f[i] - upper[i], 1),
                0 if f[i] < lower[i] => note(i, lower[i] - f[i], -1),
                // At the upper bound −∇J_i ≥ 0 must push outwards; at the lower ∇J_i ≥ 0.
                1 if grad[i] > tol => note(i, grad[i], 0),
                -1 if grad[i] < -tol => note(i, -grad[i], 0),
                _ => {}
            }
        }
        match worst {
            None => return f.iter().all(|v| v.is_finite()).then(|| f.into()),
            Some((i, _, state)) => active[i] = state,
        }
    }
    None
}

/// Minimiser of ½ fᵀ P f + qᵀ f with the `active` wheels fixed at their bound.
fn solve_on_active_set(
    p: &Matrix4<f64>,
    q: &Vector4<f64>,
    active: &[i8; 4],
    lower: &[f64; 4],
    upper: &[f64; 4],
) -> Option<Vector4<f64>> {
    let mut fixed = Vector4::zeros();
    for i in 0..4 {
        fixed[i] = match active[i] {
            1 => upper[i],
            -1 => lower[i],
            _ => 0.0,
        };
    }
    // Fixed variables become identity rows of the KKT matrix.
    let mut m = *p;
    let mut rhs = -q - p * fixed;
    for i in 0..4 {
        if active[i] != 0 {
            for j in 0..4 {
                m[(i, j)] = 0.0;
                m[(j, i)] = 0.0;
            }
            m[(i, i)] = 1.0;
            rhs[i] = 0.0;
        }
    }
    let delta = m.cholesky()?.solve(&rhs);
    Some(fixed + delta)
}
