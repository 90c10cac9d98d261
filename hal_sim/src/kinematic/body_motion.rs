//! Platform motion of the kinematic core: the body velocity that best
//! explains the wheel contact velocities (least squares on Eq. (2.9)) and
//! its exact integration on SE(2).

use etna_model::{PlatformModel, N_WHEELS};
use nalgebra::{SMatrix, SVector};

const ROWS: usize = 2 * N_WHEELS;

/// Result of fitting a body velocity to the wheel contact velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyVelocityFit {
    /// v_plf = (v_x, v_y, ω), Eq. (2.2), in the body frame.
    pub velocity: [f64; 3],
    /// ‖M v_plf − v_contact‖₂, m/s: zero for a constraint-consistent steering
    /// configuration (Eq. (2.12)), otherwise the velocity the wheels skid with.
    pub residual_norm: f64,
}

/// Least-squares body velocity from the wheel contact velocities: the
/// pseudo-inverse of the stacked map of Eq. (2.9), which depends on the
/// geometry only and is therefore factorised once.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactVelocityFit {
    map: SMatrix<f64, ROWS, 3>,
    pseudo_inverse: SMatrix<f64, 3, ROWS>,
}

impl ContactVelocityFit {
    /// Builds M of Eq. (2.9) and M⁺ = (MᵀM)⁻¹ Mᵀ.
    pub fn new(model: &PlatformModel) -> Self {
        let mut map = SMatrix::<f64, ROWS, 3>::zeros();
        for (i, &[lx, ly]) in model.wheel_positions.iter().enumerate() {
            map[(2 * i, 0)] = 1.0;
            map[(2 * i, 2)] = -ly;
            map[(2 * i + 1, 1)] = 1.0;
            map[(2 * i + 1, 2)] = lx;
        }
        let normal = map.transpose() * map;
        // MᵀM is singular only if all steering axes coincide, which the
        // platform model refuses (axes away from the centre, ≥ 2 wheels).
        let inverse = normal
            .try_inverse()
            .expect("wheel positions span the planar motions");
        Self {
            map,
            pseudo_inverse: inverse * map.transpose(),
        }
    }

    /// Contact velocities (v_w,i cos φ_i, v_w,i sin φ_i) stacked as in Eq. (2.9).
    pub fn contact_velocities(
        steering: &[f64; N_WHEELS],
        wheel_velocity: &[f64; N_WHEELS],
    ) -> [f64; ROWS] {
        let mut out = [0.0; ROWS];
        for i in 0..N_WHEELS {
            let (s, c) = steering[i].sin_cos();
            out[2 * i] = wheel_velocity[i] * c;
            out[2 * i + 1] = wheel_velocity[i] * s;
        }
        out
    }

    /// Fits v_plf to stacked contact velocities (m/s).
    pub fn fit(&self, contact: &[f64; ROWS]) -> BodyVelocityFit {
        let b = SVector::<f64, ROWS>::from_column_slice(contact);
        let v = self.pseudo_inverse * b;
        let residual = self.map * v - b;
        BodyVelocityFit {
            velocity: [v[0], v[1], v[2]],
            residual_norm: residual.norm(),
        }
    }

    /// Contact velocities that a body velocity implies, Eq. (2.9).
    pub fn implied_contact_velocities(&self, velocity: &[f64; 3]) -> [f64; ROWS] {
        let v = SVector::<f64, 3>::from_column_slice(velocity);
        let b = self.map * v;
        let mut out = [0.0; ROWS];
        out.copy_from_slice(b.as_slice());
        out
    }
}

/// Pose ξ = (x, y, θ) after moving with the constant body twist v_plf for
/// `dt` (exact exponential map of SE(2); Eq. (2.3) integrated in closed
/// form). θ is wrapped to (−π, π].
pub fn integrate_se2(pose: &[f64; 3], twist: &[f64; 3], dt: f64) -> [f64; 3] {
    let [x, y, theta] = *pose;
    let [vx, vy, omega] = *twist;
    let dtheta = omega * dt;
    // sin(δ)/δ and (1 − cos δ)/δ, by series near δ = 0 to avoid 0/0.
    let (a, b) = if dtheta.abs() < 1e-6 {
        let d2 = dtheta * dtheta;
        (1.0 - d2 / 6.0, dtheta / 2.0 - dtheta * d2 / 24.0)
    } else {
        (dtheta.sin() / dtheta, (1.0 - dtheta.cos()) / dtheta)
    };
    let dx_body = (a * vx - b * vy) * dt;
    let dy_body = (b * vx + a * vy) * dt;
    let (s, c) = theta.sin_cos();
    [
        x + c * dx_body - s * dy_body,
        y + s * dx_body + c * dy_body,
        wrap_angle(theta + dtheta),
    ]
}

pub use etna_model::angle::wrap_angle;

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    #[test]
    fn consistent_contact_velocities_are_fitted_exactly() {
        let model = PlatformModel::lru();
        let fit = ContactVelocityFit::new(&model);
        let v = [0.4, -0.1, 0.3];
        let contact = fit.implied_contact_velocities(&v);
        let out = fit.fit(&contact);
        for (fitted, commanded) in out.velocity.iter().zip(v.iter()) {
            assert!((fitted - commanded).abs() < 1e-12);
        }
        assert!(out.residual_norm < 1e-12);
    }

    #[test]
    fn inconsistent_steering_gives_the_residual_minimising_twist() {
        let model = PlatformModel::lru();
        let fit = ContactVelocityFit::new(&model);
        // Front-left wheel turned 30° out of a straight-ahead configuration.
        let steering = [30f64.to_radians(), 0.0, 0.0, 0.0];
        let contact = ContactVelocityFit::contact_velocities(&steering, &[0.5; N_WHEELS]);
        let out = fit.fit(&contact);
        assert!(out.residual_norm > 0.05, "inconsistent: wheels must skid");

        // Independent solution: SVD pseudo-inverse of the 8×3 map built from Eq. (2.9).
        let mut m = DMatrix::<f64>::zeros(8, 3);
        for (i, &[lx, ly]) in model.wheel_positions.iter().enumerate() {
            m[(2 * i, 0)] = 1.0;
            m[(2 * i, 2)] = -ly;
            m[(2 * i + 1, 1)] = 1.0;
            m[(2 * i + 1, 2)] = lx;
        }
        let b = nalgebra::DVector::from_column_slice(&contact);
        let v_svd = m.clone().pseudo_inverse(1e-12).unwrap() * &b;
        for k in 0..3 {
            assert!((out.velocity[k] - v_svd[k]).abs() < 1e-12);
        }
        // Optimality: any perturbed twist explains the wheels worse.
        let residual = |v: &[f64; 3]| {
            let implied = fit.implied_contact_velocities(v);
            implied
                .iter()
                .zip(contact.iter())
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        assert!((residual(&out.velocity) - out.residual_norm).abs() < 1e-12);
        for k in 0..3 {
            for delta in [-1e-3, 1e-3] {
                let mut v = out.velocity;
                v[k] += delta;
                assert!(residual(&v) > out.residual_norm);
            }
        }
        // A compromise: the platform turns left (towards the turned wheel),
        // slower than straight-ahead rolling would.
        assert!(out.velocity[2] > 0.0 && out.velocity[1] > 0.0);
        assert!(out.velocity[0] < 0.5 && out.velocity[0] > 0.45);
    }

    #[test]
    fn se2_integration_composes_like_the_exponential_map() {
        // Two half steps equal one full step for a constant twist (exact map).
        let pose = [1.0, -2.0, 0.7];
        let twist = [0.5, 0.2, 1.3];
        let once = integrate_se2(&pose, &twist, 0.4);
        let twice = integrate_se2(&integrate_se2(&pose, &twist, 0.2), &twist, 0.2);
        for k in 0..3 {
            assert!((once[k] - twice[k]).abs() < 1e-14);
        }
        // Pure rotation about the centre leaves the position in place;
        // pure translation for tiny ω reduces to x + R(θ) v dt.
        let spin = integrate_se2(&pose, &[0.0, 0.0, 2.0], 0.3);
        assert!((spin[0] - 1.0).abs() < 1e-15 && (spin[1] + 2.0).abs() < 1e-15);
        let straight = integrate_se2(&[0.0, 0.0, 0.0], &[1.0, 0.0, 1e-9], 1.0);
        assert!((straight[0] - 1.0).abs() < 1e-12 && straight[1].abs() < 1e-9);
    }

    #[test]
    fn wrap_angle_maps_into_the_half_open_interval() {
        use std::f64::consts::PI;
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
    }
}
