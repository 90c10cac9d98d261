//! Wheel odometry: least-squares body velocity from measured steering angles
//! and wheel speeds, the pseudo-inverse of Eq. (2.9).
//!
//! The 8×3 matrix of (2.9) depends on the geometry only, so its
//! pseudo-inverse (Jᵀ J)⁻¹ Jᵀ is computed once in [`WheelOdometry::new`];
//! [`WheelOdometry::estimate`] is a 3×8 matrix–vector product.

use super::geometry::{PlatformModel, N_WHEELS};
use nalgebra::{SMatrix, SVector};
use std::fmt;

const ROWS: usize = 2 * N_WHEELS;

/// The wheel positions do not determine a planar velocity (all steering axes coincide).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DegenerateGeometry;

impl fmt::Display for DegenerateGeometry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "wheel positions give a rank-deficient odometry matrix (2.9): at least two steering axes must be apart"
        )
    }
}

impl std::error::Error for DegenerateGeometry {}

/// Wheel-odometry estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryEstimate {
    /// Least-squares body velocity (v_x, v_y, ω), m/s, m/s, rad/s.
    pub velocity: [f64; 3],
    /// RMS of the misfit of (2.9) over its 8 rows, m/s: 0 for a
    /// constraint-consistent wheel set (2.12), large when wheels slip or the
    /// steering does not match its ICR.
    pub residual: f64,
}

/// Wheel odometry of a platform: the matrix of (2.9) and its pseudo-inverse.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelOdometry {
    jacobian: SMatrix<f64, ROWS, 3>,
    pseudo_inverse: SMatrix<f64, 3, ROWS>,
    wheel_radius: f64,
}

impl WheelOdometry {
    /// Builds the matrix of (2.9) and its Moore–Penrose pseudo-inverse.
    pub fn new(model: &PlatformModel) -> Result<Self, DegenerateGeometry> {
        let mut jacobian = SMatrix::<f64, ROWS, 3>::zeros();
        for (i, &[lx, ly]) in model.wheel_positions.iter().enumerate() {
            jacobian[(2 * i, 0)] = 1.0;
            jacobian[(2 * i, 2)] = -ly;
            jacobian[(2 * i + 1, 1)] = 1.0;
            jacobian[(2 * i + 1, 2)] = lx;
        }
        let normal = jacobian.transpose() * jacobian;
        // A condition check instead of a bare inverse: coincident axes give a
        // singular normal matrix whose "inverse" would be numerically garbage.
        let eig = normal.symmetric_eigenvalues();
        let (min, max) = eig.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| {
            (lo.min(e), hi.max(e))
        });
        if min.is_nan() || min <= 1e-9 * max {
            return Err(DegenerateGeometry);
        }
        let inverse = normal.try_inverse().ok_or(DegenerateGeometry)?;
        Ok(Self {
            jacobian,
            pseudo_inverse: inverse * jacobian.transpose(),
            wheel_radius: model.wheel_radius,
        })
    }

    /// The matrix of (2.9).
    pub fn jacobian(&self) -> &SMatrix<f64, ROWS, 3> {
        &self.jacobian
    }

    /// Least-squares solution of (2.9) for measured steering angles φ_i (rad)
    /// and wheel speeds ω_w,i (rad/s), with v_w,i = r_w ω_w,i (2.5) and
    /// (v_x,i, v_y,i) = v_w,i (cos φ_i, sin φ_i) (2.6).
    pub fn estimate(
        &self,
        steering: &[f64; N_WHEELS],
        wheel_speed: &[f64; N_WHEELS],
    ) -> OdometryEstimate {
        let mut b = SVector::<f64, ROWS>::zeros();
        for i in 0..N_WHEELS {
            let v = self.wheel_radius * wheel_speed[i];
            let (s, c) = steering[i].sin_cos();
            b[2 * i] = v * c;
            b[2 * i + 1] = v * s;
        }
        let v = self.pseudo_inverse * b;
        let misfit = self.jacobian * v - b;
        OdometryEstimate {
            velocity: [v[0], v[1], v[2]],
            residual: (misfit.norm_squared() / ROWS as f64).sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::platform::velocity_kinematics::wheel_steering;
    use std::f64::consts::PI;

    fn wheel_set(model: &PlatformModel, v: &[f64; 3]) -> ([f64; 4], [f64; 4]) {
        let s = wheel_steering(model, v);
        let mut phi = [0.0; 4];
        let mut w = [0.0; 4];
        for i in 0..4 {
            phi[i] = s[i].angle;
            w[i] = s[i].speed / model.wheel_radius;
        }
        (phi, w)
    }

    #[test]
    fn consistent_wheel_set_recovers_the_body_velocity_exactly() {
        let m = PlatformModel::lru();
        let odo = WheelOdometry::new(&m).unwrap();
        for v in [
            [0.3, 0.0, 0.0],
            [0.2, -0.1, 0.6],
            [0.0, 0.0, -1.0],
            [-0.25, 0.3, 0.1],
        ] {
            let (phi, w) = wheel_set(&m, &v);
            let e = odo.estimate(&phi, &w);
            for (a, b) in e.velocity.iter().zip(&v) {
                assert!((a - b).abs() < 1e-12, "{v:?}: {e:?}");
            }
            assert!(e.residual < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn flipped_wheel_rolling_backwards_is_the_same_motion() {
        let m = PlatformModel::lru();
        let odo = WheelOdometry::new(&m).unwrap();
        let v = [0.2, 0.1, 0.4];
        let (mut phi, mut w) = wheel_set(&m, &v);
        phi[1] -= PI;
        w[1] = -w[1];
        let e = odo.estimate(&phi, &w);
        for (a, b) in e.velocity.iter().zip(&v) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!(e.residual < 1e-12);
    }

    #[test]
    fn inconsistent_wheel_set_is_flagged_by_its_residual() {
        let m = PlatformModel::lru();
        let odo = WheelOdometry::new(&m).unwrap();
        // All wheels straight ahead at 0.3 m/s except FL, which points sideways.
        let phi = [PI / 2.0, 0.0, 0.0, 0.0];
        let w = [3.0; 4];
        let e = odo.estimate(&phi, &w);
        // Hand value: b = (0,.3 | .3,0 | .3,0 | .3,0). The layout is symmetric,
        // so Jᵀ J = diag(4, 4, 4 (l_x² + l_y²)) and Jᵀ b = (0.9, 0.3, 0.3 (l_x + l_y)).
        let (lx, ly) = (0.35, 0.33);
        let omega_hand = 0.3 * (lx + ly) / (4.0 * (lx * lx + ly * ly));
        assert!((e.velocity[0] - 0.225).abs() < 1e-12, "{e:?}");
        assert!((e.velocity[1] - 0.075).abs() < 1e-12, "{e:?}");
        assert!((e.velocity[2] - omega_hand).abs() < 1e-12, "{e:?}");
        // RMS misfit, independently computed with numpy.linalg.lstsq: 0.106089 m/s.
        assert!((e.residual - 0.106089).abs() < 1e-6, "{e:?}");
    }

    #[test]
    fn coincident_axes_are_refused() {
        let mut m = PlatformModel::lru();
        m.wheel_positions = [[0.3, 0.2]; 4];
        assert_eq!(WheelOdometry::new(&m), Err(DegenerateGeometry));
    }
}
