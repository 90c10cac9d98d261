//! Compute time of the pose EKF (Fig. 4.1): one IMU prediction with the
//! wheel-odometry update (the 100 Hz cycle) and one prediction with a VO
//! update (14 Hz), each timed call by call, beside a baseline measured in
//! the same run: the covariance propagation F P Fᵀ of a plain 15 × 15
//! matrix product (what one prediction costs at least). Heap allocations
//! per cycle are counted with `etna_alloc_counter` (the filter must make none).
//!
//! ```text
//! ekf_bench [--json] [--smoke] [--quick]
//! ```
//! Budget (issue #11): predict + update p99 ≤ 20 µs.

use clap::Parser;
use etna_estimation::ekf::{EkfConfig, EkfModel, PoseEkf, RelativeMotionMeasurement};
use etna_perf::bench_line::print_result;
use etna_perf::call_times::{stats, Rng};
use nalgebra::SMatrix;
use serde_json::json;
use std::hint::black_box;
use std::time::Instant;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

/// p99 budget of predict + update, µs.
const BUDGET_P99_US: f64 = 20.0;

#[derive(Parser, Debug)]
#[command(about = "Compute time of the pose EKF's predict + update")]
struct Args {
    /// Print the result as one JSON line (for perf_report).
    #[arg(long)]
    json: bool,
    /// A few cycles: checks that numbers come out.
    #[arg(long)]
    smoke: bool,
    /// Fewer cycles.
    #[arg(long)]
    quick: bool,
}

/// Sensor inputs of one 10 ms cycle of a rover driving at ~0.3 m/s.
struct CycleInput {
    gyro: [f64; 3],
    accel: [f64; 3],
    rpy: [f64; 3],
    wo: [f64; 2],
    vo: RelativeMotionMeasurement,
}

fn inputs(n: usize) -> Vec<CycleInput> {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    (0..n)
        .map(|_| CycleInput {
            gyro: [r.next(-0.01, 0.01), r.next(-0.01, 0.01), r.next(-0.3, 0.3)],
            accel: [
                r.next(-0.1, 0.1),
                r.next(-0.1, 0.1),
                9.80665 + r.next(-0.05, 0.05),
            ],
            rpy: [r.next(-0.01, 0.01), r.next(-0.01, 0.01), 0.0],
            wo: [0.3 + r.next(-0.01, 0.01), r.next(-0.01, 0.01)],
            vo: RelativeMotionMeasurement {
                interval_s: 0.071,
                delta_position: [0.0213 + r.next(-0.002, 0.002), r.next(-0.002, 0.002), 0.0],
                delta_rpy: [0.0, 0.0, r.next(-0.02, 0.02)],
                variance: [4e-6, 4e-6, 4e-6, 4e-6, 4e-6, 4e-6],
            },
        })
        .collect()
}

/// Runs `cycles` cycles: returns the per-call times (ns) of IMU + WO and of
/// predict + VO.
fn run_filter(
    ekf: &mut PoseEkf,
    input: &[CycleInput],
    cycles: usize,
    t0: f64,
) -> (Vec<f64>, Vec<f64>) {
    let mut wo = Vec::with_capacity(cycles);
    let mut vo = Vec::with_capacity(cycles / 7 + 1);
    for k in 0..cycles {
        let c = &input[k % input.len()];
        let t = t0 + (k + 1) as f64 * 0.01;
        let start = Instant::now();
        black_box(ekf.imu(t, &c.gyro, &c.accel, &c.rpy));
        black_box(ekf.wheel_odometry(t, &c.wo));
        wo.push(start.elapsed().as_nanos() as f64);
        if k % 7 == 6 {
            let start = Instant::now();
            black_box(ekf.vo(t + 0.005, black_box(&c.vo), true));
            vo.push(start.elapsed().as_nanos() as f64);
        }
    }
    (wo, vo)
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
    let input = inputs(1024);
    let model = match EkfModel::new(&EkfConfig::default()) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("ekf_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let mut ekf = PoseEkf::new(model);
    ekf.start(0.0, &[0.0; 3], &[0.0; 3], &[0.3, 0.0, 0.0]);
    // Warm-up, then the timed run.
    run_filter(&mut ekf, &input, cycles / 10 + 10, 0.0);
    let t0 = ekf.time();
    let (wo, vo) = run_filter(&mut ekf, &input, cycles, t0);

    // Baseline: F P Fᵀ of 15 × 15 matrices, timed the same way.
    let mut r = Rng(7);
    let f = SMatrix::<f64, 15, 15>::from_fn(|i, j| if i == j { 1.0 } else { r.next(-0.01, 0.01) });
    let mut p = SMatrix::<f64, 15, 15>::from_fn(|i, j| if i == j { 1.0 } else { 0.0 });
    let mut base = Vec::with_capacity(cycles);
    for _ in 0..cycles {
        let start = Instant::now();
        p = black_box(&f) * p * f.transpose();
        base.push(start.elapsed().as_nanos() as f64);
        p /= p[(0, 0)];
    }
    black_box(p);

    // Heap allocations of the cycles (counted on this thread).
    let allocations = {
        etna_alloc_counter::assert_counter_installed();
        let ((), blocks) = etna_alloc_counter::allocations_during(|| {
            let t0 = ekf.time();
            for (k, c) in input.iter().enumerate().take(1000) {
                let t = t0 + (k + 1) as f64 * 0.01;
                ekf.imu(t, &c.gyro, &c.accel, &c.rpy);
                ekf.wheel_odometry(t, &c.wo);
                ekf.vo(t + 0.005, &c.vo, true);
                ekf.check_timeouts(t);
            }
        });
        blocks
    };
    let finite = ekf.state().is_finite();

    let (w, v, b) = (stats(wo), stats(vo), stats(base));
    let worst = w.p99_us.max(v.p99_us);
    let met = worst <= BUDGET_P99_US && allocations == 0 && finite;
    let markdown = format!(
        "| step | median µs | p99 µs | max µs | p99 / baseline |\n|---|---|---|---|---|\n\
         | IMU predict + WO update | {:.2} | {:.2} | {:.2} | {:.1} |\n\
         | predict + VO update | {:.2} | {:.2} | {:.2} | {:.1} |\n\
         | baseline: 15×15 F P Fᵀ | {:.2} | {:.2} | {:.2} | 1.0 |\n\n\
         Heap allocations in 1000 cycles (IMU, WO, VO): {allocations}. Budget: p99 ≤ {BUDGET_P99_US} µs: {}.\n",
        w.median_us,
        w.p99_us,
        w.max_us,
        w.p99_us / b.p99_us,
        v.median_us,
        v.p99_us,
        v.max_us,
        v.p99_us / b.p99_us,
        b.median_us,
        b.p99_us,
        b.max_us,
        if met { "met" } else { "NOT met" }
    );
    if args.json {
        print_result(&json!({
            "bench": "ekf",
            "title": "Pose EKF predict + update (Fig. 4.1)",
            "markdown": markdown,
            "imu_wo_p99_us": w.p99_us,
            "imu_wo_median_us": w.median_us,
            "vo_p99_us": v.p99_us,
            "vo_median_us": v.median_us,
            "baseline_p99_us": b.p99_us,
            "ratio_p99": worst / b.p99_us,
            "allocations": allocations,
            "budgets": [
                {"what": "EKF predict + update p99 (µs)", "value": worst, "budget": format!("≤ {BUDGET_P99_US}"), "met": worst <= BUDGET_P99_US},
                {"what": "EKF heap allocations per 1000 cycles", "value": allocations, "budget": "0", "met": allocations == 0},
            ],
        }));
    } else {
        print!("{markdown}");
    }
    if finite {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!("ekf_bench: the filter state became non-finite");
        std::process::ExitCode::FAILURE
    }
}
