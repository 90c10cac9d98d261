//! What a weights file records about its training, for `--add`: the
//! recordings trained on (metadata key `recordings`, a JSON array of paths)
//! and the hyper-parameters and losses (key `training`, JSON), beside the
//! `format` key that etna-learning's writer sets. The file itself is
//! etna-learning's ([`etna_learning::write_weights`],
//! [`etna_learning::read_parameters`]).

use crate::dataset::{Dataset, SplitOptions};
use crate::training::{TrainOptions, TrainOutcome};
use etna_learning::{read_parameters, write_weights, NetworkParameters, WeightsError};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Metadata key of the recordings trained on.
pub const RECORDINGS_KEY: &str = "recordings";
/// Metadata key of the training record.
pub const TRAINING_KEY: &str = "training";
/// Metadata key of the program that wrote the file.
pub const PRODUCER_KEY: &str = "producer";

/// How the weights were trained, and on what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingProvenance {
    /// Recordings trained on, in order (metadata key `recordings`).
    #[serde(skip)]
    pub recordings: Vec<PathBuf>,
    /// Epochs run.
    pub epochs_run: usize,
    /// Epoch (1-based) whose weights were kept: the best validation loss.
    pub best_epoch: usize,
    /// Mean training loss (standardised MSE, dropout on) of the best epoch.
    pub train_loss: f64,
    /// Validation loss (standardised MSE) of the best epoch.
    pub validation_loss: f64,
    /// Training windows.
    pub train_windows: usize,
    /// Validation windows.
    pub validation_windows: usize,
    /// AdamW learning rate.
    pub learning_rate: f64,
    /// Mini-batch size.
    pub batch: usize,
    /// Early-stopping patience, epochs.
    pub patience: usize,
    /// Epoch limit.
    pub max_epochs: usize,
    /// Validation share.
    pub validation_fraction: f64,
    /// Seed of initialisation, shuffling and dropout.
    pub seed: u64,
    /// Wall time of the training, s.
    pub training_s: f64,
}

impl TrainingProvenance {
    /// The record of `outcome`, trained on `recordings` (the dataset's
    /// files) with `split` and `options`.
    pub fn of(
        recordings: Vec<PathBuf>,
        dataset: &Dataset,
        split: SplitOptions,
        options: &TrainOptions,
        outcome: &TrainOutcome,
    ) -> Self {
        Self {
            recordings,
            epochs_run: outcome.history.len(),
            best_epoch: outcome.best.epoch,
            train_loss: outcome.best.train,
            validation_loss: outcome.best.validation,
            train_windows: dataset.train_len(),
            validation_windows: dataset.validation_len(),
            learning_rate: options.learning_rate,
            batch: options.batch,
            patience: options.patience,
            max_epochs: options.epochs,
            validation_fraction: split.validation_fraction,
            seed: options.seed,
            training_s: outcome.wall_s,
        }
    }

    /// The metadata entries of the weights file.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        let recordings: Vec<String> = self
            .recordings
            .iter()
            .map(|r| r.display().to_string())
            .collect();
        BTreeMap::from([
            (
                RECORDINGS_KEY.to_string(),
                serde_json::to_string(&recordings).expect("strings serialise"),
            ),
            (
                TRAINING_KEY.to_string(),
                serde_json::to_string(self).expect("provenance serialises"),
            ),
            (
                PRODUCER_KEY.to_string(),
                concat!("etna-train ", env!("CARGO_PKG_VERSION")).to_string(),
            ),
        ])
    }

    /// The provenance in `metadata`; the reason when a key is missing or malformed.
    pub fn from_metadata(metadata: &BTreeMap<String, String>) -> Result<Self, String> {
        let get = |key: &str| {
            metadata.get(key).ok_or_else(|| {
                format!("has no __metadata__ `{key}` (not written by etna-train, cannot be used with --from)")
            })
        };
        let mut p: Self = serde_json::from_str(get(TRAINING_KEY)?)
            .map_err(|e| format!("__metadata__ `{TRAINING_KEY}`: {e}"))?;
        p.recordings = serde_json::from_str(get(RECORDINGS_KEY)?)
            .map_err(|e| format!("__metadata__ `{RECORDINGS_KEY}`: {e}"))?;
        Ok(p)
    }
}

/// Writes trained parameters with their provenance (etna-learning's writer:
/// atomic, validated).
pub fn write_trained_weights(
    path: &Path,
    parameters: &NetworkParameters,
    provenance: &TrainingProvenance,
) -> Result<(), WeightsError> {
    write_weights(parameters, &provenance.metadata(), path)
}

/// Reads a weights file written by etna-train: the parameters (validated by
/// etna-learning's reader) and the provenance; errors name the file.
pub fn read_trained_weights(
    path: &Path,
) -> Result<(NetworkParameters, TrainingProvenance), String> {
    let (parameters, metadata) = read_parameters(path).map_err(|e| e.to_string())?;
    let provenance = TrainingProvenance::from_metadata(&metadata)
        .map_err(|reason| format!("weights file {}: {reason}", path.display()))?;
    Ok((parameters, provenance))
}
