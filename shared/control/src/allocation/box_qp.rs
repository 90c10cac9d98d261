//! The box-constrained QP that every allocation form reduces to,
//! min ½ f_wᵀ P f_w + qᵀ f_w s.t. f_w,min ≤ f_w ≤ f_w,max, solved exactly by
//! a primal active-set method.
//!
//! Substituting the error definitions (3.5)–(3.6), (3.9) or (3.13) into the
//! costs (3.4), (3.8) or (3.12) leaves a QP in f_w alone with the same shape
//! for all three forms: a dense symmetric positive definite 4×4 P and the
//! bounds (3.7), (3.10), (3.14).
//!
//! Why an active-set method and not an interior-point solver: with four
//! variables and only bounds, the optimum is the minimiser of P on one of
//! 3⁴ = 81 working sets (each wheel free, at its lower or at its upper
//! bound), and finding that set takes a handful of 4×4 Cholesky solves,
//! with the result exact to round-off instead of to a barrier tolerance.
//! Between 1 kHz cycles the set of saturated wheels rarely changes, so the
//! previous cycle's working set is the starting guess (the parametric
//! active-set idea of qpOASES that §3.1.1 names); a cycle whose set did not
//! change costs two 4×4 Cholesky factorisations (P's, which also checks
//! P ≻ 0, and the free block's) and one multiplier check.
//!
//! No normalisation of P, q or f_w: a Cholesky factorisation is as accurate
//! for c·P as for P and, by van der Sluis, as for its diagonally scaled
//! version, and the only tolerance below is relative to the magnitude of
//! the terms each gradient component is computed from. Force and power
//! weighting or Q_e from 0.1 to 1000 (Exp. 3.2) therefore need no rescaling.

use super::config::SolverSettings;
use nalgebra::{Matrix4, Vector4};

/// Where one variable of the box QP stands in the working set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActiveBound {
    /// Between its bounds, determined by stationarity.
    #[default]
    Free,
    /// Fixed at its lower bound f_w,min,i.
    Lower,
    /// Fixed at its upper bound f_w,max,i.
    Upper,
}

/// Why [`BoxQp::solve`] did or did not produce a minimiser.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoxQpStatus {
    /// KKT conditions hold to round-off (see [`BoxQp::solve`]).
    Solved,
    /// More working-set changes than `SolverSettings::max_iter`: only
    /// round-off cycling through degenerate sets can get here with the
    /// default limit.
    IterationLimit,
    /// The Cholesky factorisation of P (or of a principal block of it)
    /// failed: the method, and uniqueness of the minimiser, need P ≻ 0.
    NotPositiveDefinite,
    /// P or q has a NaN or infinite entry.
    NonFinite,
}

/// Outcome of [`BoxQp::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxQpSolution {
    /// Minimiser f_w, N: within the bounds, and exactly on the bound of
    /// every wheel that `active` fixes (undefined unless `status` is
    /// [`BoxQpStatus::Solved`]).
    pub force: [f64; 4],
    /// Final working set.
    pub active: [ActiveBound; 4],
    /// Solver status.
    pub status: BoxQpStatus,
    /// Working-set changes (bounds added or released) during the solve;
    /// 0 when the starting working set was already optimal.
    pub iterations: u32,
}

impl BoxQpSolution {
    /// Solved, with a finite result.
    pub fn usable(&self) -> bool {
        self.status == BoxQpStatus::Solved && self.force.iter().all(|f| f.is_finite())
    }
}

/// Exact solver of the box QP with the previous solve's working set as its
/// warm start. Holds no heap memory.
#[derive(Debug, Clone)]
pub struct BoxQp {
    lower: [f64; 4],
    upper: [f64; 4],
    max_changes: u32,
    tolerance: f64,
    warm_start: [ActiveBound; 4],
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
        if settings.max_iter == 0 || !(settings.tolerance.is_finite() && settings.tolerance > 0.0) {
            return Err(format!(
                "solver settings need max_iter ≥ 1 and a finite tolerance > 0, got {settings:?}"
            ));
        }
        Ok(Self {
            lower,
            upper,
            max_changes: settings.max_iter,
            tolerance: settings.tolerance,
            warm_start: [ActiveBound::Free; 4],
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

    /// Working set the next solve starts from: the final set of the last
    /// successful solve, all free after a failed one or before the first.
    pub fn warm_start(&self) -> &[ActiveBound; 4] {
        &self.warm_start
    }

    /// Solves min ½ fᵀ P f + qᵀ f within the bounds for symmetric positive
    /// definite `p` (used as ½ (P + Pᵀ), so round-off asymmetry of a
    /// condensed P does not matter). Allocation-free.
    ///
    /// Primal active-set method (Nocedal & Wright, Alg. 16.3) on the
    /// working set W: the start is the minimiser on the warm-start set with
    /// the wheels that leave the box clamped and added to W. Then, until the
    /// KKT conditions hold: the minimiser on W is computed; if it leaves the
    /// box, the step towards it stops at the first bound, which joins W;
    /// otherwise the multipliers λ_i = ∇J_i at a lower and −∇J_i at an upper
    /// bound are checked and the most negative one is released. A bound is
    /// kept while λ_i ≥ −tolerance · (|q_i| + Σ_j |P_ij f_j|), the size of
    /// the terms ∇J_i is summed from, so a bound with a zero multiplier
    /// (degenerate) is not released on round-off.
    ///
    /// Termination: for P ≻ 0 every release is followed by a step of
    /// positive length that strictly lowers J, so no working set is the
    /// minimiser's set twice: at most 81 sets, between two of them at most
    /// four additions. The hard bound `max_iter` on the number of changes
    /// covers what round-off could still do; hitting it reports
    /// [`BoxQpStatus::IterationLimit`].
    pub fn solve(&mut self, p: &Matrix4<f64>, q: &Vector4<f64>) -> BoxQpSolution {
        let out = self.solve_from(self.warm_start, p, q);
        // A failed solve says nothing about the next cycle's set.
        self.warm_start = if out.status == BoxQpStatus::Solved {
            out.active
        } else {
            [ActiveBound::Free; 4]
        };
        out
    }

    fn solve_from(
        &self,
        start: [ActiveBound; 4],
        p: &Matrix4<f64>,
        q: &Vector4<f64>,
    ) -> BoxQpSolution {
        let mut out = BoxQpSolution {
            force: [0.0; 4],
            active: [ActiveBound::Free; 4],
            status: BoxQpStatus::NonFinite,
            iterations: 0,
        };
        if !p.iter().chain(q.iter()).all(|v| v.is_finite()) {
            return out;
        }
        let p = (p + p.transpose()) * 0.5;
        // Checked once for all of P: a principal block of an SPD matrix is
        // SPD, so the working-set solves below can only fail on round-off.
        let Some(full) = p.cholesky() else {
            out.status = BoxQpStatus::NotPositiveDefinite;
            return out;
        };
        let (lo, hi) = (&self.lower, &self.upper);
        let mut set = start;
        let mut changes = 0u32;

        let Some(first) = self.minimiser_on(&p, q, &set, &full) else {
            out.status = BoxQpStatus::NotPositiveDefinite;
            return out;
        };
        // Feasible start, with W ⊆ the bounds active at f and every free
        // wheel strictly inside (so the first step has positive length).
        let mut f = first;
        for i in 0..4 {
            if set[i] == ActiveBound::Free {
                if f[i] <= lo[i] {
                    (f[i], set[i]) = (lo[i], ActiveBound::Lower);
                    changes += 1;
                } else if f[i] >= hi[i] {
                    (f[i], set[i]) = (hi[i], ActiveBound::Upper);
                    changes += 1;
                }
            }
        }

        // Unless clamping changed W, the start already is the minimiser on W.
        let mut known = (changes == 0).then_some(first);
        loop {
            if changes > self.max_changes {
                out.status = BoxQpStatus::IterationLimit;
                out.iterations = changes;
                return out;
            }
            let Some(target) = known
                .take()
                .or_else(|| self.minimiser_on(&p, q, &set, &full))
            else {
                out.status = BoxQpStatus::NotPositiveDefinite;
                return out;
            };
            // Ratio test: the longest step f + α (target − f), α ≤ 1, that
            // stays in the box. A target outside by an ulp can round α to 1;
            // it still blocks, so no free wheel ends outside.
            let mut alpha = 1.0;
            let mut blocking = None;
            for i in 0..4 {
                let bound = match set[i] {
                    ActiveBound::Free if target[i] < lo[i] => lo[i],
                    ActiveBound::Free if target[i] > hi[i] => hi[i],
                    _ => continue,
                };
                let a = ((bound - f[i]) / (target[i] - f[i])).clamp(0.0, 1.0);
                if blocking.is_none() || a < alpha {
                    (alpha, blocking) = (a, Some(i));
                }
            }
            if let Some(b) = blocking {
                for i in 0..4 {
                    if set[i] == ActiveBound::Free {
                        f[i] += alpha * (target[i] - f[i]);
                    }
                }
                // The blocking wheel lands on its bound exactly; a tie (or
                // round-off) may put others there too, and they join as well:
                // a free wheel left on its bound would make the next step
                // zero-length, and zero-length steps are what cycling needs.
                for i in 0..4 {
                    if set[i] != ActiveBound::Free {
                        continue;
                    }
                    let to_lower = if i == b {
                        target[i] < lo[i]
                    } else if f[i] <= lo[i] {
                        true
                    } else if f[i] >= hi[i] {
                        false
                    } else {
                        continue;
                    };
                    (f[i], set[i]) = if to_lower {
                        (lo[i], ActiveBound::Lower)
                    } else {
                        (hi[i], ActiveBound::Upper)
                    };
                    changes += 1;
                }
                continue;
            }
            for i in 0..4 {
                if set[i] == ActiveBound::Free {
                    f[i] = target[i];
                }
            }
            match self.most_negative_multiplier(&p, q, &f, &set) {
                None => {
                    out.force = f.into();
                    out.active = set;
                    out.status = BoxQpStatus::Solved;
                    out.iterations = changes;
                    return out;
                }
                Some(i) => {
                    set[i] = ActiveBound::Free;
                    changes += 1;
                }
            }
        }
    }

    /// Minimiser of ½ fᵀ P f + qᵀ f with the wheels of `set` fixed at their
    /// bound: P_FF f_F = −q_F − P_FA f_A on the free wheels F. The fixed
    /// wheels become identity rows and columns, so one fixed-size 4×4
    /// Cholesky serves every working set (`full` is P's own factor for W = ∅).
    fn minimiser_on(
        &self,
        p: &Matrix4<f64>,
        q: &Vector4<f64>,
        set: &[ActiveBound; 4],
        full: &nalgebra::Cholesky<f64, nalgebra::U4>,
    ) -> Option<Vector4<f64>> {
        if set.iter().all(|s| *s == ActiveBound::Free) {
            return Some(full.solve(&-q));
        }
        let mut fixed = Vector4::zeros();
        for i in 0..4 {
            fixed[i] = match set[i] {
                ActiveBound::Free => 0.0,
                ActiveBound::Lower => self.lower[i],
                ActiveBound::Upper => self.upper[i],
            };
        }
        let mut m = *p;
        let mut rhs = -q - p * fixed;
        for i in 0..4 {
            if set[i] != ActiveBound::Free {
                for j in 0..4 {
                    m[(i, j)] = 0.0;
                    m[(j, i)] = 0.0;
                }
                m[(i, i)] = 1.0;
                rhs[i] = 0.0;
            }
        }
        let mut f = m.cholesky()?.solve(&rhs);
        for i in 0..4 {
            if set[i] != ActiveBound::Free {
                f[i] = fixed[i];
            }
        }
        f.iter().all(|v| v.is_finite()).then_some(f)
    }

    /// The fixed wheel whose multiplier is most negative beyond round-off,
    /// if any. With the Lagrangian J − λ_lᵀ(f − f_min) − λ_uᵀ(f_max − f),
    /// stationarity gives λ_l,i = ∇J_i and λ_u,i = −∇J_i; both must be ≥ 0.
    fn most_negative_multiplier(
        &self,
        p: &Matrix4<f64>,
        q: &Vector4<f64>,
        f: &Vector4<f64>,
        set: &[ActiveBound; 4],
    ) -> Option<usize> {
        let mut worst: Option<(usize, f64)> = None;
        for i in 0..4 {
            let sign = match set[i] {
                ActiveBound::Free => continue,
                ActiveBound::Lower => 1.0,
                ActiveBound::Upper => -1.0,
            };
            let mut grad = q[i];
            let mut magnitude = q[i].abs();
            for j in 0..4 {
                let t = p[(i, j)] * f[j];
                grad += t;
                magnitude += t.abs();
            }
            let lambda = sign * grad;
            if lambda < -self.tolerance * magnitude && worst.is_none_or(|(_, w)| lambda < w) {
                worst = Some((i, lambda));
            }
        }
        worst.map(|(i, _)| i)
    }
}
