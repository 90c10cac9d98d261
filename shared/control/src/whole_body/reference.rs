//! The whole-body QP (3.24)–(3.30) solved by clarabel's interior-point
//! method: the independent reference of the tests and of `wbc_bench`. It
//! allocates (CSC matrices, solver) and is never used in the cycle; built
//! with the `clarabel` feature only.

use crate::mpc::DenseQp;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// clarabel's solution of a [`DenseQp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSolution<const NV: usize> {
    pub z: [f64; NV],
    /// Interior-point iterations.
    pub iterations: u32,
}

/// Solves `qp` with clarabel to the tolerance `tol` (gap and feasibility).
/// Each finite bound becomes one row of a non-negative cone (c z ≤ u,
/// −c z ≤ −l). `Err` names clarabel's status when it is not solved.
pub fn solve_with_clarabel<const NV: usize, const M: usize>(
    qp: &DenseQp<NV, M>,
    tol: f64,
) -> Result<ReferenceSolution<NV>, String> {
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..NV {
        for r in 0..=c {
            rowval.push(r);
            values.push(0.5 * (qp.h[r][c] + qp.h[c][r]));
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(NV, NV, colptr, rowval, values);
    let mut rows: Vec<([f64; NV], f64)> = Vec::new();
    for i in 0..qp.rows {
        if qp.upper[i].is_finite() {
            rows.push((qp.c[i], qp.upper[i]));
        }
        if qp.lower[i].is_finite() {
            rows.push((qp.c[i].map(|v| -v), -qp.lower[i]));
        }
    }
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..NV {
        for (r, row) in rows.iter().enumerate() {
            if row.0[c] != 0.0 {
                rowval.push(r);
                values.push(row.0[c]);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(rows.len(), NV, colptr, rowval, values);
    let b: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let cones = [SupportedConeT::NonnegativeConeT(rows.len())];
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: tol,
        tol_gap_rel: tol,
        tol_feas: tol,
        max_iter: 300,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &qp.g, &a, &b, &cones, settings)
        .map_err(|e| format!("clarabel setup: {e:?}"))?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {
            let mut z = [0.0; NV];
            z.copy_from_slice(&solver.solution.x);
            Ok(ReferenceSolution {
                z,
                iterations: solver.solution.iterations,
            })
        }
        s => Err(format!("clarabel: {s:?}")),
    }
}
