//! Training time of the residual network (etna-train, §4.2.1) on the dataset
//! of one 120 s drive: MPC at 10 Hz, 1200 cycles of etna-train's synthetic
//! drive (the error process with the slope-dependent bias), trained with
//! etna-train's defaults (AdamW, batches of 64, early stopping with patience
//! 20, at most 200 epochs) on candle's CPU backend. Beside it,
//! a baseline measured in the same run: one forward pass of candle over the
//! same training windows (dropout off, no gradients).
//!
//! ```text
//! train_bench [--json] [--smoke] [--quick]
//! ```
//! Full and quick: the 120 s drive, trained once (the baseline median of 5).
//! Smoke: a 30 s drive, 2 epochs. Dataset generation is not timed. Budget
//! (issue #12): training on the 120 s drive ≤ 60 s on the 2-core machine, in
//! release. Beside the wall time, the CPU time of the process (user +
//! system, from `/proc/self/stat`) and the load average: on a machine busy
//! with other work the wall time grows, the CPU time does not.

use candle_core::{Device, Tensor};
use clap::Parser;
use etna_learning::{NetworkParameters, FEATURES, OUTPUTS, SEQUENCE};
use etna_perf::bench_line::finish;
use etna_perf::bench_mode::BenchMode;
use etna_perf::proc_stats;
use etna_train::synthetic_drive::{simulate, SyntheticDrive};
use etna_train::training::{evaluate, explained_variance, Initialization};
use etna_train::{train, Dataset, ResidualNetwork, SplitOptions, TrainOptions};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;

/// Budget: training on the dataset of one 120 s drive, s.
const BUDGET_S: f64 = 60.0;
/// MPC rate, Hz.
const RATE_HZ: f64 = 10.0;

#[derive(Parser, Debug)]
#[command(about = "Training time of the LB-MPC residual network on one 120 s drive")]
struct Args {
    #[command(flatten)]
    mode: BenchMode,
}

/// Median wall time of `repeats` evaluation passes over the training windows, s.
fn forward_pass_s(dataset: &Dataset, repeats: usize) -> candle_core::Result<f64> {
    let device = Device::Cpu;
    let network = ResidualNetwork::from_parameters(&NetworkParameters::seeded(1), &device)?;
    let n = dataset.train_len();
    let x = Tensor::from_slice(&dataset.train_features, (n, SEQUENCE, FEATURES), &device)?;
    let y = Tensor::from_slice(&dataset.train_targets, (n, OUTPUTS), &device)?;
    let mut runs = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t0 = Instant::now();
        std::hint::black_box(evaluate(&network, &x, &y)?);
        runs.push(t0.elapsed().as_secs_f64());
    }
    runs.sort_by(f64::total_cmp);
    Ok(runs[runs.len() / 2])
}

/// CPU time (user + system) of this process so far, s.
fn cpu_s() -> Option<f64> {
    proc_stats::snapshot(std::process::id() as i32)
        .map(|s| s.cpu_ticks as f64 / proc_stats::ticks_per_second())
}

/// The 1-minute load average (`/proc/loadavg`).
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn run(args: &Args) -> Result<serde_json::Value, String> {
    let (seconds, epochs, baseline_repeats) =
        args.mode
            .pick((120.0, 200usize, 5usize), (120.0, 200, 5), (30.0, 2, 1));
    let drive = SyntheticDrive::of_duration(seconds, RATE_HZ, 1);
    let dataset = Dataset::from_cycles(
        &[(PathBuf::from("synthetic_120s.mcap"), simulate(&drive))],
        SplitOptions::default(),
    )
    .map_err(|e| e.to_string())?;
    let options = TrainOptions {
        epochs,
        ..TrainOptions::default()
    };
    let baseline_s = forward_pass_s(&dataset, baseline_repeats).map_err(|e| e.to_string())?;
    let load_before = load_average();
    let cpu0 = cpu_s();
    let t0 = Instant::now();
    let outcome = train(&dataset, &options, Initialization::Fresh).map_err(|e| e.to_string())?;
    let train_s = t0.elapsed().as_secs_f64();
    let train_cpu_s = cpu_s().zip(cpu0).map(|(b, a)| b - a);
    let load_after = load_average();
    let r2 = explained_variance(&outcome.parameters, &dataset).map_err(|e| e.to_string())?;
    let epochs_run = outcome.history.len();
    let epoch_s = train_s / epochs_run as f64;
    let budget_ratio = train_s / BUDGET_S;
    let mut budgets = Vec::new();
    if !args.mode.smoke {
        budgets.push(json!({
            "what": "etna-train on one 120 s drive (1200 MPC cycles at 10 Hz) [s]",
            "value": train_s, "budget": format!("≤ {BUDGET_S}"), "met": train_s <= BUDGET_S,
        }));
    }
    let md = format!(
        "etna-train on a synthetic drive of {seconds:.0} s at {RATE_HZ:.0} Hz ({} cycles): {} training and {} validation \
         windows of l = {SEQUENCE} × n_γ = {FEATURES}; defaults (AdamW lr {}, batch {}, patience {}, ≤ {epochs} epochs), \
         candle CPU. Baseline: one forward pass of candle over the training windows (dropout off, no gradients), \
         {:.1} ms median.\n\n\
         | | value |\n|---|---|\n\
         | training wall time | {train_s:.2} s |\n\
         | training CPU time (user + system, all threads) | {} |\n\
         | load average (1 min) before, after | {}, {} |\n\
         | epochs run (kept) | {epochs_run} ({}){} |\n\
         | per epoch | {:.1} ms |\n\
         | per epoch / one forward pass (baseline) | {:.1} |\n\
         | training / budget {BUDGET_S:.0} s | {budget_ratio:.3} |\n\
         | validation loss (standardised MSE) | {:.4} |\n\
         | validation R² x, y, θ | {:.3}, {:.3}, {:.3} |\n",
        drive.cycles,
        dataset.train_len(),
        dataset.validation_len(),
        options.learning_rate,
        options.batch,
        options.patience,
        1e3 * baseline_s,
        train_cpu_s.map_or("–".into(), |c| format!("{c:.2} s")),
        load_before.map_or("–".into(), |l| format!("{l:.2}")),
        load_after.map_or("–".into(), |l| format!("{l:.2}")),
        outcome.best.epoch,
        if outcome.stopped_early {
            ", early stop"
        } else {
            ""
        },
        1e3 * epoch_s,
        epoch_s / baseline_s,
        outcome.best.validation,
        r2[0],
        r2[1],
        r2[2],
    );
    Ok(json!({
        "bench": "train",
        "title": "Compute: training the residual network (etna-train, one 120 s drive)",
        "smoke": args.mode.smoke,
        "drive_s": seconds,
        "cycles": drive.cycles,
        "train_windows": dataset.train_len(),
        "validation_windows": dataset.validation_len(),
        "train_s": train_s,
        "train_cpu_s": train_cpu_s,
        "load_average_before": load_before,
        "load_average_after": load_after,
        "epochs_run": epochs_run,
        "best_epoch": outcome.best.epoch,
        "stopped_early": outcome.stopped_early,
        "epoch_s": epoch_s,
        "baseline_forward_pass_s": baseline_s,
        "ratios": [
            {"ratio": "epoch/forward_pass", "value": epoch_s / baseline_s},
            {"ratio": "train/budget", "value": budget_ratio},
        ],
        "validation_loss": outcome.best.validation,
        "validation_r2": r2,
        "budgets": budgets,
        "markdown": md,
    }))
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    finish("train_bench", args.mode.json, run(&args))
}
