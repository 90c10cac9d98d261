//! Linear least-squares fit of the body-slip model (4.2) to observed slip
//! velocities (when the true body velocity is known, e.g. in simulation).

use super::body_slip::SlipObservation;
use nalgebra::{SMatrix, SVector};

/// Result of [`SlipFit::solve`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipFitResult {
    /// Least-squares (p1 … p6); parameters the data do not excite are 0
    /// (minimum-norm solution).
    pub parameters: [f64; 6],
    /// RMS residual over all rows (m/s in the x⃗, y⃗ rows, rad/s in the ω rows).
    pub residual_rms: f64,
    /// RMS of the slip itself over the same rows.
    pub slip_rms: f64,
    /// Rows fitted (3 per observation).
    pub rows: usize,
}

/// Linear least-squares fit of (4.2): minimises Σ ‖C p − v_slip‖² over the
/// added observations, accumulating the normal equations CᵀC p = Cᵀ v_slip
/// (constant memory for any recording length).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipFit {
    normal: SMatrix<f64, 6, 6>,
    rhs: SVector<f64, 6>,
    slip_squared: f64,
    rows: usize,
}

impl Default for SlipFit {
    fn default() -> Self {
        Self {
            normal: SMatrix::zeros(),
            rhs: SVector::zeros(),
            slip_squared: 0.0,
            rows: 0,
        }
    }
}

/// Singular values of CᵀC below this fraction of the largest count as zero:
/// a straight drive does not excite p6, flat ground not p1, p3, p4.
const RANK_TOLERANCE: f64 = 1e-12;

impl SlipFit {
    /// Adds one observation (three rows).
    pub fn add(&mut self, observation: &SlipObservation) {
        let c = observation.state.influence_matrix();
        let b = SVector::<f64, 3>::from_row_slice(&observation.slip);
        self.normal += c.transpose() * c;
        self.rhs += c.transpose() * b;
        self.slip_squared += b.norm_squared();
        self.rows += 3;
    }

    /// Rows added so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The minimum-norm least-squares parameters, `None` without observations.
    pub fn solve(&self) -> Option<SlipFitResult> {
        if self.rows == 0 {
            return None;
        }
        let svd = self.normal.svd(true, true);
        let largest = svd.singular_values.max();
        let p = if largest > 0.0 {
            svd.solve(&self.rhs, RANK_TOLERANCE * largest).ok()?
        } else {
            SVector::zeros()
        };
        // ‖C p − b‖² = bᵀb − 2 pᵀCᵀb + pᵀCᵀC p.
        let residual_squared =
            self.slip_squared - 2.0 * p.dot(&self.rhs) + (self.normal * p).dot(&p);
        let n = self.rows as f64;
        Some(SlipFitResult {
            parameters: [p[0], p[1], p[2], p[3], p[4], p[5]],
            residual_rms: (residual_squared.max(0.0) / n).sqrt(),
            slip_rms: (self.slip_squared / n).sqrt(),
            rows: self.rows,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slip::body_slip::{body_slip, DrivingState};
    use crate::slip::params::TABLE_4_1;

    fn varied_state(k: usize) -> DrivingState {
        let t = k as f64;
        DrivingState {
            nu: 0.1 + 0.005 * t,
            omega: 0.3 * (0.7 * t).sin(),
            force: [40.0 * (0.3 * t).sin(), 60.0 * (0.5 * t).cos(), -400.0],
        }
    }

    #[test]
    fn the_fit_recovers_known_parameters_with_zero_residual() {
        let mut fit = SlipFit::default();
        for k in 0..50 {
            let state = varied_state(k);
            fit.add(&SlipObservation {
                state,
                slip: body_slip(&TABLE_4_1, &state),
            });
        }
        let r = fit.solve().unwrap();
        assert_eq!(r.rows, 150);
        for (got, want) in r.parameters.iter().zip(&TABLE_4_1) {
            assert!((got - want).abs() < 1e-9, "{:?}", r.parameters);
        }
        assert!(r.residual_rms < 1e-6 * r.slip_rms, "{r:?}");
    }

    #[test]
    fn unexcited_parameters_stay_zero_and_the_residual_is_the_unexplained_part() {
        // Straight drive on flat ground: only p2 and p5 are excited. Slip
        // x = 0.1 ν plus ±0.01 m/s alternating (which no parameter explains).
        let mut fit = SlipFit::default();
        for k in 0..100 {
            let state = DrivingState {
                nu: 0.2,
                omega: 0.0,
                force: [0.0, 0.0, -400.0],
            };
            let wobble = if k % 2 == 0 { 0.01 } else { -0.01 };
            fit.add(&SlipObservation {
                state,
                slip: [0.1 * 0.2 + wobble, 0.0, 0.0],
            });
        }
        let r = fit.solve().unwrap();
        assert!((r.parameters[1] - 0.1).abs() < 1e-12, "{:?}", r.parameters);
        for k in [0, 2, 3, 4, 5] {
            assert!(r.parameters[k].abs() < 1e-12, "{:?}", r.parameters);
        }
        // Rows: 100 × (x, y, ω); the x rows keep ±0.01, y and ω are 0.
        let residual = (100.0 * 1e-4 / 300.0f64).sqrt();
        assert!((r.residual_rms - residual).abs() < 1e-9, "{r:?}");
        let slip = ((50.0 * 0.03f64.powi(2) + 50.0 * 0.01f64.powi(2)) / 300.0).sqrt();
        assert!((r.slip_rms - slip).abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn an_empty_fit_has_no_result() {
        assert_eq!(SlipFit::default().solve(), None);
    }
}
