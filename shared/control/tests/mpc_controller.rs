//! The MPC of §4.2.1 end to end: the condensed QP against the uncondensed
//! formulation (4.53)–(4.57) solved by clarabel with the states as
//! variables, the NN offset of (4.54) against a disturbed simulation of the
//! LPV model, constraint handling (infeasible 𝒳 → NLC alone), the
//! standstill fallback of the DARE, bad input, and closed loops on the
//! unicycle in which the MPC (and the LB-MPC with the true residual) lower
//! the tracking error of the NLC.

// Dense matrix code: explicit indices read like the equations.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT::{NonnegativeConeT, ZeroConeT},
};
use etna_control::mpc::{
    predict_without_mpc, solve, MpcConfig, MpcModel, MpcSolution, MpcStatus, MpcWorkspace, HORIZON,
};
use etna_control::trajectory::{FigureEight, FigureEightConfig, PlatformTrajectory};
use etna_control::{KanayamaNlc, NlcConfig};

const DT: f64 = 0.02;

fn figure_eight_reference(k: usize) -> [[f64; 2]; HORIZON] {
    std::array::from_fn(|i| {
        let t = (k + i) as f64 * DT;
        [0.3, 0.8 * (0.3 * t).sin()]
    })
}

/// (4.53)–(4.57) with the predicted states as variables: w = (u_0..u_{N−1},
/// ξ̂_1..ξ̂_N); the dynamics (4.54) with the offsets as equality rows. A_d,
/// B_d and P are the model's (tested on their own in the unit tests).
fn uncondensed_reference(
    nlc: &NlcConfig,
    config: &MpcConfig,
    ws: &MpcWorkspace,
    e0: [f64; 3],
    u_nlc: [f64; 2],
    reference: &[[f64; 2]; HORIZON],
    offset: &[[f64; 3]; HORIZON],
) -> Option<Vec<f64>> {
    let n = 2 * HORIZON + 3 * HORIZON;
    let ui = |i: usize| 2 * i; // u_i
    let yi = |i: usize| 2 * HORIZON + 3 * (i - 1); // ξ̂_i, i = 1..N
    let pred = ws.prediction();
    let mut p = vec![vec![0.0; n]; n];
    for i in 0..HORIZON {
        for a in 0..2 {
            for b in 0..2 {
                p[ui(i) + a][ui(i) + b] = 2.0 * config.r[a][b];
            }
        }
        let w = if i + 1 == HORIZON {
            pred.terminal_cost
        } else {
            config.q
        };
        for a in 0..3 {
            for b in 0..3 {
                p[yi(i + 1) + a][yi(i + 1) + b] = 2.0 * w[a][b];
            }
        }
    }
    let mut eq: Vec<(Vec<f64>, f64)> = Vec::new();
    for i in 0..HORIZON {
        let s = &pred.systems[i];
        let prev_e = if i == 0 { [0.0; 3] } else { offset[i - 1] };
        for a in 0..3 {
            let mut row = vec![0.0; n];
            row[yi(i + 1) + a] = 1.0;
            for b in 0..2 {
                row[ui(i) + b] = -s.b[a][b];
            }
            // ξ̂_{i+1} = A (ξ̂_i − E_i) + B u_i + E_{i+1}.
            let mut rhs = offset[i][a] - (0..3).map(|k| s.a[a][k] * prev_e[k]).sum::<f64>();
            if i == 0 {
                rhs += (0..3).map(|k| s.a[a][k] * e0[k]).sum::<f64>();
            } else {
                for k in 0..3 {
                    row[yi(i) + k] = -s.a[a][k];
                }
            }
            eq.push((row, rhs));
        }
    }
    // Inequalities row · w ≤ b.
    let mut ineq: Vec<(Vec<f64>, f64)> = Vec::new();
    let lim = [nlc.max_v_x, nlc.max_omega];
    for i in 0..HORIZON {
        let [v, om] = reference[i];
        for a in 0..2 {
            let mut row = vec![0.0; n];
            row[ui(i) + a] = 1.0;
            // u_nlc: measured at i = 0, else (4.44) linearised by hand.
            let constant = if i == 0 {
                u_nlc[a]
            } else if a == 0 {
                row[yi(i)] = -nlc.k_x;
                v
            } else {
                row[yi(i) + 1] = -nlc.k_y * v;
                row[yi(i) + 2] = -nlc.k_theta;
                om
            };
            ineq.push((row.clone(), lim[a] - constant));
            ineq.push((row.iter().map(|x| -x).collect(), lim[a] + constant));
        }
    }
    for i in 1..=HORIZON {
        for a in 0..3 {
            let mut b = config.state_bound[a];
            if i == HORIZON {
                b = b.min(config.terminal_bound[a]);
            }
            if b.is_finite() {
                let mut row = vec![0.0; n];
                row[yi(i) + a] = 1.0;
                ineq.push((row.clone(), b));
                row[yi(i) + a] = -1.0;
                ineq.push((row, b));
            }
        }
    }
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..n {
        for r in 0..=c {
            if p[r][c] != 0.0 {
                rowval.push(r);
                values.push(p[r][c]);
            }
        }
        colptr.push(rowval.len());
    }
    let pm = CscMatrix::new(n, n, colptr, rowval, values);
    let rows: Vec<&(Vec<f64>, f64)> = eq.iter().chain(&ineq).collect();
    let (mut colptr, mut rowval, mut values) = (vec![0], vec![], vec![]);
    for c in 0..n {
        for (r, row) in rows.iter().enumerate() {
            if row.0[c] != 0.0 {
                rowval.push(r);
                values.push(row.0[c]);
            }
        }
        colptr.push(rowval.len());
    }
    let am = CscMatrix::new(rows.len(), n, colptr, rowval, values);
    let b: Vec<f64> = rows.iter().map(|r| r.1).collect();
    let settings = DefaultSettings::<f64> {
        verbose: false,
        tol_gap_abs: 1e-10,
        tol_gap_rel: 1e-10,
        tol_feas: 1e-10,
        ..DefaultSettings::default()
    };
    let cones = [ZeroConeT(eq.len()), NonnegativeConeT(ineq.len())];
    let q = vec![0.0; n];
    let mut solver = DefaultSolver::new(&pm, &q, &am, &b, &cones, settings).unwrap();
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(solver.solution.x.clone()),
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => None,
        s => panic!("clarabel: {s:?}"),
    }
}

#[test]
fn condensed_qp_matches_the_uncondensed_formulation() {
    let nlc = NlcConfig::default();
    let (mut state_rows_bound, mut infeasible) = (0, 0);
    for (bounded, with_offset) in [(false, false), (true, false), (false, true), (true, true)] {
        let config = MpcConfig {
            state_bound: if bounded {
                [0.2, 0.15, 0.5]
            } else {
                [f64::INFINITY; 3]
            },
            terminal_bound: if bounded {
                [0.14, 0.1, f64::INFINITY]
            } else {
                [f64::INFINITY; 3]
            },
            ..MpcConfig::default()
        };
        let model = MpcModel::new(&config, &nlc, DT).unwrap();
        let mut ws = MpcWorkspace::new(&model);
        let offset: [[f64; 3]; HORIZON] = std::array::from_fn(|i| {
            let s = if with_offset { 1.0 } else { 0.0 };
            [
                s * 0.004 * (i + 1) as f64,
                -s * 0.003 * (i + 1) as f64,
                s * 0.01,
            ]
        });
        for (k, e0) in [
            [0.15, 0.1, 0.3],
            [-0.05, -0.08, -0.6],
            [0.01, 0.0, 0.02],
            [0.1, 0.12, -0.2],
        ]
        .into_iter()
        .enumerate()
        {
            let reference = figure_eight_reference(40 * k);
            // An NLC output near the yaw-rate limit, so that the command rows bind.
            let u_nlc = [0.3, 0.95];
            let sol = solve(&model, &mut ws, &e0, &u_nlc, &reference, Some(&offset));
            let w = uncondensed_reference(&nlc, &config, &ws, e0, u_nlc, &reference, &offset);
            let Some(w) = w else {
                assert_eq!(
                    sol.status,
                    MpcStatus::Infeasible,
                    "{bounded} {with_offset} {k}"
                );
                infeasible += 1;
                continue;
            };
            assert_eq!(
                sol.status,
                MpcStatus::Optimal,
                "{bounded} {with_offset} {k}"
            );
            assert!(sol.kkt_residual <= 1e-8, "{}", sol.kkt_residual);
            for i in 0..HORIZON {
                for a in 0..2 {
                    let d = (sol.u_sequence[i][a] - w[2 * i + a]).abs();
                    assert!(
                        d <= 1e-6,
                        "{bounded} {with_offset} {k}: u[{i}][{a}] off by {d}"
                    );
                }
                for a in 0..3 {
                    let y = w[2 * HORIZON + 3 * i + a];
                    let d = (sol.predicted_with_offset[i][a] - y).abs();
                    assert!(d <= 1e-6, "ξ̂[{i}][{a}] off by {d}");
                    let d = (sol.predicted[i][a] + offset[i][a] - y).abs();
                    assert!(d <= 1e-6, "nominal ξ̂[{i}][{a}] off by {d}");
                }
            }
            // Rows 2N.. of the condensed QP are the state rows.
            let rows = ws.qp().rows;
            if ws.solver().multipliers()[2 * HORIZON..rows]
                .iter()
                .any(|y| *y != 0.0)
            {
                state_rows_bound += 1;
            }
        }
    }
    eprintln!("bounded cases: {state_rows_bound} with state rows active, {infeasible} infeasible");
    assert!(
        state_rows_bound >= 2,
        "state bounds bound in {state_rows_bound} cases"
    );
    assert!(infeasible <= 4, "{infeasible} infeasible cases");
}

#[test]
fn offsets_reproduce_a_disturbed_lpv_model() {
    // Per-step residuals d_i of the true system; the cumulative offsets
    // E_{i+1} = A_d,i E_i + d_i are what the NN is trained to predict.
    let nlc = NlcConfig::default();
    let model = MpcModel::new(&MpcConfig::default(), &nlc, DT).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let reference = figure_eight_reference(123);
    let e0 = [0.05, -0.02, 0.1];
    let d: [[f64; 3]; HORIZON] =
        std::array::from_fn(|i| [0.001 * i as f64, -0.002, 0.003 * (i % 3) as f64]);
    // First solve without offset to get the systems, then build E.
    solve(&model, &mut ws, &e0, &[0.3, 0.0], &reference, None);
    let systems = ws.prediction().systems;
    let mut offset = [[0.0; 3]; HORIZON];
    let mut e = [0.0; 3];
    for i in 0..HORIZON {
        let a = &systems[i].a;
        e = std::array::from_fn(|r| (0..3).map(|k| a[r][k] * e[k]).sum::<f64>() + d[i][r]);
        offset[i] = e;
    }
    let sol = solve(&model, &mut ws, &e0, &[0.3, 0.0], &reference, Some(&offset));
    assert_eq!(sol.status, MpcStatus::Optimal);
    let mut x = e0;
    for i in 0..HORIZON {
        let s = &systems[i];
        let u = sol.u_sequence[i];
        x = std::array::from_fn(|r| {
            (0..3).map(|k| s.a[r][k] * x[k]).sum::<f64>()
                + (0..2).map(|k| s.b[r][k] * u[k]).sum::<f64>()
                + d[i][r]
        });
        for r in 0..3 {
            assert!((sol.predicted_with_offset[i][r] - x[r]).abs() < 1e-14);
        }
    }
}

#[test]
fn infeasible_state_bounds_mean_the_nlc_alone() {
    let nlc = NlcConfig::default();
    let config = MpcConfig {
        state_bound: [0.01, 0.01, 0.01],
        ..MpcConfig::default()
    };
    let model = MpcModel::new(&config, &nlc, DT).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let reference = figure_eight_reference(0);
    // ᵇỹ = 0.2 m cannot come within 1 cm in one step.
    let e0 = [0.0, 0.2, 0.0];
    let u_nlc = [0.3, 0.2];
    let sol = solve(&model, &mut ws, &e0, &u_nlc, &reference, None);
    assert_eq!(sol.status, MpcStatus::Infeasible);
    assert_eq!(sol.u_mpc, [0.0, 0.0]);
    assert_eq!(sol.u_cmd, u_nlc);
    assert_eq!(sol.predicted, predict_without_mpc(&model, &e0, &reference));
}

#[test]
fn the_total_command_respects_the_limits() {
    let nlc = NlcConfig::default();
    let model = MpcModel::new(&MpcConfig::default(), &nlc, DT).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let reference = [[0.3, 0.9]; HORIZON];
    // A large heading error: the unconstrained MPC would add > 0.1 rad/s.
    for e0 in [[0.0f64, -0.5, -1.0], [0.4, 0.3, 0.8], [-0.6, 0.0, 0.0]] {
        let u_nlc = KanayamaNlc::new(&nlc).unwrap();
        let r = etna_control::Reference {
            t: 0.0,
            x: 0.0,
            y: 0.0,
            theta: 0.0,
            v: 0.3,
            omega: 0.9,
        };
        // A pose whose body-frame error is e0 (θ = θ̃ since θ_des = 0).
        let (s, c) = e0[2].sin_cos();
        let pose = [c * e0[0] - s * e0[1], s * e0[0] + c * e0[1], e0[2]];
        let out = u_nlc.step(&pose, &r);
        let sol = solve(&model, &mut ws, &out.error, &out.u, &reference, None);
        assert_eq!(sol.status, MpcStatus::Optimal);
        assert!(sol.u_cmd[0].abs() <= nlc.max_v_x + 1e-9, "{:?}", sol.u_cmd);
        assert!(
            sol.u_cmd[1].abs() <= nlc.max_omega + 1e-9,
            "{:?}",
            sol.u_cmd
        );
        // Along the horizon, the linearised NLC plus u_mpc stays inside too.
        for i in 1..HORIZON {
            let x = sol.predicted_with_offset[i - 1];
            let w = 0.9 - nlc.k_y * 0.3 * x[1] - nlc.k_theta * x[2] + sol.u_sequence[i][1];
            assert!(w.abs() <= nlc.max_omega + 1e-9, "step {i}: ω {w}");
        }
    }
}

#[test]
fn standstill_uses_the_nominal_terminal_cost() {
    let nlc = NlcConfig::default();
    let model = MpcModel::new(&MpcConfig::default(), &nlc, DT).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let sol = solve(
        &model,
        &mut ws,
        &[0.01, 0.01, 0.0],
        &[0.0, 0.0],
        &[[0.0, 0.0]; HORIZON],
        None,
    );
    assert_eq!(sol.status, MpcStatus::Optimal);
    assert!(sol.terminal_cost_fallback);
    assert_eq!(
        &ws.prediction().terminal_cost,
        model.nominal_terminal_cost()
    );
    let sol = solve(
        &model,
        &mut ws,
        &[0.01, 0.01, 0.0],
        &[0.3, 0.0],
        &[[0.3, 0.0]; HORIZON],
        None,
    );
    assert!(!sol.terminal_cost_fallback);
    // The nominal reference is (0.3, 0): the per-cycle P equals the nominal one.
    let p = ws.prediction().terminal_cost;
    let pn = model.nominal_terminal_cost();
    for i in 0..3 {
        for j in 0..3 {
            assert!((p[i][j] - pn[i][j]).abs() <= 1e-9 * pn[i][i]);
        }
    }
}

#[test]
fn bad_input_and_bad_models_are_refused() {
    let nlc = NlcConfig::default();
    let model = MpcModel::new(&MpcConfig::default(), &nlc, DT).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let reference = figure_eight_reference(0);
    let sol = solve(
        &model,
        &mut ws,
        &[f64::NAN, 0.0, 0.0],
        &[0.3, 0.0],
        &reference,
        None,
    );
    assert_eq!(sol.status, MpcStatus::InvalidInput);
    assert_eq!(sol.u_cmd, [0.3, 0.0]);
    let mut offset = [[0.0; 3]; HORIZON];
    offset[4][2] = f64::INFINITY;
    let sol = solve(
        &model,
        &mut ws,
        &[0.0; 3],
        &[0.3, 0.0],
        &reference,
        Some(&offset),
    );
    assert_eq!(sol.status, MpcStatus::InvalidInput);
    assert_eq!(
        MpcModel::new(&MpcConfig::default(), &nlc, 0.0)
            .unwrap_err()
            .key,
        "dt"
    );
    let bad = MpcConfig {
        r: [[0.0, 0.0], [0.0, 1.0]],
        ..MpcConfig::default()
    };
    assert_eq!(MpcModel::new(&bad, &nlc, DT).unwrap_err().key, "r");
}

#[test]
fn config_parses_from_toml_with_infinite_bounds() {
    let text = "q = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]]\n\
                state_bound = [0.5, 0.5, inf]\nterminal_cost = \"dare_nominal\"\n";
    let c: MpcConfig = toml::from_str(text).unwrap();
    assert_eq!(c.q[1][1], 2.0);
    assert_eq!(c.state_bound[2], f64::INFINITY);
    assert_eq!(
        c.terminal_cost,
        etna_control::mpc::TerminalCost::DareNominal
    );
    c.validate().unwrap();
    assert!(toml::from_str::<MpcConfig>("horizon = 12\n").is_err());
}

/// Unicycle (4.33), exact over each step for constant inputs, plus a
/// world-frame drift per step (a slope pulling the rover sideways).
fn unicycle_step(pose: &mut [f64; 3], u: [f64; 2], drift: [f64; 2]) {
    let [v, w] = u;
    let th = pose[2];
    if w.abs() < 1e-9 {
        pose[0] += v * DT * th.cos();
        pose[1] += v * DT * th.sin();
    } else {
        pose[0] += v / w * ((th + w * DT).sin() - th.sin());
        pose[1] -= v / w * ((th + w * DT).cos() - th.cos());
    }
    pose[2] += w * DT;
    pose[0] += drift[0];
    pose[1] += drift[1];
}

enum Mode {
    Nlc,
    Mpc,
    /// LB-MPC with the exact model residual of the drift as E_i.
    LbMpc,
}

/// Translational RMSE after 10 s of a figure-eight run from an offset start.
fn closed_loop_rmse(mode: Mode, drift: [f64; 2]) -> (f64, usize) {
    let nlc_config = NlcConfig::default();
    let nlc = KanayamaNlc::new(&nlc_config).unwrap();
    let model = MpcModel::new(&MpcConfig::default(), &nlc_config, DT).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let eight = FigureEight::new(&FigureEightConfig::default()).unwrap();
    let start = eight.sample(0.0);
    let mut pose = [start.x + 0.1, start.y - 0.1, start.theta + 0.1];
    let (mut sum, mut count, mut optimal) = (0.0, 0, 0);
    let steps = (40.0 / DT) as usize;
    for k in 0..steps {
        let t = k as f64 * DT;
        let r = eight.sample(t);
        let out = nlc.step(&pose, &r);
        let reference: [[f64; 2]; HORIZON] = std::array::from_fn(|i| {
            let ri = eight.sample(t + i as f64 * DT);
            [ri.v, ri.omega]
        });
        let u = match mode {
            Mode::Nlc => out.u,
            Mode::Mpc | Mode::LbMpc => {
                let offset: Option<[[f64; 3]; HORIZON]> = match mode {
                    Mode::LbMpc => {
                        // The drift in the body frame of the current heading,
                        // accumulated by the nominal dynamics (A_d of this cycle's
                        // reference, from the previous cycle's workspace).
                        let (s, c) = pose[2].sin_cos();
                        let d = [
                            c * drift[0] + s * drift[1],
                            -s * drift[0] + c * drift[1],
                            0.0,
                        ];
                        let systems = ws.prediction().systems;
                        let mut e = [0.0; 3];
                        Some(std::array::from_fn(|i| {
                            let a = &systems[i].a;
                            e = std::array::from_fn(|r| {
                                (0..3).map(|m| a[r][m] * e[m]).sum::<f64>() + d[r]
                            });
                            e
                        }))
                    }
                    _ => None,
                };
                let sol: MpcSolution = solve(
                    &model,
                    &mut ws,
                    &out.error,
                    &out.u,
                    &reference,
                    offset.as_ref(),
                );
                if sol.status == MpcStatus::Optimal {
                    optimal += 1;
                }
                sol.u_cmd
            }
        };
        if t >= 10.0 {
            sum += out.error[0] * out.error[0] + out.error[1] * out.error[1];
            count += 1;
        }
        unicycle_step(&mut pose, u, drift);
    }
    ((sum / count as f64).sqrt(), optimal)
}

#[test]
fn mpc_lowers_the_tracking_error_and_the_residual_lowers_it_further() {
    let drift = [0.0, -0.0008]; // 4 cm/s sideways, as on a slope
    let (nlc, _) = closed_loop_rmse(Mode::Nlc, drift);
    let (mpc, optimal) = closed_loop_rmse(Mode::Mpc, drift);
    let (lb, _) = closed_loop_rmse(Mode::LbMpc, drift);
    eprintln!("RMSE after 10 s: NLC {nlc:.4} m, MPC {mpc:.4} m, LB-MPC {lb:.4} m");
    assert_eq!(optimal, 2000);
    assert!(mpc < nlc, "MPC {mpc} vs NLC {nlc}");
    assert!(lb < mpc, "LB-MPC {lb} vs MPC {mpc}");
}
