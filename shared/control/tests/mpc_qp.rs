//! The exact dense QP solver of the MPC (Goldfarb–Idnani) against
//! independent answers: problems built around a known KKT point (including
//! weakly active and duplicated constraints), clarabel's interior point and
//! OSQP's ADMM on random and MPC-shaped QPs, infeasible problems, and the
//! KKT residual of every solution.

// Dense matrix code: explicit indices read like the equations.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT::{NonnegativeConeT, ZeroConeT},
};
use etna_control::mpc::{
    DenseQp, GoldfarbIdnani, MpcConfig, MpcModel, MpcQp, MpcWorkspace, QpSettings, QpStatus,
    HORIZON, MAX_ROWS, N_VARIABLES,
};
use etna_control::NlcConfig;

const NV: usize = N_VARIABLES;
const M: usize = MAX_ROWS;
type Qp = DenseQp<NV, M>;

/// Deterministic uniform numbers (xorshift64).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 11) as f64 / (1u64 << 53) as f64)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.uniform(0.0, n as f64) as usize).min(n - 1)
    }
}

/// H = L Lᵀ + δ I with a random L (condition up to ~10⁴).
fn random_hessian(rng: &mut Rng, delta: f64) -> [[f64; NV]; NV] {
    let l: [[f64; NV]; NV] =
        std::array::from_fn(|_| std::array::from_fn(|_| rng.uniform(-1.0, 1.0)));
    let mut h = [[0.0; NV]; NV];
    for i in 0..NV {
        for j in 0..NV {
            h[i][j] = (0..NV).map(|k| l[i][k] * l[j][k]).sum::<f64>();
        }
        h[i][i] += delta;
    }
    h
}

fn dot(a: &[f64; NV], b: &[f64; NV]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// A QP whose unique solution is `z_star` by construction: rows strictly
/// active (multiplier ≠ 0), weakly active (tight, multiplier 0), duplicated
/// active rows (degenerate), equalities, and inactive ones; g = −H z* − Cᵀ y.
fn known_kkt_problem(rng: &mut Rng, duplicates: bool) -> (Qp, [f64; NV]) {
    let mut qp = Qp {
        h: random_hessian(rng, 0.05),
        rows: 10 + rng.below(M - 10),
        ..Default::default()
    };
    let z_star: [f64; NV] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
    let mut y = [0.0; M];
    let strictly_active = rng.below(NV / 2);
    for i in 0..qp.rows {
        if duplicates && i > 0 && i % 7 == 0 {
            qp.c[i] = qp.c[i - 1];
        } else {
            qp.c[i] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
        }
        let v = dot(&qp.c[i], &z_star);
        let kind = if i < strictly_active {
            0
        } else {
            1 + rng.below(4)
        };
        match kind {
            0 => {
                // strictly active, upper or lower
                let m = rng.uniform(0.1, 2.0);
                if rng.uniform(0.0, 1.0) < 0.5 {
                    qp.upper[i] = v;
                    qp.lower[i] = v - rng.uniform(0.0, 2.0);
                    y[i] = m;
                } else {
                    qp.lower[i] = v;
                    qp.upper[i] = f64::INFINITY;
                    y[i] = -m;
                }
            }
            1 => {
                // weakly active
                qp.upper[i] = v;
                qp.lower[i] = f64::NEG_INFINITY;
            }
            2 => {
                qp.lower[i] = v - rng.uniform(0.01, 1.0);
                qp.upper[i] = v + rng.uniform(0.01, 1.0);
            }
            _ => {
                qp.lower[i] = f64::NEG_INFINITY;
                qp.upper[i] = v + rng.uniform(0.01, 1.0);
            }
        }
    }
    if duplicates {
        // The duplicated rows take the bounds of their originals.
        for i in (7..qp.rows).step_by(7) {
            qp.lower[i] = qp.lower[i - 1];
            qp.upper[i] = qp.upper[i - 1];
            y[i] = 0.0;
        }
    }
    for j in 0..NV {
        qp.g[j] = -(0..NV).map(|k| qp.h[j][k] * z_star[k]).sum::<f64>()
            - (0..qp.rows).map(|i| qp.c[i][j] * y[i]).sum::<f64>();
    }
    (qp, z_star)
}

/// A random QP: rows around a random interior point, a large gradient so
/// that many constraints bind.
fn random_problem(rng: &mut Rng) -> Qp {
    let mut qp = Qp {
        h: random_hessian(rng, 0.1),
        rows: 5 + rng.below(M - 5),
        ..Default::default()
    };
    let z0: [f64; NV] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
    let g_scale = [0.1, 3.0, 30.0][rng.below(3)];
    qp.g = std::array::from_fn(|_| g_scale * rng.uniform(-1.0, 1.0));
    for i in 0..qp.rows {
        qp.c[i] = std::array::from_fn(|_| rng.uniform(-1.0, 1.0));
        let v = dot(&qp.c[i], &z0);
        qp.lower[i] = if rng.uniform(0.0, 1.0) < 0.2 {
            f64::NEG_INFINITY
        } else {
            v - rng.uniform(0.0, 1.0)
        };
        qp.upper[i] = if rng.uniform(0.0, 1.0) < 0.2 {
            f64::INFINITY
        } else {
            v + rng.uniform(0.0, 1.0)
        };
    }
    qp
}

/// MPC QPs from a disturbed closed loop on the linear error model along a
/// figure-eight-like reference, with command, state and terminal bounds
/// that bind now and then.
fn mpc_problems(count: usize, state_bounds: bool) -> Vec<MpcQp> {
    let config = MpcConfig {
        state_bound: if state_bounds {
            [0.08, 0.06, 0.3]
        } else {
            [f64::INFINITY; 3]
        },
        terminal_bound: if state_bounds {
            [0.05, 0.04, 0.2]
        } else {
            [f64::INFINITY; 3]
        },
        ..MpcConfig::default()
    };
    let nlc = NlcConfig::default();
    let model = MpcModel::new(&config, &nlc, 0.02).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let mut rng = Rng(0x5eed_1234_abcd_0001);
    let mut out = Vec::new();
    let mut e: [f64; 3] = [0.05, -0.04, 0.1];
    for k in 0..count {
        let reference: [[f64; 2]; HORIZON] = std::array::from_fn(|i| {
            let t = (k + i) as f64 * 0.02;
            [0.3, (0.25 * t).sin()]
        });
        // The NLC law (4.44) with its saturation, so that u_nlc is realistic.
        let [v, w] = reference[0];
        let u_nlc = [
            (v * e[2].cos() - nlc.k_x * e[0]).clamp(-nlc.max_v_x, nlc.max_v_x),
            (w - nlc.k_y * v * e[1] - nlc.k_theta * e[2].sin())
                .clamp(-nlc.max_omega, nlc.max_omega),
        ];
        let sol = etna_control::mpc::solve(&model, &mut ws, &e, &u_nlc, &reference, None);
        out.push(ws.qp().clone());
        // Next error: the model's one-step prediction plus a disturbance,
        // with now and then a kick that makes the constraints bind.
        let kick = if k % 37 == 0 { 0.2 } else { 0.0 };
        e = [
            sol.predicted[0][0] + rng.uniform(-0.003, 0.003) + kick * 0.2,
            sol.predicted[0][1] + rng.uniform(-0.003, 0.003) - kick * 0.1,
            sol.predicted[0][2] + rng.uniform(-0.01, 0.01) + kick,
        ];
    }
    out
}

fn clarabel_settings(tol: f64) -> DefaultSettings<f64> {
    DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: tol,
        tol_gap_rel: tol,
        tol_feas: tol,
        max_iter: 300,
        ..DefaultSettings::default()
    }
}

/// clarabel's solution (z, y in the sign convention of `KktResidual`), or
/// None when it reports the problem infeasible; at tolerance 10⁻¹¹, or
/// 10⁻⁹ where it makes no more progress at 10⁻¹¹.
fn clarabel_solve(qp: &Qp) -> Option<([f64; NV], [f64; M])> {
    clarabel_solve_at(qp, 1e-11).unwrap_or_else(|| {
        clarabel_solve_at(qp, 1e-9).expect("clarabel: no progress at 1e-9 either")
    })
}

/// `None` when clarabel stops for lack of progress.
#[allow(clippy::type_complexity)]
fn clarabel_solve_at(qp: &Qp, tol: f64) -> Option<Option<([f64; NV], [f64; M])>> {
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..NV {
        for r in 0..=c {
            rowval.push(r);
            values.push(qp.h[r][c]);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(NV, NV, colptr, rowval, values);
    // Rows: equalities first (zero cone), then c z ≤ u and −c z ≤ −l.
    let mut a_rows: Vec<(Vec<f64>, f64, usize, f64)> = Vec::new(); // (row, b, qp row, sign)
    let mut equalities = 0;
    for i in 0..qp.rows {
        if qp.lower[i] == qp.upper[i] {
            a_rows.push((qp.c[i].to_vec(), qp.upper[i], i, 1.0));
            equalities += 1;
        }
    }
    for i in 0..qp.rows {
        if qp.lower[i] == qp.upper[i] {
            continue;
        }
        if qp.upper[i].is_finite() {
            a_rows.push((qp.c[i].to_vec(), qp.upper[i], i, 1.0));
        }
        if qp.lower[i].is_finite() {
            a_rows.push((qp.c[i].iter().map(|v| -v).collect(), -qp.lower[i], i, -1.0));
        }
    }
    let m = a_rows.len();
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..NV {
        for (r, row) in a_rows.iter().enumerate() {
            if row.0[c] != 0.0 {
                rowval.push(r);
                values.push(row.0[c]);
            }
        }
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(m, NV, colptr, rowval, values);
    let b: Vec<f64> = a_rows.iter().map(|r| r.1).collect();
    let mut cones = Vec::new();
    if equalities > 0 {
        cones.push(ZeroConeT(equalities));
    }
    if m > equalities {
        cones.push(NonnegativeConeT(m - equalities));
    }
    let mut solver = DefaultSolver::new(&p, &qp.g, &a, &b, &cones, clarabel_settings(tol)).unwrap();
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Some(None),
        SolverStatus::InsufficientProgress => return None,
        s => panic!("clarabel: {s:?}"),
    }
    let z: [f64; NV] = std::array::from_fn(|i| solver.solution.x[i]);
    let mut y = [0.0; M];
    for (k, row) in a_rows.iter().enumerate() {
        y[row.2] += row.3 * solver.solution.z[k];
    }
    Some(Some((z, y)))
}

/// OSQP's solution with polishing, or None when it reports infeasibility.
fn osqp_solve(qp: &Qp) -> Option<[f64; NV]> {
    let p: Vec<Vec<f64>> = qp.h.iter().map(|r| r.to_vec()).collect();
    let p = osqp::CscMatrix::from(&p).into_upper_tri();
    let a: Vec<Vec<f64>> = qp.c[..qp.rows].iter().map(|r| r.to_vec()).collect();
    let a = osqp::CscMatrix::from(&a);
    let clip = |v: f64| v.clamp(-1e30, 1e30);
    let l: Vec<f64> = qp.lower[..qp.rows].iter().map(|v| clip(*v)).collect();
    let u: Vec<f64> = qp.upper[..qp.rows].iter().map(|v| clip(*v)).collect();
    let settings = osqp::Settings::default()
        .verbose(false)
        .eps_abs(1e-9)
        .eps_rel(1e-9)
        .max_iter(200_000)
        .polish(true);
    let mut problem = osqp::Problem::new(p, &qp.g, a, &l, &u, &settings).unwrap();
    match problem.solve() {
        osqp::Status::Solved(s) | osqp::Status::SolvedInaccurate(s) => {
            Some(std::array::from_fn(|i| s.x()[i]))
        }
        osqp::Status::PrimalInfeasible(_) | osqp::Status::PrimalInfeasibleInaccurate(_) => None,
        other => panic!("osqp: {other:?}"),
    }
}

fn solve(qp: &Qp) -> (QpStatus, [f64; NV], [f64; M], usize) {
    let mut s = GoldfarbIdnani::<NV, M>::new(QpSettings::default());
    let o = s.solve(qp);
    (o.status, *s.solution(), *s.multipliers(), o.iterations)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

#[test]
fn finds_the_constructed_kkt_point_also_when_degenerate() {
    let mut rng = Rng(0x0123_4567_89ab_cdef);
    for case in 0..300 {
        let (qp, z_star) = known_kkt_problem(&mut rng, case % 2 == 1);
        let (status, z, y, _) = solve(&qp);
        assert_eq!(status, QpStatus::Optimal, "case {case}");
        let kkt = qp.kkt_residual(&z, &y);
        assert!(kkt.max() <= 1e-8, "case {case}: {kkt:?}");
        assert!(
            max_diff(&z, &z_star) <= 1e-8,
            "case {case}: {}",
            max_diff(&z, &z_star)
        );
    }
}

#[test]
fn agrees_with_clarabel_and_osqp_on_random_problems() {
    let mut rng = Rng(0xfeed_beef_0000_0042);
    let mut solved = 0;
    for case in 0..200 {
        let qp = random_problem(&mut rng);
        let (status, z, y, _) = solve(&qp);
        let reference = clarabel_solve(&qp);
        match reference {
            None => assert_eq!(status, QpStatus::Infeasible, "case {case}"),
            Some((zc, yc)) => {
                solved += 1;
                assert_eq!(status, QpStatus::Optimal, "case {case}");
                let kkt = qp.kkt_residual(&z, &y);
                assert!(kkt.max() <= 1e-8, "case {case}: {kkt:?}");
                assert!(
                    max_diff(&z, &zc) <= 1e-6,
                    "case {case}: z vs clarabel {}",
                    max_diff(&z, &zc)
                );
                assert!(
                    max_diff(&y, &yc) <= 1e-5,
                    "case {case}: y vs clarabel {}",
                    max_diff(&y, &yc)
                );
                // Exact: never worse than the interior point.
                assert!(qp.objective(&z) <= qp.objective(&zc) + 1e-9);
                if case % 4 == 0 {
                    let zo = osqp_solve(&qp).expect("osqp: feasible problem");
                    assert!(
                        max_diff(&z, &zo) <= 1e-5,
                        "case {case}: z vs osqp {}",
                        max_diff(&z, &zo)
                    );
                }
            }
        }
    }
    assert!(solved > 150, "only {solved} feasible problems");
}

#[test]
fn agrees_with_clarabel_and_osqp_on_mpc_problems() {
    let (mut active_seen, mut state_rows_seen) = (0, 0);
    for (bounds, count) in [(false, 120), (true, 120)] {
        for (k, qp) in mpc_problems(count, bounds).iter().enumerate() {
            let (status, z, y, _) = solve(qp);
            let Some((zc, _)) = clarabel_solve(qp) else {
                assert_eq!(status, QpStatus::Infeasible, "step {k}");
                continue;
            };
            assert_eq!(status, QpStatus::Optimal, "step {k}");
            let kkt = qp.kkt_residual(&z, &y);
            assert!(kkt.max() <= 1e-8, "step {k}: {kkt:?}");
            assert!(
                max_diff(&z, &zc) <= 1e-6,
                "step {k}: vs clarabel {}",
                max_diff(&z, &zc)
            );
            if y.iter().any(|v| *v != 0.0) {
                active_seen += 1;
            }
            if bounds && y[2 * HORIZON..qp.rows].iter().any(|v| *v != 0.0) {
                state_rows_seen += 1;
            }
            if k % 10 == 0 {
                let zo = osqp_solve(qp).expect("osqp: feasible problem");
                assert!(
                    max_diff(&z, &zo) <= 1e-5,
                    "step {k}: vs osqp {}",
                    max_diff(&z, &zo)
                );
            }
        }
    }
    eprintln!("MPC QPs: {active_seen} with active rows, {state_rows_seen} with state rows active");
    assert!(
        active_seen >= 10,
        "constraints bound in only {active_seen} MPC QPs"
    );
    assert!(
        state_rows_seen >= 3,
        "state rows bound in only {state_rows_seen} MPC QPs"
    );
}

#[test]
fn infeasible_problems_are_reported() {
    let base = Qp {
        h: std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 })),
        ..Default::default()
    };
    // z₀ + z₁ ≥ 2, z₀ ≤ 0.5, z₁ ≤ 0.5.
    let mut qp = base.clone();
    qp.rows = 3;
    qp.c[0][0] = 1.0;
    qp.c[0][1] = 1.0;
    qp.lower[0] = 2.0;
    qp.c[1][0] = 1.0;
    qp.upper[1] = 0.5;
    qp.c[2][1] = 1.0;
    qp.upper[2] = 0.5;
    assert_eq!(solve(&qp).0, QpStatus::Infeasible);
    assert!(clarabel_solve(&qp).is_none());
    assert!(osqp_solve(&qp).is_none());
    // The same row twice with disjoint intervals.
    let mut qp = base.clone();
    qp.rows = 2;
    qp.c[0][3] = 2.0;
    qp.c[1][3] = 2.0;
    qp.upper[0] = -1.0;
    qp.lower[1] = 1.0;
    assert_eq!(solve(&qp).0, QpStatus::Infeasible);
    // l > u, and a zero row with 0 ∉ [l, u].
    let mut qp = base.clone();
    qp.rows = 1;
    qp.c[0][0] = 1.0;
    qp.lower[0] = 1.0;
    qp.upper[0] = 0.0;
    assert_eq!(solve(&qp).0, QpStatus::Infeasible);
    let mut qp = base.clone();
    qp.rows = 1;
    qp.lower[0] = 0.1;
    assert_eq!(solve(&qp).0, QpStatus::Infeasible);
    // Random infeasible: Σ z ≤ −1 with all z ≥ 0, among feasible rows.
    let mut rng = Rng(77);
    for _ in 0..20 {
        let mut qp = random_problem(&mut rng);
        qp.rows = qp.rows.min(M - NV - 1);
        let r0 = qp.rows;
        qp.c[r0] = [1.0; NV];
        qp.upper[r0] = -1.0;
        qp.lower[r0] = f64::NEG_INFINITY;
        for j in 0..NV {
            qp.c[r0 + 1 + j] = [0.0; NV];
            qp.c[r0 + 1 + j][j] = 1.0;
            qp.lower[r0 + 1 + j] = 0.0;
            qp.upper[r0 + 1 + j] = f64::INFINITY;
        }
        qp.rows = r0 + 1 + NV;
        assert_eq!(solve(&qp).0, QpStatus::Infeasible);
    }
}

#[test]
fn equalities_and_the_unconstrained_case() {
    let mut rng = Rng(99);
    let mut qp = random_problem(&mut rng);
    qp.rows = 0;
    let (status, z, y, iterations) = solve(&qp);
    assert_eq!((status, iterations), (QpStatus::Optimal, 0));
    let kkt = qp.kkt_residual(&z, &y);
    assert!(kkt.stationarity <= 1e-10, "{kkt:?}");
    // Pin five coordinates by equality rows l = u.
    qp.rows = 5;
    for i in 0..5 {
        qp.c[i] = [0.0; NV];
        qp.c[i][3 * i] = 1.0;
        qp.lower[i] = 0.25 * i as f64;
        qp.upper[i] = 0.25 * i as f64;
    }
    let (status, z, y, _) = solve(&qp);
    assert_eq!(status, QpStatus::Optimal);
    for i in 0..5 {
        assert!((z[3 * i] - 0.25 * i as f64).abs() <= 1e-12);
    }
    assert!(qp.kkt_residual(&z, &y).max() <= 1e-9);
    let (zc, _) = clarabel_solve(&qp).unwrap();
    assert!(max_diff(&z, &zc) <= 1e-6);
}

#[test]
fn a_non_convex_hessian_is_refused() {
    let mut qp = Qp::default();
    for i in 0..NV {
        qp.h[i][i] = 1.0;
    }
    qp.h[4][4] = -1.0;
    assert_eq!(solve(&qp).0, QpStatus::InvalidProblem);
}
