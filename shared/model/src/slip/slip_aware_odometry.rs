//! Slip-aware wheel odometry, Eq. (4.1)/(4.28): the measured body twist v̄
//! minus the body slip the model (4.2) predicts, v = v̄ − v_slip(v̄, p, F).
//!
//! The slip of (4.2) lives in the driving frame; it is rotated back into the
//! body frame (by β) before it is subtracted. (4.28) writes v̄ − C p with the
//! driving-frame C, which is the same thing for car-like driving (β = 0);
//! for crab-like driving (β ≠ 0) the rotation matters, and
//! [`body_influence_matrix`] carries it: v = v̄ − C_b p, C_b = diag(R_2(β), 1) C.

use super::body_slip::{DrivingState, InfluenceMatrix};
use super::driving_frame::{Attitude, DrivingFrame};
use super::params::BodySlipParams;
use nalgebra::SVector;

/// The influence matrix of the slip in the body frame, C_b = diag(R_2(β), 1)
/// C (Eq. 4.29 rotated back from the driving frame), so that
/// v_plf(p) = v̄ − C_b p (Eq. 4.28).
pub fn body_influence_matrix(
    measured: &[f64; 3],
    attitude: &Attitude,
    rho_bar: f64,
) -> InfluenceMatrix {
    let frame = DrivingFrame::of_twist(measured, rho_bar);
    let state = DrivingState::in_frame(&frame, measured, &attitude.gravity_direction_body());
    let mut c = state.influence_matrix();
    let (s, co) = frame.beta.sin_cos();
    for j in 0..c.ncols() {
        let (x, y) = (c[(0, j)], c[(1, j)]);
        c[(0, j)] = co * x - s * y;
        c[(1, j)] = s * x + co * y;
    }
    c
}

/// The body slip v_slip(v̄, p, F) of Eq. (4.2), body frame (v_x, v_y, ω).
pub fn slip_velocity(
    measured: &[f64; 3],
    attitude: &Attitude,
    rho_bar: f64,
    params: &BodySlipParams,
) -> [f64; 3] {
    let s = body_influence_matrix(measured, attitude, rho_bar)
        * SVector::<f64, 6>::from_row_slice(&params.p);
    [s[0], s[1], s[2]]
}

/// Slip-aware wheel odometry, Eq. (4.1): the corrected body twist
/// v_plf = v̄_plf − v_slip(v̄_plf, p, F), body frame (v_x, v_y, ω).
/// `measured` is the wheel-odometry twist v̄ (Eq. 2.9), `attitude` the
/// body's roll and pitch, `rho_bar` the bogie angle ρ̄.
pub fn slip_aware_velocity(
    measured: &[f64; 3],
    attitude: &Attitude,
    rho_bar: f64,
    params: &BodySlipParams,
) -> [f64; 3] {
    let s = slip_velocity(measured, attitude, rho_bar, params);
    [measured[0] - s[0], measured[1] - s[1], measured[2] - s[2]]
}
