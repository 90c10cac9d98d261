//! Compute time of one whole-body impedance step (§3.2, Eq. 3.15–3.31) on
//! the LRU2 (LRU platform + Jaco2, φ_i = 0): the reduced WMM dynamics
//! (2.33), the task Jacobian and projections (3.19, 3.31), the
//! double-diagonalisation damping (3.16), the impedance wrench (3.15) and
//! the QP (3.24)–(3.30) solved by the exact Goldfarb–Idnani active-set
//! method, timed call by call over deterministic configurations. Beside it,
//! in the same run and on the very QPs the steps built: the Goldfarb–Idnani
//! solve alone and clarabel (interior point) solving the same QPs, with the
//! largest difference of the two solutions. Two gain sets: Exp. 3.3
//! (Table 2.2 limits) and Exp. 3.5 (joint 2 lowered to 5 N m, Q_N = 0.1 I).
//! Heap allocations per step are counted with `etna_alloc_counter` (the
//! controller must make none).
//!
//! ```text
//! wbc_bench [--json] [--smoke] [--quick]
//! ```
//! Budget: one whole-body step p99 ≤ 150 µs.

use clap::Parser;
use etna_control::mpc::{GoldfarbIdnani, QpSettings};
use etna_control::whole_body::reference::solve_with_clarabel;
use etna_control::whole_body::{
    StaticSteering, TorqueLimitOverride, WholeBodyDesired, WholeBodyImpedance,
    WholeBodyImpedanceConfig, WholeBodyInput, WholeBodyOutcome, WholeBodyQp, WholeBodyState,
    WholeBodyWorkspace, N_V,
};
use etna_model::arm::{self, ArmData, Pose};
use etna_model::task::pose_coordinates;
use etna_model::wmm::WmmModel;
use etna_perf::bench_line::print_result;
use etna_perf::call_times::{stats, time_calls as time, Rng, Stats};
use nalgebra::Vector6;
use serde_json::json;
use std::hint::black_box;
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

/// p99 budget of one whole-body step, µs.
const BUDGET_P99_US: f64 = 150.0;
/// The Jaco2 "Home" pose (config/sim/kinematic.toml).
const HOME: [f64; 6] = [4.8046852, 2.92482, 1.002, 4.2031852, 1.4458, 1.3233];

#[derive(Parser, Debug)]
#[command(about = "Compute time of one whole-body impedance step (dynamics + QP) on the LRU2")]
struct Args {
    /// Print the result as one JSON line (for perf_report).
    #[arg(long)]
    json: bool,
    /// A few steps: checks that numbers come out.
    #[arg(long)]
    smoke: bool,
    /// Fewer steps.
    #[arg(long)]
    quick: bool,
}

/// State and desired pose of one step.
struct Sample {
    q: [f64; 9],
    v: [f64; 7],
    wheel_speeds: [f64; 4],
    desired: Pose,
}

/// Configurations around Home (η ± 0.5 rad, platform anywhere), the end
/// effector pulled up to 10 cm / 0.3 rad away from its setpoint.
fn samples(model: &WmmModel, n: usize) -> Vec<Sample> {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    let mut data = ArmData::new(&model.tree);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let mut q = [0.0; 9];
        q[0] = r.next(-2.0, 2.0);
        q[1] = r.next(-2.0, 2.0);
        q[2] = r.next(-3.0, 3.0);
        for i in 0..6 {
            q[3 + i] = HOME[i] + r.next(-0.5, 0.5);
        }
        arm::forward_kinematics(&model.tree, &mut data, &q);
        let x = pose_coordinates(&arm::frame_placement(&model.tree, &data, model.tree.tip));
        if x[4].cos().abs() < 0.2 {
            continue;
        }
        let v: [f64; 7] = std::array::from_fn(|_| r.next(-0.3, 0.3));
        let wheel_speeds = std::array::from_fn(|_| v[0] + r.next(-0.05, 0.05));
        let d: [f64; 6] =
            std::array::from_fn(|k| r.next(-1.0, 1.0) * if k < 3 { 0.1 } else { 0.3 });
        let desired = Pose::from_xyz_rpy(
            [x[0] + d[0], x[1] + d[1], x[2] + d[2]],
            [x[5] + d[5], x[4] + d[4], x[3] + d[3]],
        );
        out.push(Sample {
            q,
            v,
            wheel_speeds,
            desired,
        });
    }
    out
}

fn input(s: &Sample) -> WholeBodyInput<'_> {
    WholeBodyInput {
        state: WholeBodyState {
            q: &s.q,
            v: &s.v,
            wheel_speeds: &s.wheel_speeds,
        },
        steering: StaticSteering::default(),
        desired: WholeBodyDesired {
            pose: s.desired,
            velocity: Vector6::zeros(),
            acceleration: Vector6::zeros(),
            posture: None,
        },
    }
}

/// What one gain set measured.
struct Measured {
    name: &'static str,
    step: Stats,
    qp: Stats,
    clarabel: Stats,
    clarabel_failed: usize,
    /// max_i abs(τ_GI,i − τ_clarabel,i) / max(1, max_i abs(τ_GI,i)) over the QPs.
    max_difference: f64,
    limited_steps: usize,
    controlled: usize,
    steps: usize,
    gi_iterations_max: usize,
}

fn measure(
    name: &'static str,
    wbc: &WholeBodyImpedance,
    input_samples: &[Sample],
    cycles: usize,
    clarabel_qps: usize,
) -> Measured {
    let mut ws = WholeBodyWorkspace::new(wbc);
    // Warm-up, then the timed steps; every distinct QP is kept.
    time(input_samples, cycles / 10 + 10, |s| {
        wbc.step(&mut ws, &input(s));
    });
    let (mut controlled, mut limited, mut steps) = (0, 0, 0);
    let step_ns = time(input_samples, cycles, |s| {
        let r = black_box(wbc.step(&mut ws, black_box(&input(s))));
        controlled += usize::from(r.outcome == WholeBodyOutcome::Controlled);
        limited += usize::from(r.limit_active);
        steps += 1;
    });
    let mut qps: Vec<WholeBodyQp> = Vec::with_capacity(input_samples.len());
    let mut iterations = 0;
    for s in input_samples {
        let r = wbc.step(&mut ws, &input(s));
        iterations = iterations.max(r.qp.map_or(0, |o| o.iterations));
        qps.push(ws.qp().clone());
    }
    let mut solver = GoldfarbIdnani::<N_V, N_V>::new(QpSettings::default());
    let qp_ns = time(&qps, cycles, |qp| {
        black_box(solver.solve(black_box(qp)));
    });
    let n_cl = clarabel_qps.min(qps.len());
    let mut failed = 0;
    let mut max_difference: f64 = 0.0;
    let clarabel_ns = time(&qps[..n_cl], n_cl, |qp| {
        if solve_with_clarabel(black_box(qp), 1e-8).is_err() {
            failed += 1;
        }
    });
    for qp in &qps[..n_cl] {
        solver.solve(qp);
        if let Ok(r) = solve_with_clarabel(qp, 1e-10) {
            let z = solver.solution();
            let scale = z.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
            let d = (0..N_V).fold(0.0_f64, |a, i| a.max((z[i] - r.z[i]).abs()));
            max_difference = max_difference.max(d / scale);
        }
    }
    Measured {
        name,
        step: stats(step_ns),
        qp: stats(qp_ns),
        clarabel: stats(clarabel_ns),
        clarabel_failed: failed,
        max_difference,
        limited_steps: limited,
        controlled,
        steps,
        gi_iterations_max: iterations,
    }
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let (cycles, clarabel_qps) = if args.smoke {
        (300, 50)
    } else if args.quick {
        (20_000, 500)
    } else {
        (100_000, 2_000)
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots/lru2.toml");
    let model = match WmmModel::from_file(&path) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("wbc_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let exp_3_3 = WholeBodyImpedanceConfig::default();
    let exp_3_5 = WholeBodyImpedanceConfig {
        null_space_weight: [0.1; 7],
        torque_limit_override: vec![TorqueLimitOverride {
            joint: 2,
            limit: 5.0,
        }],
        ..WholeBodyImpedanceConfig::default()
    };
    let mut controllers = Vec::new();
    for (name, config) in [
        ("Exp. 3.3", exp_3_3),
        ("Exp. 3.5 (joint 2 ≤ 5 N m)", exp_3_5),
    ] {
        match WholeBodyImpedance::new(model.clone(), &config) {
            Ok(w) => controllers.push((name, w)),
            Err(e) => {
                eprintln!("wbc_bench: {e}");
                return std::process::ExitCode::FAILURE;
            }
        }
    }
    let input_samples = samples(&model, 1024);
    let measured: Vec<Measured> = controllers
        .iter()
        .map(|(name, w)| measure(name, w, &input_samples, cycles, clarabel_qps))
        .collect();

    let allocations = {
        let wbc = &controllers[1].1;
        let mut ws = WholeBodyWorkspace::new(wbc);
        wbc.step(&mut ws, &input(&input_samples[0]));
        etna_alloc_counter::assert_counter_installed();
        let ((), blocks) = etna_alloc_counter::allocations_during(|| {
            for s in input_samples.iter().take(1000) {
                black_box(wbc.step(&mut ws, &input(s)));
            }
        });
        blocks
    };

    let mut markdown = String::from(
        "| gain set | step median µs | step p99 µs | GI QP median µs | GI QP p99 µs | clarabel median µs | clarabel p99 µs | clarabel / GI (median) | max rel. difference τ_GI vs τ_clarabel | steps with a limit active |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for m in &measured {
        markdown.push_str(&format!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} | {:.1} | {:.0} | {:.1e} | {:.1} % |\n",
            m.name,
            m.step.median_us,
            m.step.p99_us,
            m.qp.median_us,
            m.qp.p99_us,
            m.clarabel.median_us,
            m.clarabel.p99_us,
            m.clarabel.median_us / m.qp.median_us,
            m.max_difference,
            100.0 * m.limited_steps as f64 / m.steps as f64,
        ));
    }
    let worst_p99 = measured.iter().fold(0.0_f64, |a, m| a.max(m.step.p99_us));
    let met = worst_p99 <= BUDGET_P99_US && allocations == 0;
    markdown.push_str(&format!(
        "\nGoldfarb–Idnani active-set changes per QP: at most {}. clarabel (tolerance 1e-8) failed on {} QPs. \
         Heap allocations in 1000 whole-body steps: {allocations}. Budget: step p99 ≤ {BUDGET_P99_US} µs: {}.\n",
        measured.iter().map(|m| m.gi_iterations_max).max().unwrap_or(0),
        measured.iter().map(|m| m.clarabel_failed).sum::<usize>(),
        if met { "met" } else { "NOT met" }
    ));
    let all_controlled = measured.iter().all(|m| m.controlled == m.steps);
    if args.json {
        let per: Vec<_> = measured
            .iter()
            .map(|m| {
                json!({
                    "gains": m.name,
                    "step_median_us": m.step.median_us,
                    "step_p99_us": m.step.p99_us,
                    "step_max_us": m.step.max_us,
                    "qp_median_us": m.qp.median_us,
                    "qp_p99_us": m.qp.p99_us,
                    "clarabel_median_us": m.clarabel.median_us,
                    "clarabel_p99_us": m.clarabel.p99_us,
                    "clarabel_ratio_median": m.clarabel.median_us / m.qp.median_us,
                    "max_relative_difference": m.max_difference,
                    "limited_fraction": m.limited_steps as f64 / m.steps as f64,
                })
            })
            .collect();
        print_result(&json!({
            "bench": "wbc",
            "title": "Whole-body impedance step with QP (§3.2) on the LRU2",
            "markdown": markdown,
            "gain_sets": per,
            "step_p99_us": worst_p99,
            "allocations": allocations,
            "budgets": [
                {"what": "whole-body step p99 (µs)", "value": worst_p99, "budget": format!("≤ {BUDGET_P99_US}"), "met": worst_p99 <= BUDGET_P99_US},
                {"what": "whole-body heap allocations per 1000 steps", "value": allocations, "budget": "0", "met": allocations == 0},
            ],
        }));
    } else {
        print!("{markdown}");
    }
    if all_controlled {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!("wbc_bench: some steps were not controlled (bad benchmark samples)");
        std::process::ExitCode::FAILURE
    }
}
