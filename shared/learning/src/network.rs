//! The residual network NN(Γ_k) of Eq. (4.54)/(4.60), §4.2.1: a one-layer
//! LSTM (n_γ = 59 → 25 hidden, PyTorch gate order i, f, g, o) over the l = 10
//! feature vectors of Γ_k, its last hidden state into a dense layer (25 → 64,
//! ReLU) and a linear one (64 → 30); inputs and targets standardised. The two
//! dropout layers of training are the identity at inference.
//!
//! [`NetworkParameters`] are the tensors as PyTorch names and lays them out;
//! [`Network`] is the same network rearranged once for speed (immutable):
//! every weight matrix transposed, so that each matrix-vector product is a
//! sum of scaled contiguous columns (no horizontal reduction: it vectorises),
//! the four gates of the LSTM in one 100-row product, the two LSTM biases
//! summed, and the input projections of all l steps done before the
//! recurrence. [`Workspace`] holds every intermediate; [`Network::forward`]
//! allocates nothing.

use crate::activation::{sigmoid_in_place, tanh, tanh_in_place};
use crate::weights_file::WeightsError;
use crate::{DENSE, FEATURES, GATES, HIDDEN, INPUTS, OUTPUTS, SEQUENCE};

/// The tensors of the network as PyTorch's `state_dict` names and shapes
/// them (row-major, f32): the safetensors file holds exactly these.
#[derive(Debug, Clone, PartialEq)]
pub struct NetworkParameters {
    /// `lstm.weight_ih_l0` [4·25, 59], rows i, f, g, o.
    pub lstm_weight_ih: Vec<f32>,
    /// `lstm.weight_hh_l0` [4·25, 25].
    pub lstm_weight_hh: Vec<f32>,
    /// `lstm.bias_ih_l0` [100].
    pub lstm_bias_ih: Vec<f32>,
    /// `lstm.bias_hh_l0` [100].
    pub lstm_bias_hh: Vec<f32>,
    /// `dense1.weight` [64, 25].
    pub dense1_weight: Vec<f32>,
    /// `dense1.bias` [64].
    pub dense1_bias: Vec<f32>,
    /// `dense2.weight` [30, 64].
    pub dense2_weight: Vec<f32>,
    /// `dense2.bias` [30].
    pub dense2_bias: Vec<f32>,
    /// `standardization.feature_mean` [59].
    pub feature_mean: Vec<f32>,
    /// `standardization.feature_std` [59], > 0.
    pub feature_std: Vec<f32>,
    /// `standardization.target_mean` [30].
    pub target_mean: Vec<f32>,
    /// `standardization.target_std` [30], > 0.
    pub target_std: Vec<f32>,
}

/// Names and shapes of the tensors, in the order of [`NetworkParameters::tensors`]:
/// the [`TRAINABLE_TENSORS`] weights and biases, then the four
/// standardisation buffers.
pub const TENSOR_SHAPES: [(&str, &[usize]); 12] = [
    ("lstm.weight_ih_l0", &[GATES, FEATURES]),
    ("lstm.weight_hh_l0", &[GATES, HIDDEN]),
    ("lstm.bias_ih_l0", &[GATES]),
    ("lstm.bias_hh_l0", &[GATES]),
    ("dense1.weight", &[DENSE, HIDDEN]),
    ("dense1.bias", &[DENSE]),
    ("dense2.weight", &[OUTPUTS, DENSE]),
    ("dense2.bias", &[OUTPUTS]),
    ("standardization.feature_mean", &[FEATURES]),
    ("standardization.feature_std", &[FEATURES]),
    ("standardization.target_mean", &[OUTPUTS]),
    ("standardization.target_std", &[OUTPUTS]),
];

/// The first this many of [`TENSOR_SHAPES`] are the weights and biases a
/// training optimises; the rest are the standardisation statistics.
pub const TRAINABLE_TENSORS: usize = 8;
const _: () = assert!(TENSOR_SHAPES.len() == TRAINABLE_TENSORS + 4);

impl NetworkParameters {
    /// Every weight zero, means zero, standard deviations one.
    pub fn zeros() -> Self {
        let mut p = Self {
            lstm_weight_ih: Vec::new(),
            lstm_weight_hh: Vec::new(),
            lstm_bias_ih: Vec::new(),
            lstm_bias_hh: Vec::new(),
            dense1_weight: Vec::new(),
            dense1_bias: Vec::new(),
            dense2_weight: Vec::new(),
            dense2_bias: Vec::new(),
            feature_mean: Vec::new(),
            feature_std: Vec::new(),
            target_mean: Vec::new(),
            target_std: Vec::new(),
        };
        for (i, (name, shape)) in TENSOR_SHAPES.iter().enumerate() {
            let fill = if name.ends_with("_std") { 1.0 } else { 0.0 };
            *p.tensor_mut(i) = vec![fill; shape.iter().product()];
        }
        p
    }

    /// PyTorch's default initialisation, U(−1/√fan_in, 1/√fan_in) for every
    /// weight and bias (fan_in = 25 for the LSTM, as PyTorch uses the hidden
    /// size), from a SplitMix64 stream of `seed`; means 0, standard
    /// deviations 1. Training starts from it; tests and benchmarks use it as
    /// a network of realistic scale.
    pub fn seeded(seed: u64) -> Self {
        let mut state = seed;
        let mut uniform = move || {
            // SplitMix64 (Steele, Lea, Flood 2014).
            state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        };
        let mut p = Self::zeros();
        let fan_in = [HIDDEN, HIDDEN, HIDDEN, HIDDEN, HIDDEN, HIDDEN, DENSE, DENSE];
        for (i, fan) in fan_in.iter().enumerate() {
            let bound = 1.0 / (*fan as f32).sqrt();
            for v in p.tensor_mut(i).iter_mut() {
                *v = bound * uniform();
            }
        }
        p
    }

    /// (name, shape, values) of every tensor, in [`TENSOR_SHAPES`] order.
    pub fn tensors(&self) -> [(&'static str, &'static [usize], &[f32]); 12] {
        let v = [
            &self.lstm_weight_ih,
            &self.lstm_weight_hh,
            &self.lstm_bias_ih,
            &self.lstm_bias_hh,
            &self.dense1_weight,
            &self.dense1_bias,
            &self.dense2_weight,
            &self.dense2_bias,
            &self.feature_mean,
            &self.feature_std,
            &self.target_mean,
            &self.target_std,
        ];
        std::array::from_fn(|i| (TENSOR_SHAPES[i].0, TENSOR_SHAPES[i].1, v[i].as_slice()))
    }

    /// The values of tensor number `index` of [`TENSOR_SHAPES`].
    pub(crate) fn tensor_mut(&mut self, index: usize) -> &mut Vec<f32> {
        match index {
            0 => &mut self.lstm_weight_ih,
            1 => &mut self.lstm_weight_hh,
            2 => &mut self.lstm_bias_ih,
            3 => &mut self.lstm_bias_hh,
            4 => &mut self.dense1_weight,
            5 => &mut self.dense1_bias,
            6 => &mut self.dense2_weight,
            7 => &mut self.dense2_bias,
            8 => &mut self.feature_mean,
            9 => &mut self.feature_std,
            10 => &mut self.target_mean,
            11 => &mut self.target_std,
            _ => panic!("tensor index {index} out of range"),
        }
    }

    /// Replaces the values of the tensor `name` of [`TENSOR_SHAPES`] (the
    /// way a training hands over its result); refuses an unknown name or a
    /// length that does not fit the shape. Values are checked by
    /// [`NetworkParameters::validate`].
    pub fn set_tensor(&mut self, name: &str, values: &[f32]) -> Result<(), WeightsError> {
        let Some(index) = TENSOR_SHAPES.iter().position(|(n, _)| *n == name) else {
            return Err(WeightsError::tensor(
                name,
                "is not a tensor of the network".to_string(),
            ));
        };
        check_length(name, TENSOR_SHAPES[index].1, values.len())?;
        let slot = self.tensor_mut(index);
        slot.clear();
        slot.extend_from_slice(values);
        Ok(())
    }

    /// Refuses a wrong length, a NaN or infinite value, or a standard
    /// deviation ≤ 0, naming the tensor (and the element).
    pub fn validate(&self) -> Result<(), WeightsError> {
        for (name, shape, values) in self.tensors() {
            check_length(name, shape, values.len())?;
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(WeightsError::tensor(
                    name,
                    format!("element {i} is {} (NaN or infinite)", values[i]),
                ));
            }
            if name.ends_with("_std") {
                if let Some(i) = values.iter().position(|v| *v <= 0.0) {
                    return Err(WeightsError::tensor(
                        name,
                        format!(
                            "element {i} is {}: a standard deviation must be > 0",
                            values[i]
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Refuses `len` values for the tensor `name` of `shape` unless they fill it.
fn check_length(name: &str, shape: &[usize], len: usize) -> Result<(), WeightsError> {
    let expected: usize = shape.iter().product();
    if len == expected {
        return Ok(());
    }
    Err(WeightsError::tensor(
        name,
        format!("has {len} values, expected {expected} (shape {shape:?})"),
    ))
}

/// The weights rearranged for [`Network::forward`] (see the module doc).
#[derive(Debug, Clone)]
struct Layout {
    /// Column i: `lstm.weight_ih_l0[:, i]`.
    w_ih: [[f32; GATES]; FEATURES],
    /// Column k: `lstm.weight_hh_l0[:, k]`.
    w_hh: [[f32; GATES]; HIDDEN],
    /// `bias_ih + bias_hh`.
    gate_bias: [f32; GATES],
    /// Column k: `dense1.weight[:, k]`.
    w1: [[f32; DENSE]; HIDDEN],
    b1: [f32; DENSE],
    /// Column m: `dense2.weight[:, m]`.
    w2: [[f32; OUTPUTS]; DENSE],
    b2: [f32; OUTPUTS],
    feature_mean: [f32; FEATURES],
    feature_inv_std: [f32; FEATURES],
    target_mean: [f32; OUTPUTS],
    target_std: [f32; OUTPUTS],
}

/// The network, immutable once built; share it between workspaces freely.
#[derive(Debug, Clone)]
pub struct Network {
    w: Box<Layout>,
}

/// Every intermediate of one forward pass (≈ 8 KiB, no heap).
#[derive(Debug, Clone)]
pub struct Workspace {
    /// Standardised inputs.
    x: [[f32; FEATURES]; SEQUENCE],
    /// Input projections W_ih x_t + b of every step.
    xp: [[f32; GATES]; SEQUENCE],
    gates: [f32; GATES],
    h: [f32; HIDDEN],
    c: [f32; HIDDEN],
    dense1: [f32; DENSE],
    dense2: [f32; OUTPUTS],
}

impl Default for Workspace {
    fn default() -> Self {
        Self::new()
    }
}

impl Workspace {
    /// A zeroed workspace.
    pub const fn new() -> Self {
        Self {
            x: [[0.0; FEATURES]; SEQUENCE],
            xp: [[0.0; GATES]; SEQUENCE],
            gates: [0.0; GATES],
            h: [0.0; HIDDEN],
            c: [0.0; HIDDEN],
            dense1: [0.0; DENSE],
            dense2: [0.0; OUTPUTS],
        }
    }
}

/// `acc += Σ_k columns[k] · scale[k]`: a matrix-vector product with the
/// matrix stored by columns.
#[inline(always)]
fn add_columns<const R: usize>(acc: &mut [f32; R], columns: &[[f32; R]], scale: &[f32]) {
    for (column, &s) in columns.iter().zip(scale) {
        for (a, w) in acc.iter_mut().zip(column) {
            *a += w * s;
        }
    }
}

/// Column `c` of the row-major `rows × cols` matrix `m`, as a fixed array.
fn column<const R: usize>(m: &[f32], cols: usize, c: usize) -> [f32; R] {
    std::array::from_fn(|r| m[r * cols + c])
}

fn array<const N: usize>(v: &[f32]) -> [f32; N] {
    std::array::from_fn(|i| v[i])
}

impl Network {
    /// Builds the network from validated parameters (see
    /// [`NetworkParameters::validate`]).
    pub fn new(p: &NetworkParameters) -> Result<Self, WeightsError> {
        p.validate()?;
        let w = Box::new(Layout {
            w_ih: std::array::from_fn(|i| column(&p.lstm_weight_ih, FEATURES, i)),
            w_hh: std::array::from_fn(|k| column(&p.lstm_weight_hh, HIDDEN, k)),
            gate_bias: std::array::from_fn(|j| p.lstm_bias_ih[j] + p.lstm_bias_hh[j]),
            w1: std::array::from_fn(|k| column(&p.dense1_weight, HIDDEN, k)),
            b1: array(&p.dense1_bias),
            w2: std::array::from_fn(|m| column(&p.dense2_weight, DENSE, m)),
            b2: array(&p.dense2_bias),
            feature_mean: array(&p.feature_mean),
            feature_inv_std: std::array::from_fn(|i| 1.0 / p.feature_std[i]),
            target_mean: array(&p.target_mean),
            target_std: array(&p.target_std),
        });
        Ok(Self { w })
    }

    /// NN(Γ_k), Eq. (4.60): `input` is Γ_k (l × n_γ, oldest γ first, raw
    /// features), `out` the de-standardised E_i, step-major (Δx̂, Δŷ, Δθ̂ of
    /// step 1, then step 2, …). No allocation.
    pub fn forward(&self, ws: &mut Workspace, input: &[f32; INPUTS], out: &mut [f32; OUTPUTS]) {
        let w = &*self.w;
        // Standardisation, then the input projections of every step: they do
        // not depend on the recurrence.
        for (t, row) in input.chunks_exact(FEATURES).enumerate() {
            let x = &mut ws.x[t];
            for (i, (xi, r)) in x.iter_mut().zip(row).enumerate() {
                *xi = (r - w.feature_mean[i]) * w.feature_inv_std[i];
            }
            let xp = &mut ws.xp[t];
            *xp = w.gate_bias;
            add_columns(xp, &w.w_ih, x);
        }
        ws.h = [0.0; HIDDEN];
        ws.c = [0.0; HIDDEN];
        for t in 0..SEQUENCE {
            let g = &mut ws.gates;
            *g = ws.xp[t];
            if t > 0 {
                add_columns(g, &w.w_hh, &ws.h);
            }
            sigmoid_in_place(&mut g[..2 * HIDDEN]);
            tanh_in_place(&mut g[2 * HIDDEN..3 * HIDDEN]);
            sigmoid_in_place(&mut g[3 * HIDDEN..]);
            for k in 0..HIDDEN {
                let (i, f, gg, o) = (g[k], g[HIDDEN + k], g[2 * HIDDEN + k], g[3 * HIDDEN + k]);
                let c = f * ws.c[k] + i * gg;
                ws.c[k] = c;
                ws.h[k] = o * tanh(c);
            }
        }
        ws.dense1 = w.b1;
        add_columns(&mut ws.dense1, &w.w1, &ws.h);
        for y in &mut ws.dense1 {
            *y = y.max(0.0);
        }
        ws.dense2 = w.b2;
        add_columns(&mut ws.dense2, &w.w2, &ws.dense1);
        for (i, (o, z)) in out.iter_mut().zip(&ws.dense2).enumerate() {
            *o = z * w.target_std[i] + w.target_mean[i];
        }
    }

    /// [`Network::forward`] with a workspace of its own on the stack: the
    /// function to compare against another implementation (candle).
    pub fn predict(&self, input: &[f32; INPUTS]) -> [f32; OUTPUTS] {
        let mut ws = Workspace::new();
        let mut out = [0.0; OUTPUTS];
        self.forward(&mut ws, input, &mut out);
        out
    }
}
