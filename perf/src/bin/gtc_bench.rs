//! Compute time of one step of the generalized tracking controller (GTC,
//! Eq. 3.95) on the Jaco2, including M_m (CRBA), C_m (Coriolis matrix) and
//! g_m (RNEA at rest), and of one momentum-observer step (Exp. 3.11), each
//! timed call by call beside baselines measured in the same run: one CRBA
//! alone and one Coriolis matrix alone (the model terms the step needs).
//! Heap allocations per step are counted with `etna_alloc_counter` (the
//! controller must make none).
//!
//! ```text
//! gtc_bench [--json] [--smoke] [--quick]
//! ```
//! Budget (issue #13): one GTC step p99 ≤ 20 µs.

use clap::Parser;
use etna_control::gtc::{
    ArmState, Gtc, GtcConfig, GtcDesired, GtcOutcome, GtcWorkspace, MomentumObserver,
    ObserverWorkspace, EXP_3_11_OBSERVER_GAIN,
};
use etna_model::arm::{self, ArmData, ArmModel};
use etna_perf::bench_line::print_result;
use etna_perf::call_times::{stats, time_calls as time, Rng};
use serde_json::json;
use std::hint::black_box;
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

/// p99 budget of one GTC step, µs.
const BUDGET_P99_US: f64 = 20.0;

#[derive(Parser, Debug)]
#[command(about = "Compute time of one GTC step (M, C, g and the law) on the Jaco2")]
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

/// State and desired sample of one step, inside the Jaco2's limits.
struct Sample {
    q: [f64; 6],
    qd: [f64; 6],
    des: [[f64; 6]; 3],
}

fn samples(n: usize) -> Vec<Sample> {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    let centre = [0.0, 3.0, 2.5, 0.5, 0.3, 0.0];
    (0..n)
        .map(|_| {
            let q: [f64; 6] = std::array::from_fn(|i| centre[i] + r.next(-0.8, 0.8));
            let qd: [f64; 6] = std::array::from_fn(|_| r.next(-0.5, 0.5));
            let des = [
                std::array::from_fn(|i| q[i] + r.next(-0.05, 0.05)),
                std::array::from_fn(|_| r.next(-0.5, 0.5)),
                std::array::from_fn(|_| r.next(-1.0, 1.0)),
            ];
            Sample { q, qd, des }
        })
        .collect()
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let cycles = if args.smoke {
        300
    } else if args.quick {
        20_000
    } else {
        100_000
    };
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots/j2n6s300.urdf");
    let model = match ArmModel::from_urdf_file(&urdf, Some("ee")) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("gtc_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let config = GtcConfig::default();
    let gtc = match Gtc::new(model.clone(), &config) {
        Ok(g) => g,
        Err(e) => {
            eprintln!("gtc_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let observer = match MomentumObserver::new(
        model.clone(),
        EXP_3_11_OBSERVER_GAIN,
        1e-3,
        &config.armature,
    ) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("gtc_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let mut ws = GtcWorkspace::new(&gtc);
    let mut ows = ObserverWorkspace::new(&observer);
    let mut data = ArmData::new(&model);
    let input = samples(1024);
    let mut tracked = 0usize;
    let step = |ws: &mut GtcWorkspace, s: &Sample| {
        let out = gtc.step(
            ws,
            &ArmState {
                position: black_box(&s.q),
                velocity: black_box(&s.qd),
            },
            &GtcDesired {
                position: &s.des[0],
                velocity: &s.des[1],
                acceleration: &s.des[2],
                beta: 0.0,
            },
        );
        out.outcome == GtcOutcome::Tracking
    };
    // Warm-up, then the timed runs.
    time(&input, cycles / 10 + 10, |s| {
        step(&mut ws, s);
    });
    let gtc_ns = time(&input, cycles, |s| {
        tracked += usize::from(black_box(step(&mut ws, s)));
    });
    let obs_ns = time(&input, cycles, |s| {
        black_box(observer.step(&mut ows, &s.q, &s.qd, &s.des[2]));
    });
    let crba_ns = time(&input, cycles, |s| {
        black_box(arm::crba(&model, &mut data, black_box(&s.q)));
    });
    let cor_ns = time(&input, cycles, |s| {
        black_box(arm::coriolis_matrix(
            &model,
            &mut data,
            black_box(&s.q),
            &s.qd,
        ));
    });

    etna_alloc_counter::assert_counter_installed();
    let ((), allocations) = etna_alloc_counter::allocations_during(|| {
        for s in input.iter().take(1000) {
            step(&mut ws, s);
            observer.step(&mut ows, &s.q, &s.qd, ws.torque());
        }
    });
    let all_tracked = tracked == cycles;
    let (g, o, b, c) = (stats(gtc_ns), stats(obs_ns), stats(crba_ns), stats(cor_ns));
    let met = g.p99_us <= BUDGET_P99_US && allocations == 0;
    let markdown = format!(
        "| step | median µs | p99 µs | max µs | p99 / CRBA p99 |\n|---|---|---|---|---|\n\
         | GTC step (M, C, g, law) | {:.2} | {:.2} | {:.2} | {:.1} |\n\
         | momentum observer step | {:.2} | {:.2} | {:.2} | {:.1} |\n\
         | baseline: CRBA M(η) | {:.2} | {:.2} | {:.2} | 1.0 |\n\
         | baseline: Coriolis matrix C(η, η̇) | {:.2} | {:.2} | {:.2} | {:.1} |\n\n\
         Heap allocations in 1000 GTC + observer steps: {allocations}. Budget: GTC step p99 ≤ {BUDGET_P99_US} µs: {}.\n",
        g.median_us,
        g.p99_us,
        g.max_us,
        g.p99_us / b.p99_us,
        o.median_us,
        o.p99_us,
        o.max_us,
        o.p99_us / b.p99_us,
        b.median_us,
        b.p99_us,
        b.max_us,
        c.median_us,
        c.p99_us,
        c.max_us,
        c.p99_us / b.p99_us,
        if met { "met" } else { "NOT met" }
    );
    if args.json {
        print_result(&json!({
            "bench": "gtc",
            "title": "GTC step (Eq. 3.95) on the Jaco2",
            "markdown": markdown,
            "gtc_p99_us": g.p99_us,
            "gtc_median_us": g.median_us,
            "observer_p99_us": o.p99_us,
            "observer_median_us": o.median_us,
            "crba_p99_us": b.p99_us,
            "coriolis_p99_us": c.p99_us,
            "ratio_p99": g.p99_us / b.p99_us,
            "allocations": allocations,
            "budgets": [
                {"what": "GTC step p99 (µs)", "value": g.p99_us, "budget": format!("≤ {BUDGET_P99_US}"), "met": g.p99_us <= BUDGET_P99_US},
                {"what": "GTC + observer heap allocations per 1000 steps", "value": allocations, "budget": "0", "met": allocations == 0},
            ],
        }));
    } else {
        print!("{markdown}");
    }
    if all_tracked {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!("gtc_bench: some steps did not track (bad benchmark samples)");
        std::process::ExitCode::FAILURE
    }
}
