//! The residual network NN(Γ_k) of §4.2.1–4.2.2 in candle: an LSTM of 25
//! units over the l feature steps, its last hidden state → dropout → dense
//! (ReLU) → dropout → dense (linear) → the 3N standardised E_i of Eq. (4.60).
//!
//! Parameters carry PyTorch's `state_dict` names of `nn.LSTM(59, 25,
//! batch_first=True)` named `lstm` and `nn.Linear`s named `dense1`,
//! `dense2`; candle's LSTM uses PyTorch's gate order (i, f, g, o) in the
//! row blocks of `weight_ih_l0`/`weight_hh_l0` and both bias vectors.

use candle_core::{DType, Device, Module, Result, Tensor, Var};
use candle_nn::rnn::{lstm, LSTMConfig, LSTM, RNN};
use candle_nn::{linear, Linear, VarBuilder, VarMap};
use etna_contracts::samples::nn::{NN_FEATURES, NN_OUTPUTS, NN_SEQUENCE};
use rand::Rng;
use std::collections::HashMap;

/// Layer sizes of the network.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NetworkShape {
    /// n_γ, Eq. (4.59).
    pub features: usize,
    /// l, Eq. (4.58).
    pub sequence: usize,
    /// LSTM units ("about 25", §4.2.2).
    pub hidden: usize,
    /// Units of the first dense layer.
    pub dense: usize,
    /// 3N, Eq. (4.60).
    pub outputs: usize,
    /// Drop probability of both dropout layers (training only).
    pub dropout: f32,
}

/// The network of the LB-MPC, shared with `dnn_inference`.
pub const SHAPE: NetworkShape = NetworkShape {
    features: NN_FEATURES,
    sequence: NN_SEQUENCE,
    hidden: 25,
    dense: 64,
    outputs: NN_OUTPUTS,
    dropout: 0.2,
};

impl NetworkShape {
    /// Names and shapes of the trainable parameters, PyTorch `state_dict` order.
    pub fn parameters(&self) -> [(&'static str, Vec<usize>); 8] {
        let gates = 4 * self.hidden;
        [
            ("lstm.weight_ih_l0", vec![gates, self.features]),
            ("lstm.weight_hh_l0", vec![gates, self.hidden]),
            ("lstm.bias_ih_l0", vec![gates]),
            ("lstm.bias_hh_l0", vec![gates]),
            ("dense1.weight", vec![self.dense, self.hidden]),
            ("dense1.bias", vec![self.dense]),
            ("dense2.weight", vec![self.outputs, self.dense]),
            ("dense2.bias", vec![self.outputs]),
        ]
    }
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
        let keep = 1.0 - SHAPE.dropout;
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
            after_lstm: mask(batch, SHAPE.hidden)?,
            after_dense1: mask(batch, SHAPE.dense)?,
        })
    }
}

/// The network over candle tensors (for training and as the reference forward).
pub struct ResidualNetwork {
    lstm: LSTM,
    dense1: Linear,
    dense2: Linear,
}

impl ResidualNetwork {
    /// Builds the layers from `vb` (creating the variables of a [`VarMap`]).
    pub fn new(vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            lstm: lstm(
                SHAPE.features,
                SHAPE.hidden,
                LSTMConfig::default(),
                vb.pp("lstm"),
            )?,
            dense1: linear(SHAPE.hidden, SHAPE.dense, vb.pp("dense1"))?,
            dense2: linear(SHAPE.dense, SHAPE.outputs, vb.pp("dense2"))?,
        })
    }

    /// A network with fresh variables in `varmap`, initialised as PyTorch
    /// does (every LSTM tensor U(−1/√H, 1/√H); each linear layer's weight and
    /// bias U(−1/√in, 1/√in)), from `rng`.
    pub fn init(varmap: &VarMap, rng: &mut impl Rng, device: &Device) -> Result<Self> {
        let network = Self::new(VarBuilder::from_varmap(varmap, DType::F32, device))?;
        let vars = varmap.data().lock().expect("var map lock");
        for (name, shape) in SHAPE.parameters() {
            // LSTM and dense1 read the hidden state, dense2 the dense layer.
            let fan_in = if name.starts_with("dense2.") {
                SHAPE.dense
            } else {
                SHAPE.hidden
            };
            let bound = 1.0 / (fan_in as f32).sqrt();
            let n: usize = shape.iter().product();
            let values: Vec<f32> = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
            vars[name].set(&Tensor::from_vec(values, shape, device)?)?;
        }
        drop(vars);
        Ok(network)
    }

    /// A network over fixed tensors named as in [`NetworkShape::parameters`].
    pub fn from_tensors(tensors: HashMap<String, Tensor>, device: &Device) -> Result<Self> {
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

/// The variables of `varmap` by name, as plain values in PyTorch's layout.
pub fn parameter_values(varmap: &VarMap) -> Result<Vec<(&'static str, Vec<f32>)>> {
    let vars = varmap.data().lock().expect("var map lock");
    SHAPE
        .parameters()
        .into_iter()
        .map(|(name, _)| {
            let v: &Var = &vars[name];
            Ok((name, v.as_tensor().flatten_all()?.to_vec1::<f32>()?))
        })
        .collect()
}
