//! The weights file: safetensors with the PyTorch `state_dict` names of
//! [`TENSOR_SHAPES`] (modules `lstm`, `dense1`, `dense2`, `standardization`),
//! every tensor F32, and `__metadata__` {"format": [`WEIGHTS_FORMAT`], …}.
//!
//! A file is refused, with its path, the tensor and what is wrong, when a
//! name is missing or unknown, a shape or dtype differs, a value is NaN or
//! infinite, or a standard deviation is ≤ 0.

use crate::network::{Network, NetworkParameters, TENSOR_SHAPES};
use safetensors::tensor::TensorView;
use safetensors::{Dtype, SafeTensors};
use std::collections::{BTreeMap, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};

/// Environment variable naming a weights file that replaces the scenario's
/// (`[controller.lbmpc] weights`, `[dnn_inference] weights`) in both runners:
/// `ETNA_LBMPC_WEIGHTS=FILE etna-deploy sim …` or `… etna-deploy run …`
/// (the graph's processes inherit it). A relative path is relative to the
/// working directory.
pub const WEIGHTS_OVERRIDE_ENV: &str = "ETNA_LBMPC_WEIGHTS";

/// The weights file of [`WEIGHTS_OVERRIDE_ENV`], if it is set and not empty.
pub fn weights_override() -> Option<PathBuf> {
    std::env::var_os(WEIGHTS_OVERRIDE_ENV)
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
}

/// `__metadata__["format"]` of an etna weights file.
pub const WEIGHTS_FORMAT: &str = "etna.lbmpc_residual.v1";

/// Why a weights file (or a parameter set) was refused.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightsError {
    /// The file, when the parameters came from one.
    pub file: Option<PathBuf>,
    /// The tensor at fault, if one is.
    pub tensor: Option<String>,
    /// What is wrong.
    pub reason: String,
}

impl WeightsError {
    pub(crate) fn tensor(name: &str, reason: String) -> Self {
        Self {
            file: None,
            tensor: Some(name.to_string()),
            reason,
        }
    }

    fn file_level(reason: String) -> Self {
        Self {
            file: None,
            tensor: None,
            reason,
        }
    }

    fn in_file(mut self, path: &Path) -> Self {
        self.file = Some(path.to_path_buf());
        self
    }
}

impl fmt::Display for WeightsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.file {
            Some(p) => write!(f, "weights file {}: ", p.display())?,
            None => write!(f, "weights: ")?,
        }
        if let Some(t) = &self.tensor {
            write!(f, "tensor `{t}` ")?;
        }
        write!(f, "{}", self.reason)
    }
}

impl std::error::Error for WeightsError {}

fn dtype_name(d: Dtype) -> String {
    format!("{d:?}")
}

/// The parameters and the metadata of a safetensors buffer, validated.
pub fn parse_weights(
    bytes: &[u8],
) -> Result<(NetworkParameters, BTreeMap<String, String>), WeightsError> {
    let (_, header) = SafeTensors::read_metadata(bytes)
        .map_err(|e| WeightsError::file_level(format!("is not a safetensors file: {e}")))?;
    let metadata: BTreeMap<String, String> = header
        .metadata()
        .as_ref()
        .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
        .unwrap_or_default();
    match metadata.get("format") {
        Some(f) if f == WEIGHTS_FORMAT => {}
        Some(f) => {
            return Err(WeightsError::file_level(format!(
                "has __metadata__ format `{f}`, expected `{WEIGHTS_FORMAT}`"
            )))
        }
        None => {
            return Err(WeightsError::file_level(format!(
                "has no __metadata__ format (expected `{WEIGHTS_FORMAT}`)"
            )))
        }
    }
    let file = SafeTensors::deserialize(bytes)
        .map_err(|e| WeightsError::file_level(format!("is not a safetensors file: {e}")))?;
    let mut unknown: Vec<&str> = file
        .names()
        .into_iter()
        .filter(|n| !TENSOR_SHAPES.iter().any(|(name, _)| name == n))
        .collect();
    if !unknown.is_empty() {
        unknown.sort_unstable();
        return Err(WeightsError::tensor(
            unknown[0],
            format!(
                "is not a tensor of the network (unknown: {}; expected exactly: {})",
                unknown.join(", "),
                TENSOR_SHAPES.map(|(n, _)| n).join(", ")
            ),
        ));
    }
    let mut p = NetworkParameters::zeros();
    for (index, (name, shape)) in TENSOR_SHAPES.iter().enumerate() {
        let view = file
            .tensor(name)
            .map_err(|_| WeightsError::tensor(name, "is missing".to_string()))?;
        if view.dtype() != Dtype::F32 {
            return Err(WeightsError::tensor(
                name,
                format!("has dtype {}, expected F32", dtype_name(view.dtype())),
            ));
        }
        if view.shape() != *shape {
            return Err(WeightsError::tensor(
                name,
                format!("has shape {:?}, expected {shape:?}", view.shape()),
            ));
        }
        let values = p.tensor_mut(index);
        for (v, b) in values.iter_mut().zip(view.data().chunks_exact(4)) {
            *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
    }
    p.validate()?;
    Ok((p, metadata))
}

/// Reads and validates the parameters of the weights file `path`.
pub fn read_parameters(
    path: &Path,
) -> Result<(NetworkParameters, BTreeMap<String, String>), WeightsError> {
    let bytes = std::fs::read(path)
        .map_err(|e| WeightsError::file_level(format!("cannot be read: {e}")).in_file(path))?;
    parse_weights(&bytes).map_err(|e| e.in_file(path))
}

/// The network of the weights file `path`.
pub fn load_weights(path: &Path) -> Result<Network, WeightsError> {
    let (p, _) = read_parameters(path)?;
    Network::new(&p).map_err(|e| e.in_file(path))
}

/// The safetensors encoding of `p`, with `__metadata__` = `metadata` plus
/// `format` = [`WEIGHTS_FORMAT`].
pub fn weights_bytes(
    p: &NetworkParameters,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, WeightsError> {
    p.validate()?;
    let bytes: Vec<(&str, &[usize], Vec<u8>)> = p
        .tensors()
        .iter()
        .map(|(name, shape, values)| {
            (
                *name,
                *shape,
                values.iter().flat_map(|v| v.to_le_bytes()).collect(),
            )
        })
        .collect();
    let mut views = Vec::with_capacity(bytes.len());
    for (name, shape, data) in &bytes {
        let view = TensorView::new(Dtype::F32, shape.to_vec(), data)
            .map_err(|e| WeightsError::tensor(name, format!("cannot be encoded: {e}")))?;
        views.push((*name, view));
    }
    let mut info: HashMap<String, String> = metadata.clone().into_iter().collect();
    info.insert("format".into(), WEIGHTS_FORMAT.into());
    safetensors::serialize(views, Some(info))
        .map_err(|e| WeightsError::file_level(format!("cannot be encoded: {e}")))
}

/// Writes `p` to `path` atomically (a temporary file beside it, then a
/// rename), so that dnn_inference never reads half a file.
pub fn write_weights(
    p: &NetworkParameters,
    metadata: &BTreeMap<String, String>,
    path: &Path,
) -> Result<(), WeightsError> {
    let bytes = weights_bytes(p, metadata).map_err(|e| e.in_file(path))?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, &bytes)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| WeightsError::file_level(format!("cannot be written: {e}")).in_file(path))
}
