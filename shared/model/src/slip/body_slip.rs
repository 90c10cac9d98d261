//! The six-parameter body-level slip model of Eq. (4.2) (§4.1.1) and its
//! linear least-squares fit.
//!
//! In the driving frame of Eq. (4.3)–(4.4) (x⃗ along the measured
//! translational velocity ν, ρ̄ = 0 because the chassis lies in the wheel
//! plane) the slip velocity is linear in the parameters p = (p1 … p6):
//! v_slip = C(ν, ω̄, F) p with the influence matrix C of Eq. (4.29). The
//! forces enter only as F_x⃗/F_z⃗ and F_y⃗/F_z⃗, so any vector along the
//! gravity force (m g_b, or g_b itself) describes them.

use nalgebra::{SMatrix, SVector};

/// Table 4.1: p1, p2, p3 (–), p4, p5 (rad/m), p6 (–).
pub const TABLE_4_1: [f64; 6] = [0.6367, 0.1089, 0.2465, -0.0076, 0.0061, 0.0733];

/// The influence matrix C of Eq. (4.29), rows (x⃗, y⃗, ω).
pub type InfluenceMatrix = SMatrix<f64, 3, 6>;

/// What Eq. (4.2) depends on, in the driving frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrivingState {
    /// Measured translational speed ν, m/s.
    pub nu: f64,
    /// Measured yaw rate ω̄, rad/s.
    pub omega: f64,
    /// Force (F_x⃗, F_y⃗, F_z⃗) in the driving frame (only the ratios to F_z⃗ matter).
    pub force: [f64; 3],
}

impl DrivingState {
    /// C of Eq. (4.29).
    pub fn influence_matrix(&self) -> InfluenceMatrix {
        let (fx, fy) = (self.force[0] / self.force[2], self.force[1] / self.force[2]);
        let (nu, om) = (self.nu, self.omega);
        InfluenceMatrix::from_row_slice(&[
            fx * nu,
            nu,
            0.0,
            0.0,
            0.0,
            0.0, //
            0.0,
            0.0,
            fy * nu,
            0.0,
            0.0,
            0.0, //
            0.0,
            0.0,
            0.0,
            fy * nu,
            nu,
            om,
        ])
    }
}

/// Eq. (4.2): the slip (v_x⃗,slip, v_y⃗,slip, ω_slip) the parameters `p` predict.
pub fn body_slip(p: &[f64; 6], state: &DrivingState) -> [f64; 3] {
    let s = state.influence_matrix() * SVector::<f64, 6>::from_row_slice(p);
    [s[0], s[1], s[2]]
}

/// Rotation of a body-frame planar twist (v_x, v_y, ω) by −β into the driving
/// frame of Eq. (4.3) with ρ̄ = 0.
pub fn to_driving_frame(beta: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = beta.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
}

/// One observation of body-level slip: what the wheel odometry measured
/// against what the body did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipObservation {
    /// ν, ω̄ and the force of the sample, driving frame.
    pub state: DrivingState,
    /// Measured slip v̄ − v in the driving frame (x⃗, y⃗, ω): m/s, m/s, rad/s.
    pub slip: [f64; 3],
}

impl SlipObservation {
    /// From the odometry twist `measured` = v̄, the true body twist `actual`
    /// = v (both body frame) and a vector along gravity in the body frame
    /// (the force m g_b up to its scale). The driving frame's x⃗ is the
    /// direction of the measured translational velocity.
    pub fn new(measured: [f64; 3], actual: [f64; 3], gravity_body: [f64; 3]) -> Self {
        let beta = measured[1].atan2(measured[0]);
        let m = to_driving_frame(beta, measured);
        let slip = to_driving_frame(
            beta,
            [
                measured[0] - actual[0],
                measured[1] - actual[1],
                measured[2] - actual[2],
            ],
        );
        let g = to_driving_frame(beta, [gravity_body[0], gravity_body[1], 0.0]);
        Self {
            state: DrivingState {
                nu: m[0],
                omega: m[2],
                force: [g[0], g[1], gravity_body[2]],
            },
            slip,
        }
    }
}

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

    #[test]
    fn eq_4_2_by_hand() {
        // F/F_z = (0.5, −0.25): v_x = (p1·0.5 + p2)·0.2, v_y = p3·(−0.25)·0.2,
        // ω = (p4·(−0.25) + p5)·0.2 + p6·0.1.
        let state = DrivingState {
            nu: 0.2,
            omega: 0.1,
            force: [-20.0, 10.0, -40.0],
        };
        let p = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let s = body_slip(&p, &state);
        assert!((s[0] - 0.5).abs() < 1e-15, "{s:?}");
        assert!((s[1] + 0.15).abs() < 1e-15, "{s:?}");
        assert!((s[2] - 1.4).abs() < 1e-15, "{s:?}");
        // Flat ground (no force in the plane): only p2 ν remains longitudinally.
        let flat = DrivingState {
            force: [0.0, 0.0, -412.0],
            ..state
        };
        let s = body_slip(&TABLE_4_1, &flat);
        assert_eq!(s[0], 0.1089 * 0.2);
        assert_eq!(s[1], 0.0);
    }

    #[test]
    fn observation_rotates_into_the_driving_frame() {
        // Measured crab drive at 45° with 0.1 m/s too much along it; gravity
        // straight down: ν = √2·0.3, slip (0.1, 0, 0), no in-plane force.
        let measured = [0.3, 0.3, 0.05];
        let d = 0.1 / 2f64.sqrt();
        let actual = [0.3 - d, 0.3 - d, 0.05];
        let o = SlipObservation::new(measured, actual, [0.0, 0.0, -9.8]);
        assert!((o.state.nu - 0.3 * 2f64.sqrt()).abs() < 1e-15);
        assert!((o.slip[0] - 0.1).abs() < 1e-15 && o.slip[1].abs() < 1e-15);
        assert_eq!(o.state.omega, 0.05);
        assert_eq!(o.state.force[..2], [0.0, 0.0]);
    }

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
