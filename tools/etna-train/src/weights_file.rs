//! The weights file of the residual network: safetensors, F32, with the
//! PyTorch `state_dict` names of [`NetworkShape::parameters`] and the four
//! standardisation buffers (`standardization.feature_mean` [n_γ],
//! `…feature_std` [n_γ], `…target_mean` [3N], `…target_std` [3N]); the header
//! metadata holds `format` = `etna.lbmpc_residual.v1`, the layer sizes, the
//! recordings trained on (for `--add`) and the training's numbers.

use crate::network::{NetworkShape, SHAPE};
use crate::standardization::Standardization;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Value of the `format` metadata key.
pub const FORMAT: &str = "etna.lbmpc_residual.v1";

/// Names of the standardisation buffers, in file order.
pub const STANDARDIZATION_NAMES: [&str; 4] = [
    "standardization.feature_mean",
    "standardization.feature_std",
    "standardization.target_mean",
    "standardization.target_std",
];

/// How the weights were trained (metadata key `training`, JSON), and on what
/// (metadata key `recordings`, a JSON array of paths).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingProvenance {
    /// Recordings trained on, in order.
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

/// Everything a weights file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightsFile {
    /// Trainable parameters, in [`NetworkShape::parameters`] order.
    pub parameters: Vec<(String, Vec<f32>)>,
    /// Feature and target standardisation.
    pub standardization: Standardization,
    /// Training record.
    pub provenance: TrainingProvenance,
}

/// Why a weights file cannot be written or used.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightsError {
    /// Weights file.
    pub path: PathBuf,
    /// What is wrong.
    pub reason: String,
}

impl std::fmt::Display for WeightsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for WeightsError {}

fn expected_tensors(shape: &NetworkShape) -> Vec<(String, Vec<usize>)> {
    let mut all: Vec<(String, Vec<usize>)> = shape
        .parameters()
        .into_iter()
        .map(|(n, s)| (n.to_string(), s))
        .collect();
    for (name, len) in STANDARDIZATION_NAMES.iter().zip([
        shape.features,
        shape.features,
        shape.outputs,
        shape.outputs,
    ]) {
        all.push((name.to_string(), vec![len]));
    }
    all
}

fn standardization_values(s: &Standardization) -> [&[f32]; 4] {
    [
        &s.feature_mean,
        &s.feature_std,
        &s.target_mean,
        &s.target_std,
    ]
}

/// Writes `weights` to `path` (atomically: a temporary file renamed over it,
/// so that a hot-reloading reader never sees half a file).
pub fn write_weights(path: &Path, weights: &WeightsFile) -> Result<(), WeightsError> {
    let fail = |reason: String| WeightsError {
        path: path.to_path_buf(),
        reason,
    };
    let mut values: HashMap<&str, &[f32]> = weights
        .parameters
        .iter()
        .map(|(n, v)| (n.as_str(), v.as_slice()))
        .collect();
    for (name, v) in STANDARDIZATION_NAMES
        .iter()
        .zip(standardization_values(&weights.standardization))
    {
        values.insert(name, v);
    }
    let mut bytes: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for (name, shape) in expected_tensors(&SHAPE) {
        let v = values
            .get(name.as_str())
            .ok_or_else(|| fail(format!("tensor {name} missing")))?;
        let n: usize = shape.iter().product();
        if v.len() != n {
            return Err(fail(format!(
                "tensor {name} has {} values, its shape {shape:?} needs {n}",
                v.len()
            )));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(fail(format!("tensor {name} holds {} at {i}", v[i])));
        }
        bytes.push((
            name,
            shape,
            v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        ));
    }
    let views = bytes
        .iter()
        .map(|(name, shape, b)| {
            TensorView::new(Dtype::F32, shape.clone(), b)
                .map(|view| (name.clone(), view))
                .map_err(|e| fail(format!("tensor {name}: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let p = &weights.provenance;
    let recordings: Vec<String> = p
        .recordings
        .iter()
        .map(|r| r.display().to_string())
        .collect();
    let metadata: HashMap<String, String> = [
        ("format", FORMAT.to_string()),
        ("n_features", SHAPE.features.to_string()),
        ("sequence_length", SHAPE.sequence.to_string()),
        ("hidden", SHAPE.hidden.to_string()),
        ("dense", SHAPE.dense.to_string()),
        ("n_outputs", SHAPE.outputs.to_string()),
        ("dropout", SHAPE.dropout.to_string()),
        (
            "recordings",
            serde_json::to_string(&recordings).expect("strings serialise"),
        ),
        (
            "training",
            serde_json::to_string(p).expect("provenance serialises"),
        ),
        (
            "producer",
            concat!("etna-train ", env!("CARGO_PKG_VERSION")).to_string(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let file_name = path
        .file_name()
        .ok_or_else(|| fail("not a file name".into()))?;
    let tmp = path.with_file_name(format!(".{}.tmp", file_name.to_string_lossy()));
    safetensors::serialize_to_file(views, Some(metadata), &tmp)
        .map_err(|e| fail(format!("cannot write {}: {e}", tmp.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| fail(format!("cannot rename {}: {e}", tmp.display())))
}

/// Reads and checks a weights file: the format, every expected tensor with
/// its shape and dtype F32, no other tensor, finite values, positive stds.
pub fn read_weights(path: &Path) -> Result<WeightsFile, WeightsError> {
    let fail = |reason: String| WeightsError {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read: {e}")))?;
    let (_, header) = SafeTensors::read_metadata(&bytes)
        .map_err(|e| fail(format!("not a safetensors file: {e}")))?;
    let metadata = header.metadata().clone().unwrap_or_default();
    match metadata.get("format") {
        Some(f) if f == FORMAT => {}
        other => {
            return Err(fail(format!(
                "metadata format is {other:?}, expected {FORMAT:?}"
            )))
        }
    }
    let file = SafeTensors::deserialize(&bytes)
        .map_err(|e| fail(format!("not a safetensors file: {e}")))?;
    let expected = expected_tensors(&SHAPE);
    for name in file.names() {
        if !expected.iter().any(|(n, _)| n == name) {
            return Err(fail(format!("unexpected tensor {name}")));
        }
    }
    let mut values = HashMap::new();
    for (name, shape) in &expected {
        let view = file
            .tensor(name)
            .map_err(|_| fail(format!("tensor {name} missing")))?;
        if view.dtype() != Dtype::F32 || view.shape() != shape.as_slice() {
            return Err(fail(format!(
                "tensor {name} is {:?} {:?}, expected F32 {shape:?}",
                view.dtype(),
                view.shape()
            )));
        }
        let v: Vec<f32> = view
            .data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(fail(format!("tensor {name} holds {} at {i}", v[i])));
        }
        values.insert(name.clone(), v);
    }
    let mut take = |name: &str| values.remove(name).expect("checked above");
    let standardization = Standardization {
        feature_mean: take(STANDARDIZATION_NAMES[0]),
        feature_std: take(STANDARDIZATION_NAMES[1]),
        target_mean: take(STANDARDIZATION_NAMES[2]),
        target_std: take(STANDARDIZATION_NAMES[3]),
    };
    for (name, std) in [
        (STANDARDIZATION_NAMES[1], &standardization.feature_std),
        (STANDARDIZATION_NAMES[3], &standardization.target_std),
    ] {
        if let Some(i) = std.iter().position(|s| *s <= 0.0) {
            return Err(fail(format!("{name}[{i}] = {} is not positive", std[i])));
        }
    }
    let parameters = SHAPE
        .parameters()
        .into_iter()
        .map(|(name, _)| (name.to_string(), take(name)))
        .collect();
    let mut provenance: TrainingProvenance = metadata
        .get("training")
        .ok_or_else(|| fail("metadata `training` missing".into()))
        .and_then(|t| {
            serde_json::from_str(t).map_err(|e| fail(format!("metadata `training`: {e}")))
        })?;
    provenance.recordings = metadata
        .get("recordings")
        .ok_or_else(|| fail("metadata `recordings` missing".into()))
        .and_then(|r| {
            serde_json::from_str::<Vec<PathBuf>>(r)
                .map_err(|e| fail(format!("metadata `recordings`: {e}")))
        })?;
    Ok(WeightsFile {
        parameters,
        standardization,
        provenance,
    })
}
