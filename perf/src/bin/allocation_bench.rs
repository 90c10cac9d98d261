//! Solve time of the wheel-force allocation QP (§3.1.1), exact active set, per
//! form: full (3.4)–(3.7), simplified (3.8)–(3.10), reduced (3.12)–(3.14).
//!
//! ```text
//! cargo run --release -p etna-perf --bin allocation_bench -- [--json] [--smoke] [--cases N]
//! ```
//! Each case is a randomised steering configuration (three in four
//! constraint-consistent from random (β, κ), the rest arbitrary), measured
//! wheel speeds (power weighting) and a wrench, about a third of them large
//! enough to hit the ±25 N m wheel limits. Every call is timed on its own:
//! `WheelForceAllocator::solve`, i.e. cost condensation and the active-set
//! solve of the box QP (warm-started from the previous, unrelated case, so
//! the changes counted here are more than at 1 kHz, where the active set
//! rarely changes). `--json` prints one JSON line last (the
//! protocol of `perf_report`). Budget (issue #5): p99 ≤ 50 µs per solve.

use etna_control::allocation::{
    AllocationConfig, AllocationStatus, BodyForm, WheelForceAllocator, WrenchDemand,
};
use etna_model::platform::constraints::steering_from_icr;
use etna_model::PlatformModel;
use serde_json::{json, Value};
use std::hint::black_box;
use std::time::Instant;

/// p99 budget per solve, µs.
const BUDGET_P99_US: f64 = 50.0;

struct Args {
    json: bool,
    smoke: bool,
    cases: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        json: false,
        smoke: false,
        cases: 20_000,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--json" => args.json = true,
            "--smoke" => args.smoke = true,
            "--cases" => {
                let v = it.next().ok_or("--cases needs a number")?;
                args.cases = v
                    .parse()
                    .ok()
                    .filter(|n| *n > 0)
                    .ok_or(format!("--cases: `{v}` is not a positive integer"))?;
            }
            "-h" | "--help" => {
                println!("allocation_bench [--json] [--smoke] [--cases N]");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument `{other}` (see --help)")),
        }
    }
    if args.smoke {
        args.cases = args.cases.min(300);
    }
    Ok(args)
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

struct Case {
    steering: [f64; 4],
    wheel_speed: [f64; 4],
    body: [f64; 3],
    reduced: WrenchDemand,
}

fn cases(model: &PlatformModel, n: usize) -> Vec<Case> {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    (0..n)
        .map(|k| {
            let (beta, kappa) = (rng.uniform(-1.5, 1.5), rng.uniform(-2.0, 2.0));
            let steering = if k % 4 == 3 {
                [0; 4].map(|_: i32| rng.uniform(-2.6, 2.6))
            } else {
                steering_from_icr(model, beta, kappa)
            };
            let wheel_speed = [0; 4].map(|_: i32| rng.uniform(-4.0, 4.0));
            // A third beyond what the wheels can deliver (4 × 250 N).
            let scale = if k % 3 == 0 { 1500.0 } else { 150.0 };
            let body = [
                rng.uniform(-scale, scale),
                rng.uniform(-scale, scale),
                rng.uniform(-0.3 * scale, 0.3 * scale),
            ];
            let reduced = WrenchDemand::Reduced {
                tau: rng.uniform(-scale, scale),
                beta,
                kappa,
            };
            Case {
                steering,
                wheel_speed,
                body,
                reduced,
            }
        })
        .collect()
}

struct FormResult {
    name: &'static str,
    equations: &'static str,
    p50: f64,
    p99: f64,
    max: f64,
    mean_iterations: f64,
    max_iterations: u32,
    fallbacks: u64,
    limited: usize,
}

fn run_form(
    model: &PlatformModel,
    name: &'static str,
    equations: &'static str,
    form: BodyForm,
    reduced: bool,
    cases: &[Case],
) -> Result<FormResult, String> {
    let config = AllocationConfig {
        body_form: form,
        ..AllocationConfig::default()
    };
    let mut alloc = WheelForceAllocator::new(model, &config).map_err(|e| e.to_string())?;
    let demand = |c: &Case| {
        if reduced {
            c.reduced
        } else {
            WrenchDemand::Body(c.body)
        }
    };
    // Warm-up: caches and branch predictors.
    for c in cases.iter().take(200) {
        black_box(alloc.solve(&demand(c), &c.steering, &c.wheel_speed));
    }
    let mut times = Vec::with_capacity(cases.len());
    let (mut iterations, mut max_iterations, mut limited) = (0u64, 0u32, 0usize);
    let fallbacks_before = alloc.fallback_count();
    for c in cases {
        let d = demand(c);
        let t0 = Instant::now();
        let out = alloc.solve(
            black_box(&d),
            black_box(&c.steering),
            black_box(&c.wheel_speed),
        );
        let dt = t0.elapsed();
        let out = black_box(out);
        times.push(dt.as_secs_f64() * 1e6);
        if out.status == AllocationStatus::InvalidInput || !out.force.iter().all(|f| f.is_finite())
        {
            return Err(format!(
                "{name}: invalid allocation for a valid case: {out:?}"
            ));
        }
        iterations += u64::from(out.iterations);
        max_iterations = max_iterations.max(out.iterations);
        limited += out.at_limit.iter().any(|a| *a) as usize;
    }
    let q = etna_runtime::percentile::quantiles_of(&times, &[0.5, 0.99, 1.0])
        .ok_or_else(|| format!("{name}: no finite solve times"))?;
    Ok(FormResult {
        name,
        equations,
        p50: q[0],
        p99: q[1],
        max: q[2],
        mean_iterations: iterations as f64 / cases.len() as f64,
        max_iterations,
        fallbacks: alloc.fallback_count() - fallbacks_before,
        limited,
    })
}

fn main() -> std::process::ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("allocation_bench: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let model = PlatformModel::lru();
    let cases = cases(&model, args.cases);
    let forms = [
        ("full", "(3.4)–(3.7)", BodyForm::Full, false),
        ("simplified", "(3.8)–(3.10)", BodyForm::Simplified, false),
        ("reduced", "(3.12)–(3.14)", BodyForm::Simplified, true),
    ];
    let mut results = Vec::new();
    for (name, eq, form, reduced) in forms {
        match run_form(&model, name, eq, form, reduced, &cases) {
            Ok(r) => results.push(r),
            Err(e) => {
                eprintln!("allocation_bench: {e}");
                return std::process::ExitCode::FAILURE;
            }
        }
    }

    let mut md = format!(
        "Wheel-force allocation QP, exact primal active set (`shared/control/src/allocation/box_qp.rs`; 4 forces, box limits ±{:.0} N = 25 N m / r_w), \
         power weighting, {} randomised cases per form, each solve timed alone.\n\n\
         | form | Eq. | p50 µs | p99 µs | max µs | working-set changes mean / max | at a limit | fallbacks |\n\
         |---|---|---|---|---|---|---|---|\n",
        model.limits.wheel_torque / model.wheel_radius,
        cases.len()
    );
    let mut budgets = Vec::new();
    let mut forms_json = serde_json::Map::new();
    for r in &results {
        md.push_str(&format!(
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} / {} | {:.0} % | {} |\n",
            r.name,
            r.equations,
            r.p50,
            r.p99,
            r.max,
            r.mean_iterations,
            r.max_iterations,
            100.0 * r.limited as f64 / cases.len() as f64,
            r.fallbacks
        ));
        budgets.push(json!({
            "what": format!("allocation {} p99 µs", r.name),
            "value": r.p99,
            "budget": format!("≤ {BUDGET_P99_US}"),
            "met": r.p99 <= BUDGET_P99_US,
        }));
        forms_json.insert(
            r.name.to_string(),
            json!({
                "p50_us": r.p50, "p99_us": r.p99, "max_us": r.max,
                "mean_iterations": r.mean_iterations, "max_iterations": r.max_iterations,
                "fallbacks": r.fallbacks, "limited_fraction": r.limited as f64 / cases.len() as f64,
            }),
        );
    }
    md.push_str(&format!("\nBudget: p99 ≤ {BUDGET_P99_US} µs per solve.\n"));
    let notes = vec![Value::from(
        "The solve allocates nothing (shared/control/tests/allocation_heap.rs). Before it, clarabel 0.11 (interior point, 6-12 iterations) took p99 78.9 / 49.7 / 72.3 µs (full / simplified / reduced) on the same cases: perf/baseline/2026-12-12.md at d5469af.",
    )];
    if args.json {
        let v = json!({
            "bench": "allocation",
            "title": "Wheel-force allocation QP (§3.1)",
            "markdown": md,
            "cases": cases.len(),
            "smoke": args.smoke,
            "forms": forms_json,
            "budgets": budgets,
            "notes": notes,
        });
        println!("{}", serde_json::to_string(&v).expect("JSON serialises"));
    } else {
        print!("{md}");
    }
    std::process::ExitCode::SUCCESS
}
