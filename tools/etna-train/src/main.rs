//! `etna-train`: trains the LB-MPC residual network on recorded drives.
//!
//! ```text
//! etna-train RECORDING.mcap [RECORDING2.mcap …] --out WEIGHTS.safetensors
//!            [--epochs E] [--batch B] [--lr LR] [--patience P] [--seed S]
//!            [--validation-fraction F] [--curve PNG] [--quiet]
//! etna-train --add RECORDING [--add …] --from WEIGHTS --out NEW [options]
//! ```
//! With `--from`, the recordings listed in WEIGHTS' metadata are trained on
//! again together with the added ones (retraining with added drives, Drive 6
//! of Exp. 4.2), with WEIGHTS' hyper-parameters unless given here.

use clap::Parser;
use etna_train::learning_curve::plot_learning_curve;
use etna_train::training::{explained_variance, Initialization};
use etna_train::{
    read_trained_weights, train, write_trained_weights, Dataset, SplitOptions, TrainOptions,
    TrainingProvenance,
};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "etna-train",
    about = "Trains the LB-MPC residual network NN(Γ_k) (§4.2.1) on recorded drives (MCAP, etna/obc/lbmpc)",
    after_help = "Retraining with added drives: etna-train --add NEW.mcap --from OLD.safetensors --out NEW.safetensors, \
                  then hot-reload NEW.safetensors in dnn_inference."
)]
struct Args {
    /// Recordings to train on.
    recordings: Vec<PathBuf>,
    /// Weights file to write (safetensors).
    #[arg(long)]
    out: PathBuf,
    /// Recording to add to those WEIGHTS (`--from`) was trained on; repeatable.
    #[arg(long = "add", value_name = "RECORDING", requires = "from")]
    add: Vec<PathBuf>,
    /// Earlier weights: their recordings and hyper-parameters are reused.
    #[arg(long, value_name = "WEIGHTS")]
    from: Option<PathBuf>,
    /// Epoch limit [default: 200].
    #[arg(long)]
    epochs: Option<usize>,
    /// Mini-batch size [default: 64].
    #[arg(long)]
    batch: Option<usize>,
    /// AdamW learning rate [default: 0.003].
    #[arg(long)]
    lr: Option<f64>,
    /// Early stopping: epochs without a better validation loss [default: 20].
    #[arg(long)]
    patience: Option<usize>,
    /// Seed of initialisation, shuffling and dropout [default: 1].
    #[arg(long)]
    seed: Option<u64>,
    /// Share of the windows held out for validation [default: 0.2].
    #[arg(long)]
    validation_fraction: Option<f64>,
    /// Learning-curve PNG [default: OUT with extension .learning_curve.png].
    #[arg(long)]
    curve: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("etna-train: {message}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: Args) -> Result<(), String> {
    let previous = match &args.from {
        Some(path) => Some(read_trained_weights(path)?.1),
        None => None,
    };
    let mut recordings: Vec<PathBuf> = previous
        .as_ref()
        .map(|p| p.recordings.clone())
        .unwrap_or_default();
    for r in args.recordings.iter().chain(&args.add) {
        let canonical = std::fs::canonicalize(r)
            .map_err(|e| format!("{}: cannot open recording: {e}", r.display()))?;
        if !recordings.contains(&canonical) {
            recordings.push(canonical);
        }
    }
    if recordings.is_empty() {
        return Err("no recording given (etna-train RECORDING.mcap … --out WEIGHTS)".into());
    }
    if let Some(missing) = recordings.iter().find(|r| !r.exists()) {
        return Err(format!(
            "{}: recording listed in {} no longer exists",
            missing.display(),
            args.from.as_deref().unwrap_or(Path::new("?")).display()
        ));
    }
    let defaults = TrainOptions::default();
    let old = previous.as_ref();
    let options = TrainOptions {
        epochs: args
            .epochs
            .or(old.map(|o| o.max_epochs))
            .unwrap_or(defaults.epochs),
        batch: args
            .batch
            .or(old.map(|o| o.batch))
            .unwrap_or(defaults.batch),
        learning_rate: args
            .lr
            .or(old.map(|o| o.learning_rate))
            .unwrap_or(defaults.learning_rate),
        patience: args
            .patience
            .or(old.map(|o| o.patience))
            .unwrap_or(defaults.patience),
        seed: args.seed.or(old.map(|o| o.seed)).unwrap_or(defaults.seed),
        progress: !args.quiet,
        ..defaults
    };
    let split = SplitOptions {
        validation_fraction: args
            .validation_fraction
            .or(old.map(|o| o.validation_fraction))
            .unwrap_or(SplitOptions::default().validation_fraction),
    };
    if options.epochs == 0 || options.batch == 0 || options.patience == 0 {
        return Err("--epochs, --batch and --patience must be positive".into());
    }
    if !(options.learning_rate > 0.0 && options.learning_rate.is_finite()) {
        return Err(format!("--lr {} must be positive", options.learning_rate));
    }
    let dataset = Dataset::from_recordings(&recordings, split).map_err(|e| e.to_string())?;
    for r in &dataset.recordings {
        println!(
            "{}: {} cycles ({} without MPC prediction), {} run(s), {} windows",
            r.path.display(),
            r.cycles,
            r.cycles_without_prediction,
            r.runs,
            r.windows
        );
    }
    println!(
        "windows: {} training, {} validation, {} dropped (sharing cycles with validation)",
        dataset.train_len(),
        dataset.validation_len(),
        dataset.dropped_windows
    );
    let outcome = train(&dataset, &options, Initialization::Fresh).map_err(|e| e.to_string())?;
    let r2 = explained_variance(&outcome.parameters, &dataset).map_err(|e| e.to_string())?;
    let provenance = TrainingProvenance::of(recordings, &dataset, split, &options, &outcome);
    write_trained_weights(&args.out, &outcome.parameters, &provenance)
        .map_err(|e| e.to_string())?;
    let curve = args.curve.clone().unwrap_or_else(|| {
        let mut name = args.out.file_stem().unwrap_or_default().to_os_string();
        name.push(".learning_curve.png");
        args.out.with_file_name(name)
    });
    plot_learning_curve(&curve, &outcome.history, outcome.best.epoch)?;
    println!(
        "trained {} epochs in {:.1} s{}; kept epoch {}: train loss {:.4}, validation loss {:.4} \
         (standardised MSE; the targets' variance is 1); validation R² x {:.3}, y {:.3}, θ {:.3}",
        outcome.history.len(),
        outcome.wall_s,
        if outcome.stopped_early {
            " (early stop)"
        } else {
            ""
        },
        outcome.best.epoch,
        outcome.best.train,
        outcome.best.validation,
        r2[0],
        r2[1],
        r2[2]
    );
    println!("wrote {} and {}", args.out.display(), curve.display());
    Ok(())
}
