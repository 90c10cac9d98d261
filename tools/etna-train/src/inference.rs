//! candle's forward pass over trained parameters, end to end: raw Γ_k →
//! standardised → network (dropout off) → de-standardised E, Eq. (4.60).
//! The reference that etna-learning's allocation-free forward pass
//! ([`etna_learning::Network`]) is checked against.

use crate::network::ResidualNetwork;
use crate::standardization::Standardization;
use candle_core::{Device, Result, Tensor};
use etna_learning::{NetworkParameters, FEATURES, INPUTS, OUTPUTS, SEQUENCE};

/// The network of trained parameters on candle's CPU device.
pub struct CandleForward {
    network: ResidualNetwork,
    standardization: Standardization,
    device: Device,
}

impl CandleForward {
    /// Builds the network from the parameters' weights and statistics.
    pub fn new(p: &NetworkParameters) -> Result<Self> {
        let device = Device::Cpu;
        Ok(Self {
            network: ResidualNetwork::from_parameters(p, &device)?,
            standardization: Standardization::of(p),
            device,
        })
    }

    /// NN(Γ) for raw (not standardised) feature matrices, row-major
    /// B × l × n_γ → B × 3N, step-major.
    pub fn predict(&self, raw_sequences: &[f32]) -> Result<Vec<f32>> {
        let batch = raw_sequences.len() / INPUTS;
        let mut x = raw_sequences.to_vec();
        self.standardization.apply_features(&mut x);
        let x = Tensor::from_vec(x, (batch, SEQUENCE, FEATURES), &self.device)?;
        let mut e: Vec<f32> = self.network.forward(&x, None)?.flatten_all()?.to_vec1()?;
        let s = &self.standardization;
        for row in e.chunks_exact_mut(OUTPUTS) {
            for ((v, m), sd) in row.iter_mut().zip(&s.target_mean).zip(&s.target_std) {
                *v = *v * sd + m;
            }
        }
        Ok(e)
    }
}
