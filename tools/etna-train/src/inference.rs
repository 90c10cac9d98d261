//! candle's forward pass over a weights file, end to end: raw Γ_k →
//! standardised → network (dropout off) → de-standardised E, Eq. (4.60).
//! The reference that `dnn_inference`'s allocation-free forward is checked
//! against.

use crate::features::{INPUTS, OUTPUTS};
use crate::network::{ResidualNetwork, SHAPE};
use crate::weights_file::WeightsFile;
use candle_core::{Device, Result, Tensor};
use std::collections::HashMap;

/// The network of a weights file on candle's CPU device.
pub struct CandleForward {
    network: ResidualNetwork,
    weights: WeightsFile,
    device: Device,
}

impl CandleForward {
    /// Builds the network from the file's parameters.
    pub fn new(weights: &WeightsFile) -> Result<Self> {
        let device = Device::Cpu;
        let mut tensors = HashMap::new();
        for ((name, shape), (given, values)) in SHAPE.parameters().iter().zip(&weights.parameters) {
            if name != given {
                candle_core::bail!("parameter {given} where {name} was expected");
            }
            tensors.insert(
                name.to_string(),
                Tensor::from_slice(values, shape.as_slice(), &device)?,
            );
        }
        Ok(Self {
            network: ResidualNetwork::from_tensors(tensors, &device)?,
            weights: weights.clone(),
            device,
        })
    }

    /// NN(Γ) for raw (not standardised) feature matrices, row-major
    /// B × l × n_γ → B × 3N, step-major.
    pub fn predict(&self, raw_sequences: &[f32]) -> Result<Vec<f32>> {
        let batch = raw_sequences.len() / INPUTS;
        let mut x = raw_sequences.to_vec();
        self.weights.standardization.apply_features(&mut x);
        let x = Tensor::from_vec(x, (batch, SHAPE.sequence, SHAPE.features), &self.device)?;
        let mut e: Vec<f32> = self.network.forward(&x, None)?.flatten_all()?.to_vec1()?;
        let s = &self.weights.standardization;
        for row in e.chunks_exact_mut(OUTPUTS) {
            for ((v, m), sd) in row.iter_mut().zip(&s.target_mean).zip(&s.target_std) {
                *v = *v * sd + m;
            }
        }
        Ok(e)
    }
}
