//! The six-parameter body-slip model of Eq. (4.2) in the driving frame and
//! its parameter influence matrix C (4.29).
//!
//! The slip velocity is linear in the parameters: v_slip = C(ν, ω̄, F) p.

use super::driving_frame::{Attitude, DrivingFrame, ForceRatios};
use super::params::{BodySlipParams, N_SLIP_PARAMS};
use nalgebra::{SMatrix, SVector};

/// The influence matrix C of Eq. (4.29), rows (x⃗, y⃗, ω⃗), columns p1 … p6.
pub type InfluenceMatrix = SMatrix<f64, 3, N_SLIP_PARAMS>;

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
    /// The state of the measured body twist `measured` = (v̄_x, v̄_y, ω̄)
    /// with the gravity force of `attitude` and the bogie angle ρ̄,
    /// Eq. (4.3)–(4.6).
    pub fn of_twist(measured: &[f64; 3], attitude: &Attitude, rho_bar: f64) -> Self {
        let frame = DrivingFrame::of_twist(measured, rho_bar);
        Self::in_frame(&frame, measured, &attitude.gravity_direction_body())
    }

    /// The state in `frame` of the measured twist and a body-frame force.
    pub fn in_frame(frame: &DrivingFrame, measured: &[f64; 3], force_body: &[f64; 3]) -> Self {
        let v = frame.twist_to_driving(measured);
        Self {
            nu: v[0],
            omega: v[2],
            force: frame.force_to_driving(force_body),
        }
    }

    /// F_x⃗/F_z⃗ and F_y⃗/F_z⃗.
    pub fn ratios(&self) -> ForceRatios {
        ForceRatios::of_force(&self.force)
    }

    /// C of Eq. (4.29).
    pub fn influence_matrix(&self) -> InfluenceMatrix {
        influence_matrix(self.nu, self.omega, &self.ratios())
    }
}

/// C of Eq. (4.29) from ν, ω̄ and the force ratios.
pub fn influence_matrix(nu: f64, omega: f64, ratios: &ForceRatios) -> InfluenceMatrix {
    let (fx, fy) = (ratios.longitudinal, ratios.lateral);
    let mut c = InfluenceMatrix::zeros();
    c[(0, 0)] = fx * nu;
    c[(0, 1)] = nu;
    c[(1, 2)] = fy * nu;
    c[(2, 3)] = fy * nu;
    c[(2, 4)] = nu;
    c[(2, 5)] = omega;
    c
}

/// Eq. (4.2): the slip (v_x⃗,slip, v_y⃗,slip, ω⃗_slip) the parameters `p`
/// predict, driving frame.
pub fn body_slip(p: &[f64; N_SLIP_PARAMS], state: &DrivingState) -> [f64; 3] {
    let s = state.influence_matrix() * SVector::<f64, N_SLIP_PARAMS>::from_row_slice(p);
    [s[0], s[1], s[2]]
}

/// [`body_slip`] for [`BodySlipParams`].
pub fn body_slip_of(params: &BodySlipParams, state: &DrivingState) -> [f64; 3] {
    body_slip(&params.p, state)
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
    /// = v (both body frame, plane of motion) and a vector along gravity in
    /// the body frame (the force m g_b up to its scale), ρ̄ = 0. The driving
    /// frame's x⃗ is the direction of the measured translational velocity.
    pub fn new(measured: [f64; 3], actual: [f64; 3], gravity_body: [f64; 3]) -> Self {
        Self::in_frame(
            &DrivingFrame::of_twist(&measured, 0.0),
            measured,
            actual,
            gravity_body,
        )
    }

    /// As [`SlipObservation::new`], with the gravity force from the body
    /// attitude and the bogie angle ρ̄.
    pub fn from_attitude(
        measured: [f64; 3],
        actual: [f64; 3],
        attitude: &Attitude,
        rho_bar: f64,
    ) -> Self {
        Self::in_frame(
            &DrivingFrame::of_twist(&measured, rho_bar),
            measured,
            actual,
            attitude.gravity_direction_body(),
        )
    }

    fn in_frame(
        frame: &DrivingFrame,
        measured: [f64; 3],
        actual: [f64; 3],
        force_body: [f64; 3],
    ) -> Self {
        let difference = [
            measured[0] - actual[0],
            measured[1] - actual[1],
            measured[2] - actual[2],
        ];
        Self {
            state: DrivingState::in_frame(frame, &measured, &force_body),
            slip: frame.twist_to_driving(&difference),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::slip::params::TABLE_4_1;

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
}
