//! The residual network NN(Γ_k) of §4.2.1–4.2.2 in candle, for training
//! (autodiff) and as the reference forward pass: an LSTM of 25 units over the
//! l feature steps, its last hidden state → dropout → dense (ReLU) → dropout
//! → dense (linear) → the 3N standardised E_i of Eq. (4.60).
//!
//! The sizes, names and shapes are etna-learning's
//! ([`etna_learning::TENSOR_SHAPES`], the PyTorch `state_dict` names of
//! `nn.LSTM(59, 25, batch_first=True)` named `lstm` and `nn.Linear`s named
//! `dense1`, `dense2`); candle's LSTM uses PyTorch's gate order (i, f, g, o)
//! in the row blocks of `weight_ih_l0`/`weight_hh_l0` and both bias vectors,
//! as etna-learning's forward pass does.

use crate::standardization::Standardization;
use candle_core::{DType, Device, Module, Result, Tensor, Var};
use candle_nn::rnn::{lstm, LSTMConfig, LSTM, RNN};
use candle_nn::{linear, Linear, VarBuilder, VarMap};
use etna_learning::{
    NetworkParameters, DENSE, FEATURES, HIDDEN, OUTPUTS, TENSOR_SHAPES, TRAINABLE_TENSORS,
};
use rand::Rng;
use std::collections::HashMap;

/// Drop probability of both dropout layers (training only; they are the
/// identity at inference).
pub const DROPOUT: f32 = 0.2;

/// Names and shapes of the trainable tensors (weights and biases), in
/// etna-learning's order.
pub fn trainable_tensors() -> &'static [(&'static str, &'static [usize])] {
    &TENSOR_SHAPES[..TRAINABLE_TENSORS]
}

/// Dropout keep-masks of one mini-batch, already scaled by 1/(1 − p).
pub struct DropoutMasks {
    /// B × hidden, after the LSTM.
    pub after_lstm: Tensor,
    /// B × dense, after `dense1`.
    pub after_dense1: Tensor,
}

impl DropoutMasks {
    /// Bernoulli(1 − p) masks from `rng`, so that a seed fixes the training.
    pub fn draw(batch: usize, rng: &mut impl Rng, device: &Device) -> Result<Self> {
        let keep = 1.0 - DROPOUT;
        let mut mask = |n: usize, width: usize| {
            let values: Vec<f32> = (0..n * width)
                .map(|_| {
                    if rng.random::<f32>() < keep {
                        1.0 / keep
                    } else {
                        0.0
                    }
                })
                .collect();
            Tensor::from_vec(values, (n, width), device)
        };
        Ok(Self {
            after_lstm: mask(batch, HIDDEN)?,
            after_dense1: mask(batch, DENSE)?,
        })
    }
}

/// The network over candle tensors (for training and as the reference forward).
pub struct ResidualNetwork {
    lstm: LSTM,
    dense1: Linear,
    dense2: Linear,
}

fn weights_error(e: etna_learning::WeightsError) -> candle_core::Error {
    candle_core::Error::Msg(e.to_string())
}

impl ResidualNetwork {
    /// Builds the layers from `vb` (creating the variables of a [`VarMap`]).
    pub fn new(vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            lstm: lstm(FEATURES, HIDDEN, LSTMConfig::default(), vb.pp("lstm"))?,
            dense1: linear(HIDDEN, DENSE, vb.pp("dense1"))?,
            dense2: linear(DENSE, OUTPUTS, vb.pp("dense2"))?,
        })
    }

    /// A network with fresh variables in `varmap`, initialised as PyTorch
    /// does (every LSTM tensor U(−1/√H, 1/√H); each linear layer's weight and
    /// bias U(−1/√in, 1/√in)), from `rng`.
    pub fn init(varmap: &VarMap, rng: &mut impl Rng, device: &Device) -> Result<Self> {
        let network = Self::new(VarBuilder::from_varmap(varmap, DType::F32, device))?;
        let vars = varmap.data().lock().expect("var map lock");
        for (name, shape) in trainable_tensors() {
            // LSTM and dense1 read the hidden state, dense2 the dense layer.
            let fan_in = if name.starts_with("dense2.") {
                DENSE
            } else {
                HIDDEN
            };
            let bound = 1.0 / (fan_in as f32).sqrt();
            let n: usize = shape.iter().product();
            let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
            vars[*name].set(&Tensor::from_vec(values, *shape, device)?)?;
        }
        drop(vars);
        Ok(network)
    }

    /// A network over the fixed weights and biases of `p`.
    pub fn from_parameters(p: &NetworkParameters, device: &Device) -> Result<Self> {
        let mut tensors = HashMap::new();
        for (name, shape, values) in &p.tensors()[..TRAINABLE_TENSORS] {
            tensors.insert(
                name.to_string(),
                Tensor::from_slice(values, *shape, device)?,
            );
        }
        Self::new(VarBuilder::from_tensors(tensors, DType::F32, device))
    }

    /// Standardised E for standardised Γ (B × l × n_γ), with the dropout
    /// layers active when `masks` is given (training) and identity otherwise.
    pub fn forward(&self, sequences: &Tensor, masks: Option<&DropoutMasks>) -> Result<Tensor> {
        let states = self.lstm.seq(sequences)?;
        let mut h = states.last().expect("l ≥ 1 feature steps").h().clone();
        if let Some(m) = masks {
            h = (h * &m.after_lstm)?;
        }
        let mut z = self.dense1.forward(&h)?.relu()?;
        if let Some(m) = masks {
            z = (z * &m.after_dense1)?;
        }
        self.dense2.forward(&z)
    }
}

/// Copies the weights and biases of `p` into the variables of `varmap`.
pub fn set_variables(varmap: &VarMap, p: &NetworkParameters, device: &Device) -> Result<()> {
    let vars = varmap.data().lock().expect("var map lock");
    for (name, shape, values) in &p.tensors()[..TRAINABLE_TENSORS] {
        let Some(var) = vars.get(*name) else {
            candle_core::bail!("the network has no variable {name}");
        };
        var.set(&Tensor::from_slice(values, *shape, device)?)?;
    }
    Ok(())
}

/// The variables of `varmap` and the standardisation `s` as etna-learning's
/// [`NetworkParameters`] (what the weights file holds).
pub fn network_parameters(varmap: &VarMap, s: &Standardization) -> Result<NetworkParameters> {
    let vars = varmap.data().lock().expect("var map lock");
    let mut p = NetworkParameters::zeros();
    for (name, _) in trainable_tensors() {
        let v: &Var = &vars[*name];
        let values = v.as_tensor().flatten_all()?.to_vec1::<f32>()?;
        p.set_tensor(name, &values).map_err(weights_error)?;
    }
    s.store_in(&mut p).map_err(weights_error)?;
    Ok(p)
}
