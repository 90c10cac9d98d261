//! Exact dense QP solver: the dual active-set method of Goldfarb & Idnani
//! (Math. Programming 27, 1983) in the numerically stable form with the
//! factors J = L⁻ᵀ Q and R (L⁻¹ N_A = Q [R; 0]) updated by Givens rotations.
//!
//! Why a dual method: it starts at the unconstrained minimum −H⁻¹g, which
//! needs nothing but the Cholesky factor, and then only adds the violated
//! constraints, each in O(n²); the condensed MPC QP changes H every cycle
//! (LPV), so the factor is new each cycle anyway, and a primal warm start
//! would first have to restore feasibility. Every iterate is dual feasible,
//! the result primal feasible to `feasibility_tolerance` and complementary
//! by construction: it is exact, not ε-optimal like ADMM or interior points.

use super::dense_qp::DenseQp;

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// KKT point found.
    Optimal,
    /// The constraints have no common point (the dual is unbounded), or
    /// a row has l > u.
    Infeasible,
    /// Iteration limit hit; the iterate is not usable.
    MaxIterations,
    /// H is not positive definite, or an entry is not finite.
    InvalidProblem,
}

/// Settings of [`GoldfarbIdnani`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// A constraint counts as violated when its slack, divided by ‖c_i‖, is
    /// below −this.
    pub feasibility_tolerance: f64,
    /// Active-set changes (additions + drops) allowed.
    pub max_iterations: usize,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            feasibility_tolerance: 1e-12,
            max_iterations: 500,
        }
    }
}

/// Result of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QpOutcome {
    /// Why the solver stopped.
    pub status: QpStatus,
    /// Active-set changes made.
    pub iterations: usize,
    /// Constraints active at the end.
    pub active: usize,
}

/// Preallocated workspace of the Goldfarb–Idnani method for NV variables
/// and up to M two-sided rows.
#[derive(Debug, Clone)]
pub struct GoldfarbIdnani<const NV: usize, const M: usize> {
    settings: QpSettings,
    /// J, row-major.
    j: [[f64; NV]; NV],
    /// R, upper triangular in its first q rows and columns.
    r: [[f64; NV]; NV],
    /// One-sided constraint ids 2 row + side (side 0: lower, 1: upper).
    active: [usize; NV],
    /// Multipliers of the active constraints, ≥ 0.
    u: [f64; NV],
    q: usize,
    x: [f64; NV],
    y: [f64; M],
    row_norm: [f64; M],
    row_active: [bool; M],
    d: [f64; NV],
    z: [f64; NV],
    dual_step: [f64; NV],
}

fn givens(a: f64, b: f64) -> (f64, f64, f64) {
    let h = a.hypot(b);
    if h == 0.0 {
        (1.0, 0.0, 0.0)
    } else {
        (a / h, b / h, h)
    }
}

impl<const NV: usize, const M: usize> GoldfarbIdnani<NV, M> {
    /// A workspace with these settings.
    pub fn new(settings: QpSettings) -> Self {
        Self {
            settings,
            j: [[0.0; NV]; NV],
            r: [[0.0; NV]; NV],
            active: [0; NV],
            u: [0.0; NV],
            q: 0,
            x: [0.0; NV],
            y: [0.0; M],
            row_norm: [0.0; M],
            row_active: [false; M],
            d: [0.0; NV],
            z: [0.0; NV],
            dual_step: [0.0; NV],
        }
    }

    /// The settings in use.
    pub fn settings(&self) -> &QpSettings {
        &self.settings
    }

    /// Primal solution z of the last solve.
    pub fn solution(&self) -> &[f64; NV] {
        &self.x
    }

    /// Multipliers y of the last solve (sign convention of
    /// [`super::dense_qp::KktResidual`]); zero for inactive rows.
    pub fn multipliers(&self) -> &[f64; M] {
        &self.y
    }

    /// Solves `qp`; the result is in [`Self::solution`] and [`Self::multipliers`].
    pub fn solve(&mut self, qp: &DenseQp<NV, M>) -> QpOutcome {
        self.q = 0;
        self.y = [0.0; M];
        self.row_active = [false; M];
        let mut outcome = QpOutcome {
            status: QpStatus::Optimal,
            iterations: 0,
            active: 0,
        };
        let rows = qp.rows.min(M);
        for i in 0..rows {
            if qp.lower[i] > qp.upper[i] || qp.lower[i].is_nan() || qp.upper[i].is_nan() {
                outcome.status = QpStatus::Infeasible;
                return outcome;
            }
            self.row_norm[i] = qp.c[i].iter().map(|v| v * v).sum::<f64>().sqrt();
            if !self.row_norm[i].is_finite() {
                outcome.status = QpStatus::InvalidProblem;
                return outcome;
            }
            // A zero row is satisfiable only if 0 ∈ [l, u].
            let tol = self.settings.feasibility_tolerance;
            if self.row_norm[i] == 0.0 && (qp.lower[i] > tol || qp.upper[i] < -tol) {
                outcome.status = QpStatus::Infeasible;
                return outcome;
            }
        }
        if !self.factorise(qp) {
            outcome.status = QpStatus::InvalidProblem;
            return outcome;
        }
        let tol = self.settings.feasibility_tolerance;
        loop {
            // Step 1: the most violated constraint (normalised slack).
            let mut worst = -tol;
            let mut chosen = None;
            for i in 0..rows {
                if self.row_active[i] || self.row_norm[i] == 0.0 {
                    continue;
                }
                let v = qp.row_value(i, &self.x);
                let lo = (v - qp.lower[i]) / self.row_norm[i];
                let hi = (qp.upper[i] - v) / self.row_norm[i];
                if lo < worst {
                    worst = lo;
                    chosen = Some(2 * i);
                }
                if hi < worst {
                    worst = hi;
                    chosen = Some(2 * i + 1);
                }
            }
            let Some(p) = chosen else {
                return self.finish(outcome);
            };
            let (row, upper_side) = (p / 2, p % 2 == 1);
            let sign = if upper_side { -1.0 } else { 1.0 };
            let bound = if upper_side {
                -qp.upper[row]
            } else {
                qp.lower[row]
            };
            let mut u_new = 0.0;
            // Step 2: steps until p is added.
            loop {
                if outcome.iterations >= self.settings.max_iterations {
                    outcome.status = QpStatus::MaxIterations;
                    return self.finish(outcome);
                }
                let q = self.q;
                // d = Jᵀ n_p, z = J₂ d₂ (primal direction), r = R⁻¹ d₁ (dual direction).
                let mut d_norm_sq = 0.0;
                for k in 0..NV {
                    let mut s = 0.0;
                    for i in 0..NV {
                        s += self.j[i][k] * qp.c[row][i];
                    }
                    self.d[k] = sign * s;
                    d_norm_sq += self.d[k] * self.d[k];
                }
                let mut d2_sq = 0.0;
                for k in q..NV {
                    d2_sq += self.d[k] * self.d[k];
                }
                for i in 0..NV {
                    let mut s = 0.0;
                    for k in q..NV {
                        s += self.j[i][k] * self.d[k];
                    }
                    self.z[i] = s;
                }
                for i in (0..q).rev() {
                    let mut s = self.d[i];
                    for k in i + 1..q {
                        s -= self.r[i][k] * self.dual_step[k];
                    }
                    self.dual_step[i] = s / self.r[i][i];
                }
                // Partial (dual) step length t1 and the constraint it drops.
                let mut t1 = f64::INFINITY;
                let mut drop = 0;
                for k in 0..q {
                    if self.dual_step[k] > 0.0 {
                        let t = self.u[k] / self.dual_step[k];
                        if t < t1 {
                            t1 = t;
                            drop = k;
                        }
                    }
                }
                // Full (primal) step length t2.
                let primal_direction = d2_sq > 1e-24 * d_norm_sq.max(f64::MIN_POSITIVE);
                let slack = sign * qp.row_value(row, &self.x) - bound;
                let t2 = if primal_direction {
                    (-slack / d2_sq).max(0.0)
                } else {
                    f64::INFINITY
                };
                let t = t1.min(t2);
                if !t.is_finite() {
                    outcome.status = QpStatus::Infeasible;
                    return self.finish(outcome);
                }
                outcome.iterations += 1;
                for k in 0..q {
                    self.u[k] -= t * self.dual_step[k];
                }
                u_new += t;
                if primal_direction {
                    for i in 0..NV {
                        self.x[i] += t * self.z[i];
                    }
                }
                if primal_direction && t2 <= t1 {
                    self.add_constraint(p, u_new);
                    break;
                }
                self.u[drop] = 0.0;
                self.drop_constraint(drop);
            }
        }
    }

    /// Cholesky H = L Lᵀ, J = L⁻ᵀ, x = −H⁻¹ g = −J Jᵀ g. False if H is not
    /// positive definite (or not finite).
    fn factorise(&mut self, qp: &DenseQp<NV, M>) -> bool {
        // L in the lower triangle of `r` (as scratch).
        let l = &mut self.r;
        for i in 0..NV {
            for k in 0..=i {
                let mut s = qp.h[i][k];
                for m in 0..k {
                    s -= l[i][m] * l[k][m];
                }
                if i == k {
                    if s.is_nan() || s <= 0.0 || !s.is_finite() {
                        return false;
                    }
                    l[i][i] = s.sqrt();
                } else {
                    l[i][k] = s / l[k][k];
                }
            }
        }
        // Lᵀ J = I by back substitution, column by column (J upper triangular).
        self.j = [[0.0; NV]; NV];
        for col in 0..NV {
            for i in (0..=col).rev() {
                let mut s = if i == col { 1.0 } else { 0.0 };
                for k in i + 1..=col {
                    s -= l[k][i] * self.j[k][col];
                }
                self.j[i][col] = s / l[i][i];
            }
        }
        self.r = [[0.0; NV]; NV];
        let mut jtg = [0.0; NV];
        for (k, v) in jtg.iter_mut().enumerate() {
            *v = (0..NV).map(|i| self.j[i][k] * qp.g[i]).sum();
        }
        for i in 0..NV {
            self.x[i] = -(0..NV).map(|k| self.j[i][k] * jtg[k]).sum::<f64>();
        }
        qp.g.iter().all(|v| v.is_finite())
    }

    /// Adds constraint `id` with the d = Jᵀ n of the last step.
    fn add_constraint(&mut self, id: usize, multiplier: f64) {
        let q = self.q;
        for k in (q + 1..NV).rev() {
            let (c, s, h) = givens(self.d[k - 1], self.d[k]);
            if h == 0.0 {
                continue;
            }
            self.d[k - 1] = h;
            self.d[k] = 0.0;
            for row in self.j.iter_mut() {
                let (a, b) = (row[k - 1], row[k]);
                row[k - 1] = c * a + s * b;
                row[k] = -s * a + c * b;
            }
        }
        for i in 0..=q {
            self.r[i][q] = self.d[i];
        }
        self.active[q] = id;
        self.u[q] = multiplier;
        self.row_active[id / 2] = true;
        self.q += 1;
    }

    /// Drops the active constraint at position `k` and restores R to
    /// triangular form.
    fn drop_constraint(&mut self, k: usize) {
        let q = self.q;
        self.row_active[self.active[k] / 2] = false;
        for col in k..q - 1 {
            for i in 0..=col + 1 {
                self.r[i][col] = self.r[i][col + 1];
            }
            self.active[col] = self.active[col + 1];
            self.u[col] = self.u[col + 1];
        }
        for i in 0..q {
            self.r[i][q - 1] = 0.0;
        }
        for jc in k..q - 1 {
            let (c, s, h) = givens(self.r[jc][jc], self.r[jc + 1][jc]);
            if h == 0.0 {
                continue;
            }
            self.r[jc][jc] = h;
            self.r[jc + 1][jc] = 0.0;
            for col in jc + 1..q - 1 {
                let (a, b) = (self.r[jc][col], self.r[jc + 1][col]);
                self.r[jc][col] = c * a + s * b;
                self.r[jc + 1][col] = -s * a + c * b;
            }
            for row in self.j.iter_mut() {
                let (a, b) = (row[jc], row[jc + 1]);
                row[jc] = c * a + s * b;
                row[jc + 1] = -s * a + c * b;
            }
        }
        self.q -= 1;
    }

    fn finish(&mut self, mut outcome: QpOutcome) -> QpOutcome {
        outcome.active = self.q;
        if outcome.status == QpStatus::Optimal {
            for k in 0..self.q {
                let id = self.active[k];
                let m = self.u[k].max(0.0);
                self.y[id / 2] = if id % 2 == 1 { m } else { -m };
            }
        }
        outcome
    }
}
