//! Feature and target standardisation (§4.2.1: "standardization techniques
//! in order to ensure that all features have a similar scale"), computed on
//! the training split and stored with the weights (the
//! `standardization.*` tensors of [`etna_learning::TENSOR_SHAPES`], which
//! etna-learning's forward pass applies).

use etna_learning::{NetworkParameters, WeightsError, FEATURES, OUTPUTS};

/// A column whose standard deviation is below this is constant in the
/// training data: it is only centred (std stored as 1), so that a feature
/// that never varied cannot blow up at inference.
pub const MIN_STD: f32 = 1e-6;

/// Per-column mean and standard deviation: x_std = (x − mean) / std.
#[derive(Debug, Clone, PartialEq)]
pub struct Standardization {
    /// Feature means, n_γ.
    pub feature_mean: Vec<f32>,
    /// Feature standard deviations, n_γ.
    pub feature_std: Vec<f32>,
    /// Target means, 3N.
    pub target_mean: Vec<f32>,
    /// Target standard deviations, 3N.
    pub target_std: Vec<f32>,
}

impl Standardization {
    /// Statistics of `features` (rows of n_γ, every step of every training
    /// sequence) and `targets` (rows of 3N).
    pub fn fit(features: &[f32], targets: &[f32]) -> Self {
        let (feature_mean, feature_std) = column_stats(features, FEATURES);
        let (target_mean, target_std) = column_stats(targets, OUTPUTS);
        Self {
            feature_mean,
            feature_std,
            target_mean,
            target_std,
        }
    }

    /// The statistics stored in `p`.
    pub fn of(p: &NetworkParameters) -> Self {
        Self {
            feature_mean: p.feature_mean.clone(),
            feature_std: p.feature_std.clone(),
            target_mean: p.target_mean.clone(),
            target_std: p.target_std.clone(),
        }
    }

    /// Stores the statistics in the `standardization.*` tensors of `p`.
    pub fn store_in(&self, p: &mut NetworkParameters) -> Result<(), WeightsError> {
        p.set_tensor("standardization.feature_mean", &self.feature_mean)?;
        p.set_tensor("standardization.feature_std", &self.feature_std)?;
        p.set_tensor("standardization.target_mean", &self.target_mean)?;
        p.set_tensor("standardization.target_std", &self.target_std)
    }

    /// Standardises rows of n_γ features in place.
    pub fn apply_features(&self, rows: &mut [f32]) {
        apply(rows, &self.feature_mean, &self.feature_std);
    }

    /// Standardises rows of 3N targets in place.
    pub fn apply_targets(&self, rows: &mut [f32]) {
        apply(rows, &self.target_mean, &self.target_std);
    }
}

fn column_stats(rows: &[f32], width: usize) -> (Vec<f32>, Vec<f32>) {
    let n = (rows.len() / width).max(1) as f64;
    let mut mean = vec![0.0f64; width];
    for row in rows.chunks_exact(width) {
        for (m, &x) in mean.iter_mut().zip(row) {
            *m += f64::from(x);
        }
    }
    mean.iter_mut().for_each(|m| *m /= n);
    let mut var = vec![0.0f64; width];
    for row in rows.chunks_exact(width) {
        for ((v, &x), m) in var.iter_mut().zip(row).zip(&mean) {
            *v += (f64::from(x) - m).powi(2);
        }
    }
    let std = var
        .iter()
        .map(|v| {
            let s = (v / n).sqrt() as f32;
            if s < MIN_STD {
                1.0
            } else {
                s
            }
        })
        .collect();
    (mean.iter().map(|&m| m as f32).collect(), std)
}

fn apply(rows: &mut [f32], mean: &[f32], std: &[f32]) {
    for row in rows.chunks_exact_mut(mean.len()) {
        for ((x, m), s) in row.iter_mut().zip(mean).zip(std) {
            *x = (*x - m) / s;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardised_training_columns_have_zero_mean_unit_std_and_constants_are_centred() {
        let mut features = Vec::new();
        for i in 0..4 {
            let mut row = vec![7.0f32; FEATURES];
            row[0] = i as f32; // 0 1 2 3: mean 1.5, std sqrt(1.25)
            features.extend(row);
        }
        let targets = vec![2.0f32; 4 * OUTPUTS];
        let s = Standardization::fit(&features, &targets);
        assert_eq!(s.feature_mean[0], 1.5);
        assert!((s.feature_std[0] - 1.25f32.sqrt()).abs() < 1e-6);
        assert_eq!((s.feature_mean[1], s.feature_std[1]), (7.0, 1.0));
        assert_eq!((s.target_mean[0], s.target_std[0]), (2.0, 1.0));
        s.apply_features(&mut features);
        assert!((features[FEATURES * 3] - 1.5 / 1.25f32.sqrt()).abs() < 1e-6);
        assert_eq!(features[1], 0.0);
    }
}
