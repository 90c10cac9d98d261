//! State of the pose EKF: the nominal state (position, velocity, attitude,
//! gyro and accelerometer biases) and the 15-dimensional error state it is
//! corrected with (error-state formulation, [Sch+12]; Solà, "Quaternion
//! kinematics for the error-state Kalman filter", 2017, §5 with the global
//! attitude error).

use nalgebra::{Matrix3, SMatrix, UnitQuaternion, Vector3};

/// Dimension of the error state δx = (δp, δv, δϑ, δb_g, δb_a).
pub const N_ERROR: usize = 15;
/// Offset of δp (world position, m).
pub const POS: usize = 0;
/// Offset of δv (world velocity, m/s).
pub const VEL: usize = 3;
/// Offset of δϑ (attitude error, world frame: R = Exp(δϑ) R̂), rad.
pub const ATT: usize = 6;
/// Offset of δb_g (gyro bias, body frame), rad/s.
pub const BG: usize = 9;
/// Offset of δb_a (accelerometer bias, body frame), m/s².
pub const BA: usize = 12;

/// Error covariance P.
pub type ErrorCovariance = SMatrix<f64, N_ERROR, N_ERROR>;

/// The nominal state x̂.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalState {
    /// Platform centre in the world frame, m.
    pub position: Vector3<f64>,
    /// Velocity in the world frame, m/s.
    pub velocity: Vector3<f64>,
    /// Body → world rotation.
    pub attitude: UnitQuaternion<f64>,
    /// Gyro bias, rad/s.
    pub gyro_bias: Vector3<f64>,
    /// Accelerometer bias, m/s².
    pub accel_bias: Vector3<f64>,
}

impl Default for NominalState {
    fn default() -> Self {
        Self {
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            gyro_bias: Vector3::zeros(),
            accel_bias: Vector3::zeros(),
        }
    }
}

impl NominalState {
    /// Roll, pitch, yaw (Z-Y-X Euler angles), rad.
    pub fn rpy(&self) -> [f64; 3] {
        let (r, p, y) = self.attitude.euler_angles();
        [r, p, y]
    }

    /// Velocity in the body frame, R̂ᵀ v̂.
    pub fn body_velocity(&self) -> Vector3<f64> {
        self.attitude.inverse_transform_vector(&self.velocity)
    }

    /// `true` if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().all(|v| v.is_finite())
            && self.velocity.iter().all(|v| v.is_finite())
            && self.attitude.coords.iter().all(|v| v.is_finite())
            && self.gyro_bias.iter().all(|v| v.is_finite())
            && self.accel_bias.iter().all(|v| v.is_finite())
    }
}

/// The skew-symmetric matrix [a]× with [a]× b = a × b.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// E⁻¹ of the Z-Y-X Euler angles: δ(roll, pitch, yaw) = E⁻¹ δϑ for a small
/// world-frame rotation δϑ, where ω_world = E (φ̇, θ̇, ψ̇) with
/// E = [R_z R_y e_x, R_z e_y, e_z]. `None` at pitch ±90°.
pub fn euler_rates_from_world_rotation(rpy: &[f64; 3]) -> Option<Matrix3<f64>> {
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    let e = Matrix3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0);
    e.try_inverse()
}
