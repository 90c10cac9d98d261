//! The active-set box QP behind every allocation form, (3.4)–(3.7),
//! (3.8)–(3.10) and (3.12)–(3.14), against independent answers: the KKT
//! conditions, enumeration of all 3⁴ working sets, clarabel's interior-point
//! solution, and problems built around a known KKT point.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT::NonnegativeConeT,
};
use etna_control::allocation::{
    ActiveBound, AllocationConfig, AllocationModel, BodyForm, BoxQp, BoxQpSolution, BoxQpStatus,
    ForceWeighting, SolverSettings, WrenchDemand,
};
use etna_model::platform::constraints::{steering_from_icr, velocity_basis};
use etna_model::platform::PlatformModel;
use nalgebra::{DMatrix, DVector, Matrix4, Vector3, Vector4};

/// Deterministic uniform numbers (xorshift64).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn log_uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.uniform(lo.ln(), hi.ln()).exp()
    }
}

/// One box QP: ½ fᵀ P f + qᵀ f within [lo, hi].
#[derive(Debug, Clone, Copy)]
struct Problem {
    p: Matrix4<f64>,
    q: Vector4<f64>,
    lo: [f64; 4],
    hi: [f64; 4],
}

impl Problem {
    fn cost(&self, f: &Vector4<f64>) -> f64 {
        0.5 * f.dot(&(self.p * f)) + self.q.dot(f)
    }

    /// Size of the terms J is summed from, for relative comparisons.
    fn cost_scale(&self, f: &Vector4<f64>) -> f64 {
        let af = f.abs();
        0.5 * af.dot(&(self.p.abs() * af)) + self.q.abs().dot(&af)
    }

    fn solver(&self) -> BoxQp {
        BoxQp::new(self.lo, self.hi, &SolverSettings::default()).unwrap()
    }
}

/// KKT conditions of the box QP at `sol`, with the activity of each bound
/// read from the forces themselves (not from the solver's bookkeeping):
/// feasibility; stationarity P f + q − λ_l + λ_u = 0; λ_l, λ_u ≥ 0;
/// complementarity λ_l,i (f_i − lo_i) = λ_u,i (hi_i − f_i) = 0. Each
/// gradient component is compared with `tol` times the terms it is summed
/// from.
fn check_kkt(pr: &Problem, sol: &BoxQpSolution, tol: f64) -> Result<(), String> {
    if !sol.usable() {
        return Err(format!("not usable: {sol:?}"));
    }
    let f = Vector4::from(sol.force);
    let g = pr.p * f + pr.q;
    for i in 0..4 {
        let (lo, hi, x) = (pr.lo[i], pr.hi[i], f[i]);
        if !(lo <= x && x <= hi) {
            return Err(format!("wheel {i}: {x} outside [{lo}, {hi}]"));
        }
        // The method puts a fixed wheel on its bound exactly.
        let expected = match sol.active[i] {
            ActiveBound::Free => None,
            ActiveBound::Lower => Some(lo),
            ActiveBound::Upper => Some(hi),
        };
        if expected.is_some_and(|b| b != x) {
            return Err(format!("wheel {i}: {:?} but f = {x}", sol.active[i]));
        }
        let lambda_l = if x == lo { g[i] } else { 0.0 };
        let lambda_u = if x == hi { -g[i] } else { 0.0 };
        let size = pr.q[i].abs() + (0..4).map(|j| (pr.p[(i, j)] * f[j]).abs()).sum::<f64>();
        let margin = tol * size.max(f64::MIN_POSITIVE);
        let residual = g[i] - lambda_l + lambda_u;
        if residual.abs() > margin {
            return Err(format!("stationarity at wheel {i}: {residual} (grad {g})"));
        }
        if lambda_l < -margin || lambda_u < -margin {
            return Err(format!(
                "multiplier sign at wheel {i}: λ_l {lambda_l}, λ_u {lambda_u}"
            ));
        }
        let complementarity = lambda_l * (x - lo) + lambda_u * (hi - x);
        if complementarity != 0.0 {
            return Err(format!("complementarity at wheel {i}: {complementarity}"));
        }
    }
    Ok(())
}

/// Global minimiser by enumerating all 81 working sets (each wheel free, at
/// lower, at upper): LU on every free block, keep the best feasible point.
fn enumerate(pr: &Problem) -> Vector4<f64> {
    let mut best = (f64::INFINITY, Vector4::zeros());
    for code in 0..81u32 {
        let set: Vec<u32> = (0..4).map(|k| code / 3u32.pow(k) % 3).collect();
        let mut f = Vector4::from_fn(|i, _| match set[i] {
            1 => pr.lo[i],
            2 => pr.hi[i],
            _ => 0.0,
        });
        let free: Vec<usize> = (0..4).filter(|&i| set[i] == 0).collect();
        if !free.is_empty() {
            let k = free.len();
            let pff = DMatrix::from_fn(k, k, |r, c| pr.p[(free[r], free[c])]);
            let rhs = DVector::from_fn(k, |r, _| {
                -pr.q[free[r]]
                    - (0..4)
                        .filter(|&j| set[j] != 0)
                        .map(|j| pr.p[(free[r], j)] * f[j])
                        .sum::<f64>()
            });
            let Some(x) = pff.lu().solve(&rhs) else {
                continue;
            };
            for (r, &i) in free.iter().enumerate() {
                f[i] = x[r];
            }
        }
        let slack = 1e-9 * (pr.hi[0] - pr.lo[0]);
        if (0..4).all(|i| f[i] >= pr.lo[i] - slack && f[i] <= pr.hi[i] + slack) {
            // Into the box, so that round-off cannot buy a lower cost.
            let f = Vector4::from_fn(|i, _| f[i].clamp(pr.lo[i], pr.hi[i]));
            let j = pr.cost(&f);
            if j < best.0 {
                best = (j, f);
            }
        }
    }
    best.1
}

/// clarabel's interior-point solution, built per problem in normalised
/// variables (forces over the largest bound, cost over max diag P · s²) so
/// that its absolute tolerances mean the same for every weighting.
fn clarabel_reference(pr: &Problem) -> (Vector4<f64>, u32) {
    let s = pr
        .lo
        .iter()
        .chain(&pr.hi)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let norm = (0..4).map(|i| pr.p[(i, i)]).fold(0.0f64, f64::max) * s * s;
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..4 {
        for r in 0..=c {
            rowval.push(r);
            values.push(pr.p[(r, c)] * s * s / norm);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(4, 4, colptr, rowval, values);
    let q: Vec<f64> = pr.q.iter().map(|v| v * s / norm).collect();
    // A = [I; −I], b = [hi/s; −lo/s].
    let a = CscMatrix::new(
        8,
        4,
        vec![0, 2, 4, 6, 8],
        vec![0, 4, 1, 5, 2, 6, 3, 7],
        vec![1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0],
    );
    let b: Vec<f64> = (0..8)
        .map(|k| {
            if k < 4 {
                pr.hi[k] / s
            } else {
                -pr.lo[k - 4] / s
            }
        })
        .collect();
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        max_iter: 200,
        ..DefaultSettings::default()
    };
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &[NonnegativeConeT(8)], settings).unwrap();
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "clarabel: {:?}",
        solver.solution.status
    );
    let x = Vector4::from_iterator(solver.solution.x.iter().map(|v| v * s));
    (x, solver.solution.iterations)
}

/// Allocation QPs of all three forms from the condensed costs, with force
/// and power weighting, Q_e from 0.1 to 1000 (Exp. 3.2) and a third of the
/// wrenches beyond what the wheels can deliver.
fn allocation_problems(seed: u64, n: usize) -> Vec<Problem> {
    let platform = PlatformModel::lru();
    let mut rng = Rng(seed);
    (0..n)
        .map(|k| {
            let mut cfg = AllocationConfig {
                body_form: if k % 2 == 0 {
                    BodyForm::Simplified
                } else {
                    BodyForm::Full
                },
                weighting: if k % 5 < 2 {
                    ForceWeighting::Force
                } else {
                    ForceWeighting::Power
                },
                ..AllocationConfig::default()
            };
            let mut weights = || [0; 3].map(|_: i32| rng.log_uniform(0.1, 1000.0));
            cfg.q_e = weights();
            cfg.q_parallel = weights();
            cfg.q_perp = weights();
            cfg.q_e_reduced = rng.log_uniform(0.1, 1000.0);
            let model = AllocationModel::new(&platform, &cfg).unwrap();
            let (beta, kappa) = (rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 2.0));
            let steering = if k % 4 == 3 {
                [0; 4].map(|_: i32| rng.uniform(-2.6, 2.6))
            } else {
                steering_from_icr(&platform, beta, kappa)
            };
            let speeds = [0; 4].map(|_: i32| rng.uniform(-4.0, 4.0));
            let scale = if k % 3 == 0 { 1500.0 } else { 150.0 };
            let demand = if k % 7 == 0 {
                WrenchDemand::Reduced {
                    tau: rng.uniform(-scale, scale),
                    beta,
                    kappa,
                }
            } else {
                WrenchDemand::Body([
                    rng.uniform(-scale, scale),
                    rng.uniform(-scale, scale),
                    rng.uniform(-0.3 * scale, 0.3 * scale),
                ])
            };
            let (_, cost) = model.cost(&demand, &steering, &speeds);
            let f = model.force_limit();
            Problem {
                p: cost.p,
                q: cost.q,
                lo: [-f; 4],
                hi: [f; 4],
            }
        })
        .collect()
}

/// Random SPD matrix V diag(σ) Vᵀ with eigenvalues from `scale` down to
/// `scale / condition` (V orthogonal from a QR of a random matrix).
fn spd(rng: &mut Rng, scale: f64, condition: f64) -> Matrix4<f64> {
    let v = Matrix4::from_fn(|_, _| rng.uniform(-1.0, 1.0)).qr().q();
    let sigma = Vector4::new(
        scale,
        scale * rng.uniform(0.2, 1.0),
        scale * rng.uniform(0.05, 1.0),
        scale / condition,
    );
    let p = v * Matrix4::from_diagonal(&sigma) * v.transpose();
    (p + p.transpose()) * 0.5
}

fn random_box(rng: &mut Rng) -> ([f64; 4], [f64; 4]) {
    let lo = [0; 4].map(|_: i32| rng.uniform(-300.0, 50.0));
    let hi = lo.map(|l| l + rng.uniform(1.0, 400.0));
    (lo, hi)
}

#[test]
fn allocation_problems_satisfy_kkt_and_equal_the_81_set_enumeration() {
    let problems = allocation_problems(0x5eed, 600);
    let mut saturated = 0;
    for (k, pr) in problems.iter().enumerate() {
        let sol = pr.solver().solve(&pr.p, &pr.q);
        check_kkt(pr, &sol, 1e-9).unwrap_or_else(|e| panic!("problem {k}: {e}\n{pr:?}"));
        let f = Vector4::from(sol.force);
        let best = enumerate(pr);
        assert!(
            (f - best).amax() <= 1e-9 * pr.hi[0],
            "problem {k}: active set {f} vs enumeration {best}"
        );
        assert!(pr.cost(&f) <= pr.cost(&best) + 1e-14 * pr.cost_scale(&best));
        saturated += sol.active.iter().any(|a| *a != ActiveBound::Free) as usize;
    }
    assert!(saturated > 150, "{saturated}/600 with a wheel at its limit");
}

#[test]
fn active_set_agrees_with_clarabel_and_is_never_worse() {
    let problems = allocation_problems(0xc1a7, 200);
    let (mut ours, mut theirs) = (0u32, 0u32);
    for (k, pr) in problems.iter().enumerate() {
        let sol = pr.solver().solve(&pr.p, &pr.q);
        assert_eq!(sol.status, BoxQpStatus::Solved, "problem {k}");
        let f = Vector4::from(sol.force);
        let (x, iterations) = clarabel_reference(pr);
        assert!(
            (f - x).amax() <= 1e-5 * pr.hi[0],
            "problem {k}: active set {f} vs clarabel {x}"
        );
        // clarabel's iterate, put into the box, is a feasible point: the
        // exact minimiser cannot cost more.
        let x_in = Vector4::from_fn(|i, _| x[i].clamp(pr.lo[i], pr.hi[i]));
        assert!(
            pr.cost(&f) <= pr.cost(&x_in) + 1e-14 * pr.cost_scale(&x_in),
            "problem {k}: J {} vs clarabel {}",
            pr.cost(&f),
            pr.cost(&x_in)
        );
        ours += sol.iterations;
        theirs += iterations;
    }
    eprintln!("working-set changes {ours}, clarabel iterations {theirs} over 200 cold solves");
}

#[test]
fn known_kkt_points_are_recovered_including_degenerate_bounds() {
    // q = −P f* + λ_l − λ_u makes f* satisfy the KKT conditions, so it is
    // the unique minimiser. Wheels are free, at a bound with λ > 0, or at a
    // bound with λ = 0 (degenerate: the unconstrained minimiser of that
    // coordinate sits exactly on the bound).
    let mut rng = Rng(77);
    let mut degenerate = 0;
    for k in 0..400 {
        let condition = [1.0, 1e3, 1e6, 1e8][k % 4];
        let scale = rng.log_uniform(1e-3, 1e4);
        let p = spd(&mut rng, scale, condition);
        let (lo, hi) = random_box(&mut rng);
        let mut x = Vector4::zeros();
        let mut lambda = Vector4::zeros();
        for i in 0..4 {
            let kind = (rng.uniform(0.0, 5.0)) as u32;
            let size = p[(i, i)] * (hi[i] - lo[i]);
            (x[i], lambda[i]) = match kind {
                0 | 1 => (rng.uniform(lo[i], hi[i]), 0.0),
                2 => (lo[i], rng.uniform(0.01, 1.0) * size),
                3 => (hi[i], -rng.uniform(0.01, 1.0) * size),
                _ => (
                    if rng.uniform(0.0, 1.0) < 0.5 {
                        lo[i]
                    } else {
                        hi[i]
                    },
                    0.0,
                ),
            };
            degenerate += (kind == 4) as usize;
        }
        let pr = Problem {
            p,
            q: -p * x + lambda,
            lo,
            hi,
        };
        let sol = pr.solver().solve(&pr.p, &pr.q);
        check_kkt(&pr, &sol, 1e-9).unwrap_or_else(|e| panic!("problem {k}: {e}\n{pr:?}"));
        let f = Vector4::from(sol.force);
        // Forward error of a solve with condition c: c ε relative.
        let allowed = 1e3
            * condition
            * f64::EPSILON
            * (hi.iter().chain(&lo).fold(0.0f64, |m, v| m.max(v.abs())));
        assert!(
            (f - x).amax() <= allowed,
            "problem {k} (cond {condition:e}): {f} vs {x}"
        );
        for i in 0..4 {
            // A bound with a clear multiplier is in the final working set.
            if lambda[i].abs() > 1e-6 * p[(i, i)] * (hi[i] - lo[i]) {
                let expected = if lambda[i] > 0.0 {
                    ActiveBound::Lower
                } else {
                    ActiveBound::Upper
                };
                assert_eq!(sol.active[i], expected, "problem {k} wheel {i}");
            }
        }
    }
    assert!(degenerate > 250, "{degenerate} degenerate bounds");
}

#[test]
fn nearly_singular_p_and_huge_q_e_stay_exact() {
    let platform = PlatformModel::lru();
    let mut rng = Rng(4242);
    // Wheels at rest with a tiny regulariser and Q_e far beyond Exp. 3.2:
    // P = ε I + Bᵀ Q_e B has a condition number of about 4 Q_e / ε ≈ 1e13.
    let cfg = AllocationConfig {
        weighting: ForceWeighting::Power,
        power_regularizer: 1e-6,
        q_e: [1e6; 3],
        ..AllocationConfig::default()
    };
    let model = AllocationModel::new(&platform, &cfg).unwrap();
    let f_max = model.force_limit();
    let mut problems = Vec::new();
    for _ in 0..100 {
        let steering = steering_from_icr(&platform, rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 2.0));
        let tau = [0; 3].map(|_: i32| rng.uniform(-1500.0, 1500.0));
        let (_, cost) = model.cost(&WrenchDemand::Body(tau), &steering, &[0.0; 4]);
        problems.push(Problem {
            p: cost.p,
            q: cost.q,
            lo: [-f_max; 4],
            hi: [f_max; 4],
        });
    }
    // And SPD matrices one eigenvalue away from singular.
    for _ in 0..100 {
        let p = spd(&mut rng, 1e3, 1e12);
        let q = Vector4::from_fn(|_, _| rng.uniform(-1e5, 1e5));
        let (lo, hi) = random_box(&mut rng);
        problems.push(Problem { p, q, lo, hi });
    }
    for (k, pr) in problems.iter().enumerate() {
        let sol = pr.solver().solve(&pr.p, &pr.q);
        check_kkt(pr, &sol, 1e-6).unwrap_or_else(|e| panic!("problem {k}: {e}\n{pr:?}"));
        // Along the nearly flat direction the minimiser is ill-determined;
        // its cost is not.
        let f = Vector4::from(sol.force);
        let best = enumerate(pr);
        assert!(
            pr.cost(&f) <= pr.cost(&best) + 1e-12 * pr.cost_scale(&best),
            "problem {k}: J {} vs enumeration {}",
            pr.cost(&f),
            pr.cost(&best)
        );
    }
}

#[test]
fn warm_start_gives_the_cold_start_answer_with_fewer_changes() {
    // 1 kHz sequence: steering turning slowly through (β, κ), a wrench
    // along the feasible direction Σ (2.14) sweeping in and out of
    // saturation plus a small passive part, wheel speeds drifting.
    let platform = PlatformModel::lru();
    let model = AllocationModel::new(&platform, &AllocationConfig::default()).unwrap();
    let f_max = model.force_limit();
    let mut warm = BoxQp::new([-f_max; 4], [f_max; 4], &SolverSettings::default()).unwrap();
    let (mut warm_changes, mut cold_changes, mut unchanged, mut saturated) = (0, 0, 0, 0);
    let cycles = 3000;
    for k in 0..cycles {
        let t = k as f64 * 1e-3;
        let (beta, kappa) = (0.8 * (0.4 * t).sin(), 1.2 * (0.3 * t).cos());
        let steering = steering_from_icr(&platform, beta, kappa);
        let speeds = [0; 4].map(|i: i32| 2.0 + (t + i as f64).sin());
        let sigma = velocity_basis(beta, kappa).normalize();
        let tau = sigma * 700.0 * (2.0 * t).sin() + Vector3::new(0.0, 0.0, 20.0 * (5.0 * t).cos());
        let (_, cost) = model.cost(&WrenchDemand::Body(tau.into()), &steering, &speeds);
        let start = *warm.warm_start();
        let a = warm.solve(&cost.p, &cost.q);
        let b = BoxQp::new([-f_max; 4], [f_max; 4], &SolverSettings::default())
            .unwrap()
            .solve(&cost.p, &cost.q);
        assert_eq!(
            (a.status, b.status),
            (BoxQpStatus::Solved, BoxQpStatus::Solved)
        );
        assert!(
            (Vector4::from(a.force) - Vector4::from(b.force)).amax() <= 1e-9 * f_max,
            "cycle {k}: warm {a:?} vs cold {b:?}"
        );
        assert_eq!(a.active, *warm.warm_start(), "the next cycle starts here");
        warm_changes += a.iterations;
        cold_changes += b.iterations;
        unchanged += (a.active == start && a.iterations == 0) as u32;
        saturated += a.active.iter().any(|s| *s != ActiveBound::Free) as u32;
    }
    eprintln!(
        "warm {warm_changes} vs cold {cold_changes} changes, {unchanged}/{cycles} cycles unchanged, {saturated} saturated"
    );
    assert!(
        saturated > cycles / 5 && saturated < 4 * cycles / 5,
        "the sweep must go in and out of saturation: {saturated}/{cycles}"
    );
    assert!(
        unchanged > 9 * cycles / 10,
        "the set rarely changes between cycles"
    );
    assert!(
        3 * warm_changes < cold_changes,
        "warm {warm_changes} vs cold {cold_changes}"
    );
}

#[test]
fn bad_input_is_reported_not_usable_and_resets_the_warm_start() {
    let pr = Problem {
        p: Matrix4::from_diagonal(&Vector4::new(1.0, 2.0, 3.0, 4.0)),
        q: Vector4::new(-500.0, 1.0, -1.0, 2000.0),
        lo: [-100.0; 4],
        hi: [100.0; 4],
    };
    let mut qp = pr.solver();
    let good = qp.solve(&pr.p, &pr.q);
    // Diagonal P: f_i = clamp(−q_i / P_ii).
    let expected = Vector4::new(100.0, -0.5, 1.0 / 3.0, -100.0);
    assert!(
        (Vector4::from(good.force) - expected).amax() < 1e-15,
        "{good:?}"
    );
    assert_eq!(
        *qp.warm_start(),
        [
            ActiveBound::Upper,
            ActiveBound::Free,
            ActiveBound::Free,
            ActiveBound::Lower
        ]
    );
    let mut nan_p = pr.p;
    nan_p[(1, 2)] = f64::NAN;
    let indefinite = Matrix4::from_diagonal(&Vector4::new(1.0, 2.0, -0.1, 4.0));
    let singular = Matrix4::from_diagonal(&Vector4::new(1.0, 0.0, 3.0, 4.0));
    let cases = [
        (nan_p, pr.q, BoxQpStatus::NonFinite),
        (
            pr.p,
            Vector4::new(0.0, f64::INFINITY, 0.0, 0.0),
            BoxQpStatus::NonFinite,
        ),
        (indefinite, pr.q, BoxQpStatus::NotPositiveDefinite),
        (singular, pr.q, BoxQpStatus::NotPositiveDefinite),
    ];
    for (p, q, status) in cases {
        let sol = qp.solve(&p, &q);
        assert_eq!(sol.status, status, "{p}");
        assert!(!sol.usable());
        assert_eq!(*qp.warm_start(), [ActiveBound::Free; 4]);
    }
    let again = qp.solve(&pr.p, &pr.q);
    assert_eq!(again.force, good.force);
    assert_eq!(again.iterations, 2, "cold start: two wheels clamped");
    let repeat = qp.solve(&pr.p, &pr.q);
    assert_eq!((repeat.force, repeat.iterations), (good.force, 0));
}

#[test]
fn iteration_limit_is_reported_and_a_higher_limit_solves_the_same_problem() {
    // Every wheel saturated: the cold start needs four changes.
    let p = spd(&mut Rng(5), 1.0, 10.0);
    let q = -p * Vector4::new(1e4, -1e4, 1e4, -1e4);
    let (lo, hi) = ([-1.0; 4], [1.0; 4]);
    let limited = |max_iter| {
        let settings = SolverSettings {
            max_iter,
            ..SolverSettings::default()
        };
        BoxQp::new(lo, hi, &settings).unwrap().solve(&p, &q)
    };
    let full = limited(81);
    assert_eq!(full.status, BoxQpStatus::Solved);
    let needed = full.iterations;
    assert!(needed >= 2, "{full:?}");
    let short = limited(needed - 1);
    assert_eq!(short.status, BoxQpStatus::IterationLimit);
    assert!(!short.usable());
    assert_eq!(limited(needed), full);
}

#[test]
fn bounds_and_settings_are_checked_when_built() {
    let s = SolverSettings::default();
    assert!(BoxQp::new([-1.0; 4], [1.0; 4], &s).is_ok());
    let err = BoxQp::new([-1.0, 0.0, -1.0, -1.0], [1.0, 0.0, 1.0, 1.0], &s).unwrap_err();
    assert!(err.contains("lower < upper"), "{err}");
    assert!(BoxQp::new([f64::NAN; 4], [1.0; 4], &s).is_err());
    let zero = SolverSettings { max_iter: 0, ..s };
    assert!(BoxQp::new([-1.0; 4], [1.0; 4], &zero)
        .unwrap_err()
        .contains("max_iter"));
}
