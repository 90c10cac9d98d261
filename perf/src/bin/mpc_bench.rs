//! Solve time of the MPC QP (§4.2.1, (4.53)–(4.57) condensed to 20
//! variables) by the controller's exact dual active-set solver
//! (Goldfarb–Idnani, `shared/control/src/mpc/goldfarb_idnani.rs`), beside
//! clarabel (interior point) and OSQP (ADMM with polishing) on the same QPs
//! in the same run, and the full MPC cycle (discretisation, DARE,
//! condensing, solve).
//!
//! ```text
//! mpc_bench [--json] [--smoke] [--quick]
//! ```
//! The QPs come from closed loops of NLC + MPC on the unicycle (4.33)
//! along the 6 m × 3 m figure-of-eight at 0.3 m/s, 50 Hz, disturbed by a
//! sideways drift (a slope), 5 % longitudinal slip and pose noise: once
//! with the thesis' constraint set (command limits only) and once with state
//! and terminal boxes that bind now and then. Each call is timed alone;
//! the reference solvers get their data as CSC values prepared outside the
//! timed region and are updated in place (same sparsity, warm start for
//! OSQP), as one would run them in a loop. Cycles: 3000 (full), 1000
//! (--quick), 100 (--smoke); the QP sequence is solved 5 / 2 / 1 times.

use clap::Parser;
use clarabel::algebra::CscMatrix as ClarabelCsc;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT::NonnegativeConeT,
};
use etna_control::mpc::{
    self, GoldfarbIdnani, MpcConfig, MpcModel, MpcQp, MpcWorkspace, QpSettings, QpStatus,
    TerminalCost, HORIZON, MAX_ROWS, N_VARIABLES,
};
use etna_control::trajectory::{FigureEight, FigureEightConfig, PlatformTrajectory};
use etna_control::{KanayamaNlc, NlcConfig};
use etna_perf::bench_line::emit;
use serde_json::{json, Value};
use std::borrow::Cow;
use std::hint::black_box;
use std::time::Instant;

/// p99 budget of one MPC QP solve, µs (issue #12).
const BUDGET_QP_P99_US: f64 = 100.0;
/// Exactness demanded of the controller's solver: max-norm KKT residual.
const KKT_EXACT: f64 = 1e-8;
const DT: f64 = 0.02;

#[derive(Parser, Debug)]
#[command(
    about = "MPC QP: exact dual active set vs clarabel vs OSQP, and the full MPC cycle",
    after_help = "Closed-loop cycles: 3000 (full), 1000 (--quick), 100 (--smoke)."
)]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
}

/// Deterministic uniform numbers in [lo, hi) (xorshift64*).
struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (x as f64 / (1u64 << 53) as f64)
    }
}

/// The inputs of one MPC cycle, to replay the full cycle.
#[derive(Clone, Copy)]
struct CycleInput {
    error: [f64; 3],
    u_nlc: [f64; 2],
    reference: [[f64; 2]; HORIZON],
}

/// One constraint set of the closed loops.
struct Scenario {
    name: &'static str,
    label: &'static str,
    config: MpcConfig,
}

/// Runs the closed loop and records every cycle's inputs and QP.
fn closed_loop(
    config: &MpcConfig,
    cycles: usize,
) -> Result<(Vec<CycleInput>, Vec<MpcQp>, f64), String> {
    let nlc_config = NlcConfig::default();
    let nlc = KanayamaNlc::new(&nlc_config).map_err(|e| e.to_string())?;
    let model = MpcModel::new(config, &nlc_config, DT).map_err(|e| e.to_string())?;
    let mut ws = MpcWorkspace::new(&model);
    let eight = FigureEight::new(&FigureEightConfig::default()).map_err(|e| e.to_string())?;
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let s0 = eight.sample(0.0);
    let mut pose = [s0.x + 0.1, s0.y - 0.1, s0.theta + 0.1];
    let (mut inputs, mut qps) = (Vec::with_capacity(cycles), Vec::with_capacity(cycles));
    let mut sq = 0.0;
    for k in 0..cycles {
        let t = (k as f64 * DT) % eight.duration();
        let r = eight.sample(t);
        let measured = [
            pose[0] + rng.uniform(-0.002, 0.002),
            pose[1] + rng.uniform(-0.002, 0.002),
            pose[2] + rng.uniform(-0.005, 0.005),
        ];
        let out = nlc.step(&measured, &r);
        let reference: [[f64; 2]; HORIZON] = std::array::from_fn(|i| {
            let ri = eight.sample(t + i as f64 * DT);
            [ri.v, ri.omega]
        });
        let sol = mpc::solve(&model, &mut ws, &out.error, &out.u, &reference, None);
        inputs.push(CycleInput {
            error: out.error,
            u_nlc: out.u,
            reference,
        });
        qps.push(ws.qp().clone());
        sq += out.error[0] * out.error[0] + out.error[1] * out.error[1];
        // Unicycle with 3 % slip, and a 1.5 cm/s sideways drift (slope).
        let [v, w] = sol.u_cmd;
        let v = 0.97 * v;
        let th = pose[2] + 0.5 * w * DT;
        pose[0] += v * DT * th.cos();
        pose[1] += v * DT * th.sin() - 0.015 * DT;
        pose[2] += w * DT;
    }
    Ok((inputs, qps, (sq / cycles as f64).sqrt()))
}

struct Timing {
    p50: f64,
    p99: f64,
    max: f64,
}

fn percentiles(mut us: Vec<f64>) -> Timing {
    us.sort_by(f64::total_cmp);
    let at = |p: f64| etna_perf::call_times::percentile(&us, p);
    Timing {
        p50: at(0.5),
        p99: at(0.99),
        max: at(1.0),
    }
}

/// What one solver did on the QP sequence.
struct SolverRun {
    timing: Timing,
    /// Largest KKT residual over the sequence.
    kkt_max: f64,
    /// Largest |z − z_ours| over the sequence.
    deviation_max: f64,
    iterations_mean: f64,
    /// Solves that ended neither optimal nor infeasible.
    failures: usize,
    /// Solves that reported the QP infeasible.
    infeasible: usize,
    /// QPs with at least one active constraint at the solution.
    with_active: usize,
}

fn dense_csc_upper(h: &[[f64; N_VARIABLES]; N_VARIABLES]) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..N_VARIABLES {
        for (r, row) in h.iter().enumerate().take(c + 1) {
            rowval.push(r);
            values.push(row[c]);
        }
        colptr.push(rowval.len());
    }
    (colptr, rowval, values)
}

/// The rows as CSC, structurally dense; `stack` gives [C; −C] (clarabel's
/// one-sided form).
fn dense_csc_rows(qp: &MpcQp, stack: bool) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let m = qp.rows;
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..N_VARIABLES {
        for r in 0..m {
            rowval.push(r);
            values.push(qp.c[r][c]);
        }
        if stack {
            for r in 0..m {
                rowval.push(m + r);
                values.push(-qp.c[r][c]);
            }
        }
        colptr.push(rowval.len());
    }
    (colptr, rowval, values)
}

fn run_ours(qps: &[MpcQp], reps: usize) -> (SolverRun, Vec<[f64; N_VARIABLES]>) {
    let mut solver = GoldfarbIdnani::<N_VARIABLES, MAX_ROWS>::new(QpSettings::default());
    let mut us = Vec::with_capacity(qps.len() * reps);
    let mut solutions = vec![[0.0; N_VARIABLES]; qps.len()];
    let (mut kkt_max, mut iterations, mut failures, mut with_active) = (0.0f64, 0usize, 0, 0);
    let mut infeasible = 0;
    for rep in 0..reps {
        for (k, qp) in qps.iter().enumerate() {
            let t0 = Instant::now();
            let o = solver.solve(black_box(qp));
            us.push(t0.elapsed().as_secs_f64() * 1e6);
            if rep == 0 {
                match o.status {
                    QpStatus::Optimal => {
                        let r = qp
                            .kkt_residual(solver.solution(), solver.multipliers())
                            .max();
                        kkt_max = kkt_max.max(r);
                    }
                    QpStatus::Infeasible => infeasible += 1,
                    _ => failures += 1,
                }
                iterations += o.iterations;
                with_active += usize::from(o.active > 0);
                solutions[k] = *solver.solution();
            }
        }
    }
    (
        SolverRun {
            timing: percentiles(us),
            kkt_max,
            deviation_max: 0.0,
            iterations_mean: iterations as f64 / qps.len() as f64,
            failures,
            infeasible,
            with_active,
        },
        solutions,
    )
}

fn run_clarabel(
    qps: &[MpcQp],
    reps: usize,
    ours: &[[f64; N_VARIABLES]],
) -> Result<SolverRun, String> {
    let first = &qps[0];
    let m = first.rows;
    let (pc, pr, pv) = dense_csc_upper(&first.h);
    let (ac, ar, av) = dense_csc_rows(first, true);
    let b = |qp: &MpcQp| -> Vec<f64> {
        qp.upper[..m]
            .iter()
            .copied()
            .chain(qp.lower[..m].iter().map(|v| -v))
            .collect()
    };
    let settings = DefaultSettings::<f64> {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        ..DefaultSettings::default()
    };
    let p = ClarabelCsc::new(N_VARIABLES, N_VARIABLES, pc, pr, pv);
    let a = ClarabelCsc::new(2 * m, N_VARIABLES, ac, ar, av);
    let mut solver = DefaultSolver::new(
        &p,
        &first.g,
        &a,
        &b(first),
        &[NonnegativeConeT(2 * m)],
        settings,
    )
    .map_err(|e| format!("clarabel setup: {e:?}"))?;
    // Values prepared outside the timed region.
    type Values = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
    let data: Vec<Values> = qps
        .iter()
        .map(|qp| {
            (
                dense_csc_upper(&qp.h).2,
                qp.g.to_vec(),
                dense_csc_rows(qp, true).2,
                b(qp),
            )
        })
        .collect();
    let mut us = Vec::with_capacity(qps.len() * reps);
    let (mut kkt_max, mut dev_max, mut iterations, mut failures) = (0.0f64, 0.0f64, 0usize, 0);
    let mut infeasible = 0;
    for rep in 0..reps {
        for (k, qp) in qps.iter().enumerate() {
            if qp.rows != m {
                return Err("clarabel: the row count changed along the sequence".into());
            }
            let (pv, gv, av, bv) = &data[k];
            let t0 = Instant::now();
            solver
                .update_data(pv, gv, av, bv)
                .map_err(|e| format!("clarabel update: {e:?}"))?;
            solver.solve();
            us.push(t0.elapsed().as_secs_f64() * 1e6);
            if rep == 0 {
                let s = &solver.solution;
                match s.status {
                    SolverStatus::Solved | SolverStatus::AlmostSolved => {
                        let z: [f64; N_VARIABLES] = std::array::from_fn(|i| s.x[i]);
                        let y: [f64; MAX_ROWS] =
                            std::array::from_fn(|i| if i < m { s.z[i] - s.z[m + i] } else { 0.0 });
                        kkt_max = kkt_max.max(qp.kkt_residual(&z, &y).max());
                        dev_max = dev_max.max(max_diff(&z, &ours[k]));
                    }
                    SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                        infeasible += 1
                    }
                    _ => failures += 1,
                }
                iterations += s.iterations as usize;
            }
        }
    }
    Ok(SolverRun {
        timing: percentiles(us),
        kkt_max,
        deviation_max: dev_max,
        iterations_mean: iterations as f64 / qps.len() as f64,
        failures,
        infeasible,
        with_active: 0,
    })
}

fn run_osqp(qps: &[MpcQp], reps: usize, ours: &[[f64; N_VARIABLES]]) -> Result<SolverRun, String> {
    let first = &qps[0];
    let m = first.rows;
    let (pc, pr, pv) = dense_csc_upper(&first.h);
    let (ac, ar, av) = dense_csc_rows(first, false);
    let p = osqp::CscMatrix {
        nrows: N_VARIABLES,
        ncols: N_VARIABLES,
        indptr: Cow::Owned(pc.clone()),
        indices: Cow::Owned(pr.clone()),
        data: Cow::Owned(pv),
    };
    let a = osqp::CscMatrix {
        nrows: m,
        ncols: N_VARIABLES,
        indptr: Cow::Owned(ac.clone()),
        indices: Cow::Owned(ar.clone()),
        data: Cow::Owned(av),
    };
    let settings = osqp::Settings::default()
        .verbose(false)
        .eps_abs(1e-8)
        .eps_rel(1e-8)
        .max_iter(20_000)
        .polish(true)
        .warm_start(true);
    let mut problem = osqp::Problem::new(
        p,
        &first.g,
        a,
        &first.lower[..m],
        &first.upper[..m],
        &settings,
    )
    .map_err(|e| format!("osqp setup: {e:?}"))?;
    let data: Vec<(Vec<f64>, Vec<f64>)> = qps
        .iter()
        .map(|qp| (dense_csc_upper(&qp.h).2, dense_csc_rows(qp, false).2))
        .collect();
    let mut us = Vec::with_capacity(qps.len() * reps);
    let (mut kkt_max, mut dev_max, mut iterations, mut failures) = (0.0f64, 0.0f64, 0usize, 0);
    let mut infeasible = 0;
    for rep in 0..reps {
        for (k, qp) in qps.iter().enumerate() {
            let (pv, av) = &data[k];
            let pm = osqp::CscMatrix {
                nrows: N_VARIABLES,
                ncols: N_VARIABLES,
                indptr: Cow::Borrowed(&pc),
                indices: Cow::Borrowed(&pr),
                data: Cow::Borrowed(pv),
            };
            let am = osqp::CscMatrix {
                nrows: m,
                ncols: N_VARIABLES,
                indptr: Cow::Borrowed(&ac),
                indices: Cow::Borrowed(&ar),
                data: Cow::Borrowed(av),
            };
            let t0 = Instant::now();
            problem.update_P_A(pm, am);
            problem.update_lin_cost(&qp.g);
            problem.update_bounds(&qp.lower[..m], &qp.upper[..m]);
            let status = problem.solve();
            let elapsed = t0.elapsed().as_secs_f64() * 1e6;
            us.push(elapsed);
            if rep == 0 {
                iterations += status.iter() as usize;
                match status {
                    osqp::Status::Solved(s) => {
                        let z: [f64; N_VARIABLES] = std::array::from_fn(|i| s.x()[i]);
                        let y: [f64; MAX_ROWS] =
                            std::array::from_fn(|i| if i < m { s.y()[i] } else { 0.0 });
                        kkt_max = kkt_max.max(qp.kkt_residual(&z, &y).max());
                        dev_max = dev_max.max(max_diff(&z, &ours[k]));
                    }
                    osqp::Status::PrimalInfeasible(_)
                    | osqp::Status::PrimalInfeasibleInaccurate(_) => infeasible += 1,
                    _ => failures += 1,
                }
            }
        }
    }
    Ok(SolverRun {
        timing: percentiles(us),
        kkt_max,
        deviation_max: dev_max,
        iterations_mean: iterations as f64 / qps.len() as f64,
        failures,
        infeasible,
        with_active: 0,
    })
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
}

/// The full MPC cycle (`mpc::solve`) and its first half (`mpc::prepare`:
/// discretisation, DARE, condensing) over the recorded inputs.
fn run_cycle(
    config: &MpcConfig,
    inputs: &[CycleInput],
    reps: usize,
) -> Result<(Timing, Timing), String> {
    let model = MpcModel::new(config, &NlcConfig::default(), DT).map_err(|e| e.to_string())?;
    let mut ws = MpcWorkspace::new(&model);
    let (mut full, mut prep) = (Vec::new(), Vec::new());
    for _ in 0..reps {
        for i in inputs {
            let t0 = Instant::now();
            let s = mpc::solve(
                &model,
                &mut ws,
                black_box(&i.error),
                &i.u_nlc,
                &i.reference,
                None,
            );
            full.push(t0.elapsed().as_secs_f64() * 1e6);
            black_box(s.u_mpc);
            let t0 = Instant::now();
            let ok = mpc::prepare(
                &model,
                &mut ws,
                black_box(&i.error),
                &i.u_nlc,
                &i.reference,
                None,
            );
            prep.push(t0.elapsed().as_secs_f64() * 1e6);
            black_box(ok);
        }
    }
    Ok((percentiles(full), percentiles(prep)))
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let cycles = args.mode.pick(3000, 1000, 100);
    let reps = args.mode.pick(5, 2, 1);
    let scenarios = [
        Scenario {
            name: "commands",
            label: "𝒰 only: u_nlc + u_mpc within ±0.6 m/s, ±1 rad/s (thesis)",
            config: MpcConfig::default(),
        },
        Scenario {
            name: "boxes",
            label: "𝒰 + 𝒳 abs(ξ̃) ≤ (0.15 m, 0.08 m, 0.3) + 𝒳_f (0.12 m, 0.06 m, 0.25)",
            config: MpcConfig {
                state_bound: [0.15, 0.08, 0.3],
                terminal_bound: [0.12, 0.06, 0.25],
                ..MpcConfig::default()
            },
        },
    ];
    let mut md = format!(
        "MPC QP (4.53)–(4.57) condensed: {N_VARIABLES} variables, N = {HORIZON}, Q = I, R = 10 I, P from the DARE per cycle. \
         QPs of a {cycles}-cycle closed loop (NLC + MPC, unicycle, figure-of-eight at 0.3 m/s, 50 Hz, slip, drift, noise), \
         solved {reps}× each, every call timed alone. Ours: Goldfarb–Idnani dual active set (exact, cold start from −H⁻¹g). \
         clarabel 0.11: interior point, tolerances 1e-10, data updated in place. OSQP 0.6: ADMM, eps 1e-8, polish, warm start, data updated in place.\n\n\
         | constraints | solver | p50 µs | p99 µs | max µs | p99 / ours | iterations (mean) | max KKT residual | max abs(z − z_ours) | infeasible | failures |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    let mut budgets = Vec::new();
    let mut rows_json = Vec::new();
    let mut ok = true;
    for sc in &scenarios {
        let (inputs, qps, rmse) = match closed_loop(&sc.config, cycles) {
            Ok(v) => v,
            Err(e) => {
                eprintln!("mpc_bench: {e}");
                return std::process::ExitCode::FAILURE;
            }
        };
        let (ours, solutions) = run_ours(&qps, reps);
        let active = ours.with_active;
        let clarabel = run_clarabel(&qps, reps, &solutions);
        let osqp = run_osqp(&qps, reps, &solutions);
        let (clarabel, osqp) = match (clarabel, osqp) {
            (Ok(c), Ok(o)) => (c, o),
            (Err(e), _) | (_, Err(e)) => {
                eprintln!("mpc_bench: {e}");
                return std::process::ExitCode::FAILURE;
            }
        };
        let exact = ours.kkt_max <= KKT_EXACT && ours.failures == 0;
        ok &= exact && ours.timing.p50 > 0.0;
        for (solver, r) in [
            ("ours (Goldfarb–Idnani)", &ours),
            ("clarabel", &clarabel),
            ("OSQP", &osqp),
        ] {
            md.push_str(&format!(
                "| {} | {solver} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1e} | {:.1e} | {} | {} |\n",
                sc.name,
                r.timing.p50,
                r.timing.p99,
                r.timing.max,
                r.timing.p99 / ours.timing.p99,
                r.iterations_mean,
                r.kkt_max,
                r.deviation_max,
                r.infeasible,
                r.failures
            ));
            rows_json.push(json!({
                "constraints": sc.name, "solver": solver,
                "p50_us": r.timing.p50, "p99_us": r.timing.p99, "max_us": r.timing.max,
                "p99_ratio_to_ours": r.timing.p99 / ours.timing.p99,
                "iterations_mean": r.iterations_mean, "kkt_max": r.kkt_max,
                "deviation_max": r.deviation_max, "infeasible": r.infeasible, "failures": r.failures,
            }));
        }
        md.push_str(&format!(
            "| {} | ({}: {active} of {} QPs with active constraints, tracking RMSE {rmse:.3} m) | | | | | | | | | |\n",
            sc.name,
            sc.label,
            qps.len()
        ));
        budgets.push(json!({
            "what": format!("MPC QP p99 µs ({}), exact dual active set", sc.name),
            "value": ours.timing.p99,
            "budget": format!("≤ {BUDGET_QP_P99_US}"),
            "met": ours.timing.p99 <= BUDGET_QP_P99_US,
        }));
        budgets.push(json!({
            "what": format!("MPC QP max KKT residual ({}), exact dual active set", sc.name),
            "value": ours.kkt_max,
            "budget": format!("≤ {KKT_EXACT:e}"),
            "met": exact,
        }));

        let mut cycle_md = String::new();
        for (tc, tc_name) in [
            (TerminalCost::DarePerCycle, "DARE per cycle"),
            (TerminalCost::DareNominal, "DARE once (nominal)"),
        ] {
            let config = MpcConfig {
                terminal_cost: tc,
                ..sc.config
            };
            match run_cycle(&config, &inputs, reps) {
                Ok((full, prep)) => {
                    cycle_md.push_str(&format!(
                        "| {} | {tc_name} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} |\n",
                        sc.name,
                        prep.p50,
                        prep.p99,
                        full.p50,
                        full.p99,
                        full.p99 / ours.timing.p99
                    ));
                    rows_json.push(json!({
                        "constraints": sc.name, "cycle": tc_name,
                        "prepare_p50_us": prep.p50, "prepare_p99_us": prep.p99,
                        "cycle_p50_us": full.p50, "cycle_p99_us": full.p99,
                        "cycle_p99_ratio_to_qp_p99": full.p99 / ours.timing.p99,
                    }));
                }
                Err(e) => {
                    eprintln!("mpc_bench: {e}");
                    return std::process::ExitCode::FAILURE;
                }
            }
        }
        rows_json.push(json!({"constraints": sc.name, "cycle_table": cycle_md}));
    }
    md.push_str(
        "\nFull MPC cycle (`mpc::solve`: ZOH by the 5×5 Padé exponential per horizon step, DARE, condensing, QP solve) \
         and its first half (`mpc::prepare`), over the same closed-loop inputs:\n\n\
         | constraints | terminal cost | prepare p50 µs | prepare p99 µs | cycle p50 µs | cycle p99 µs | cycle p99 / QP p99 |\n|---|---|---|---|---|---|---|\n",
    );
    for r in &rows_json {
        if let Some(t) = r.get("cycle_table").and_then(Value::as_str) {
            md.push_str(t);
        }
    }
    md.push_str(&format!(
        "\nBudget: MPC QP p99 ≤ {BUDGET_QP_P99_US} µs; the controller's solver must be exact (KKT residual ≤ {KKT_EXACT:e}). \
         The cycle allocates nothing (shared/control/tests/mpc_no_allocation.rs).\n"
    ));
    let rows_json: Vec<Value> = rows_json
        .into_iter()
        .filter(|r| r.get("cycle_table").is_none())
        .collect();
    let v = json!({
        "bench": "mpc",
        "title": "MPC QP (§4.2.1): exact dual active set vs clarabel vs OSQP",
        "smoke": args.mode.smoke,
        "cycles": cycles,
        "repetitions": reps,
        "rows": rows_json,
        "budgets": budgets,
        "markdown": md,
    });
    emit(&v, args.mode.json);
    if ok {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!(
            "mpc_bench: the controller's QP solver was not exact (or timed nothing) on some QP"
        );
        std::process::ExitCode::FAILURE
    }
}
