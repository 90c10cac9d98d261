//! Training of the residual network: AdamW on shuffled mini-batches of the
//! standardised windows, MSE loss, early stopping on the validation loss
//! (the weights of the best epoch are kept).

use crate::dataset::Dataset;
use crate::network::{network_parameters, set_variables, DropoutMasks, ResidualNetwork};
use candle_core::{Device, Result, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW, VarMap};
use etna_learning::{NetworkParameters, FEATURES, INPUTS, OUTPUTS, SEQUENCE};
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Windows per forward pass when evaluating the validation loss.
const EVALUATION_BATCH: usize = 4096;

/// Hyper-parameters of one training.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// Epoch limit.
    pub epochs: usize,
    /// Mini-batch size.
    pub batch: usize,
    /// AdamW learning rate.
    pub learning_rate: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// Stop after this many epochs without a better validation loss.
    pub patience: usize,
    /// Seed of initialisation, shuffling and dropout.
    pub seed: u64,
    /// Show a progress bar on stderr (hidden when it is not a terminal).
    pub progress: bool,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            epochs: 200,
            batch: 64,
            learning_rate: 3e-3,
            weight_decay: 0.01,
            patience: 20,
            seed: 1,
            progress: false,
        }
    }
}

/// Losses of one epoch (standardised MSE over all 3N outputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpochLosses {
    /// 1-based epoch.
    pub epoch: usize,
    /// Mean mini-batch loss, dropout active.
    pub train: f64,
    /// Loss on the validation windows, dropout off.
    pub validation: f64,
}

/// Result of a training.
pub struct TrainOutcome {
    /// Parameters of the best epoch with the dataset's standardisation:
    /// what the weights file holds.
    pub parameters: NetworkParameters,
    /// Losses per epoch run.
    pub history: Vec<EpochLosses>,
    /// The epoch whose parameters were kept.
    pub best: EpochLosses,
    /// `true` if the patience ran out before the epoch limit.
    pub stopped_early: bool,
    /// Wall time, s.
    pub wall_s: f64,
}

/// Initial parameters: fresh (seeded, PyTorch's initialisation) or given.
pub enum Initialization<'a> {
    /// U(±1/√fan-in) from the seed.
    Fresh,
    /// Continue from the weights and biases of these parameters.
    From(&'a NetworkParameters),
}

/// Trains a network on `dataset`.
pub fn train(
    dataset: &Dataset,
    options: &TrainOptions,
    init: Initialization<'_>,
) -> Result<TrainOutcome> {
    let start = Instant::now();
    let device = Device::Cpu;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let varmap = VarMap::new();
    let network = ResidualNetwork::init(&varmap, &mut rng, &device)?;
    if let Initialization::From(parameters) = init {
        set_variables(&varmap, parameters, &device)?;
    }
    let mut optimizer = AdamW::new(
        varmap.all_vars(),
        ParamsAdamW {
            lr: options.learning_rate,
            weight_decay: options.weight_decay,
            ..ParamsAdamW::default()
        },
    )?;
    let n_train = dataset.train_len();
    let batch = options.batch.clamp(1, n_train);
    let validation_x = Tensor::from_slice(
        &dataset.validation_features,
        (dataset.validation_len(), SEQUENCE, FEATURES),
        &device,
    )?;
    let validation_y = Tensor::from_slice(
        &dataset.validation_targets,
        (dataset.validation_len(), OUTPUTS),
        &device,
    )?;
    let bar = if options.progress {
        ProgressBar::new(options.epochs as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} epoch {pos}/{len} [{elapsed_precise}] {msg}")
            .expect("valid template"),
    );
    let mut order: Vec<usize> = (0..n_train).collect();
    let mut batch_x = vec![0.0f32; batch * INPUTS];
    let mut batch_y = vec![0.0f32; batch * OUTPUTS];
    let mut history = Vec::new();
    let mut best: Option<(EpochLosses, NetworkParameters)> = None;
    let mut since_best = 0;
    for epoch in 1..=options.epochs {
        order.shuffle(&mut rng);
        let mut loss_sum = 0.0;
        for chunk in order.chunks(batch) {
            let b = chunk.len();
            for (row, &w) in chunk.iter().enumerate() {
                batch_x[row * INPUTS..(row + 1) * INPUTS]
                    .copy_from_slice(&dataset.train_features[w * INPUTS..(w + 1) * INPUTS]);
                batch_y[row * OUTPUTS..(row + 1) * OUTPUTS]
                    .copy_from_slice(&dataset.train_targets[w * OUTPUTS..(w + 1) * OUTPUTS]);
            }
            let x = Tensor::from_slice(&batch_x[..b * INPUTS], (b, SEQUENCE, FEATURES), &device)?;
            let y = Tensor::from_slice(&batch_y[..b * OUTPUTS], (b, OUTPUTS), &device)?;
            let masks = DropoutMasks::draw(b, &mut rng, &device)?;
            let prediction = network.forward(&x, Some(&masks))?;
            let loss = candle_nn::loss::mse(&prediction, &y)?;
            optimizer.backward_step(&loss)?;
            loss_sum += f64::from(loss.to_scalar::<f32>()?) * b as f64;
        }
        let losses = EpochLosses {
            epoch,
            train: loss_sum / n_train as f64,
            validation: evaluate(&network, &validation_x, &validation_y)?,
        };
        history.push(losses);
        bar.set_position(epoch as u64);
        bar.set_message(format!(
            "train {:.4} validation {:.4}",
            losses.train, losses.validation
        ));
        let improved = best
            .as_ref()
            .is_none_or(|(b, _)| losses.validation < b.validation);
        if improved {
            best = Some((
                losses,
                network_parameters(&varmap, &dataset.standardization)?,
            ));
            since_best = 0;
        } else {
            since_best += 1;
            if since_best >= options.patience {
                break;
            }
        }
    }
    bar.finish_and_clear();
    let (best, parameters) = best.expect("at least one epoch runs");
    let stopped_early = history.len() < options.epochs;
    Ok(TrainOutcome {
        parameters,
        history,
        best,
        stopped_early,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

/// Standardised MSE of `network` on `x`, `y`, dropout off.
pub fn evaluate(network: &ResidualNetwork, x: &Tensor, y: &Tensor) -> Result<f64> {
    let n = x.dim(0)?;
    let mut sum = 0.0;
    let mut start = 0;
    while start < n {
        let len = EVALUATION_BATCH.min(n - start);
        let prediction = network.forward(&x.narrow(0, start, len)?, None)?;
        let loss = candle_nn::loss::mse(&prediction, &y.narrow(0, start, len)?)?;
        sum += f64::from(loss.to_scalar::<f32>()?) * len as f64;
        start += len;
    }
    Ok(sum / n as f64)
}

/// R² of the validation windows per error component (x, y, θ), pooled over
/// the N horizon steps: 1 − SSE / SST in standardised units.
pub fn explained_variance(parameters: &NetworkParameters, dataset: &Dataset) -> Result<[f64; 3]> {
    let device = Device::Cpu;
    let network = ResidualNetwork::from_parameters(parameters, &device)?;
    let n = dataset.validation_len();
    let x = Tensor::from_slice(
        &dataset.validation_features,
        (n, SEQUENCE, FEATURES),
        &device,
    )?;
    let prediction: Vec<f32> = network.forward(&x, None)?.flatten_all()?.to_vec1()?;
    let y = &dataset.validation_targets;
    let mut r2 = [0.0; 3];
    for (c, r) in r2.iter_mut().enumerate() {
        let column = |v: &[f32]| -> Vec<f64> {
            v.chunks_exact(OUTPUTS)
                .flat_map(|row| row.iter().skip(c).step_by(3).map(|&e| f64::from(e)))
                .collect()
        };
        let (actual, predicted) = (column(y), column(&prediction));
        let mean = actual.iter().sum::<f64>() / actual.len() as f64;
        let sst: f64 = actual.iter().map(|a| (a - mean).powi(2)).sum();
        let sse: f64 = actual
            .iter()
            .zip(&predicted)
            .map(|(a, p)| (a - p).powi(2))
            .sum();
        *r = 1.0 - sse / sst.max(f64::MIN_POSITIVE);
    }
    Ok(r2)
}
