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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn car_like_uphill_by_hand() {
        // ν = 0.2 straight uphill, pitch −0.1: v_x⃗,slip = (p1 tan 0.1 + p2) ν,
        // ω_slip = p5 ν (no lateral force), p6 ω̄ = 0.
        let p = BodySlipParams::TABLE_4_1;
        let v = slip_aware_velocity(&[0.2, 0.0, 0.0], &Attitude::new(0.0, -0.1), 0.0, &p);
        let sx = (0.6367 * 0.1f64.tan() + 0.1089) * 0.2;
        assert!((v[0] - (0.2 - sx)).abs() < 1e-15, "{v:?}");
        assert!(v[1].abs() < 1e-15);
        assert!((v[2] + 0.0061 * 0.2).abs() < 1e-15, "{v:?}");
    }

    #[test]
    fn crab_like_slip_is_rotated_back_into_the_body_frame() {
        // Crab to the left on flat ground: x⃗ = body y, so the rolling
        // resistance p2 ν acts along body y: v = (0, 0.2 − p2 0.2, −p5 0.2).
        let p = BodySlipParams::TABLE_4_1;
        let v = slip_aware_velocity(&[0.0, 0.2, 0.0], &Attitude::LEVEL, 0.0, &p);
        assert!(v[0].abs() < 1e-15, "{v:?}");
        assert!((v[1] - (0.2 - 0.1089 * 0.2)).abs() < 1e-15, "{v:?}");
        assert!((v[2] + 0.0061 * 0.2).abs() < 1e-15, "{v:?}");
        // Across a lateral slope (roll 0.2 while crabbing, so the slope is
        // along the driving direction): F_x⃗/F_z⃗ = tan 0.2 → p1 acts too.
        let c = body_influence_matrix(&[0.0, 0.2, 0.0], &Attitude::new(0.2, 0.0), 0.0);
        assert!((c[(1, 0)] - 0.2f64.tan() * 0.2).abs() < 1e-15, "{c}");
        assert!(
            (c[(1, 1)] - 0.2).abs() < 1e-15 && c[(0, 0)].abs() < 1e-15,
            "{c}"
        );
    }

    #[test]
    fn zero_parameters_leave_the_odometry_unchanged() {
        let m = [0.13, -0.07, 0.2];
        let v = slip_aware_velocity(&m, &Attitude::new(0.1, 0.2), 0.05, &BodySlipParams::ZERO);
        assert_eq!(v, m);
    }
}
