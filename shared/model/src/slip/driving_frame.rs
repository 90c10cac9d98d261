//! The instantaneous driving frame (x⃗, y⃗, z⃗) of Eq. (4.3)–(4.6) and the
//! gravity force components in it.
//!
//! The body frame (x, y, z) is rotated about x by the bogie angle ρ̄ into the
//! wheel plane, then about the wheel-plane normal by the lateral driving
//! angle β so that x⃗ points along the measured translational velocity:
//! v_x⃗ = ν, v_y⃗ = 0 (4.5)–(4.6).
//!
//! Conventions (the thesis leaves them implicit):
//! - β = atan2(v̄_y, v̄_x) is the direction of the measured translational
//!   velocity in the wheel plane and ν = ‖(v̄_x, v̄_y)‖ ≥ 0, so that a
//!   body-frame vector u has driving-frame components R_z(β)ᵀ u. (4.3) writes
//!   this rotation as R_z(β) with β measured the other way round; with
//!   either sign (4.5)–(4.6) hold. Reversing is β = π, so rolling resistance
//!   p2 ν always opposes the motion.
//! - The wheel odometry twist is computed in the instantaneous plane of
//!   motion (Fig. 4.1: v_z = 0), so R_x(ρ̄) acts on the three-dimensional
//!   vectors that are given in the body frame — the gravity force from the
//!   body attitude — and the twist rotates only by β. Applying R_x(ρ̄) of
//!   (4.3) literally to (v_x, v_y, ω) would mix m/s with rad/s.
//! - Attitude is roll φ and pitch θ of the body against gravity (Z-Y-X
//!   Euler angles, z up), so the unit gravity direction in the body frame is
//!   (sin θ, −sin φ cos θ, −cos φ cos θ). Only the ratios F_x⃗/F_z⃗ and
//!   F_y⃗/F_z⃗ enter (4.2), so the mass and g do not matter. Uphill (nose up,
//!   θ < 0) gives F_x⃗/F_z⃗ > 0: positive longitudinal slip p1 (F_x⃗/F_z⃗) ν.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Below this translational speed (m/s) the driving direction is undefined;
/// β is then 0. Every translational term of (4.2) carries ν, so the slip is
/// continuous there.
pub const STANDSTILL_SPEED: f64 = 1e-9;

/// Body attitude against gravity: roll φ and pitch θ (Z-Y-X Euler angles,
/// z up), rad. The IMU's attitude estimate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Attitude {
    /// Roll φ, rad.
    pub roll: f64,
    /// Pitch θ, rad (nose up is negative).
    pub pitch: f64,
}

impl Attitude {
    /// Level.
    pub const LEVEL: Self = Self {
        roll: 0.0,
        pitch: 0.0,
    };

    /// From roll and pitch, rad.
    pub const fn new(roll: f64, pitch: f64) -> Self {
        Self { roll, pitch }
    }

    /// Unit vector along gravity (downwards) in the body frame:
    /// (sin θ, −sin φ cos θ, −cos φ cos θ).
    pub fn gravity_direction_body(&self) -> [f64; 3] {
        let (sr, cr) = self.roll.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        [sp, -sr * cp, -cr * cp]
    }

    /// Tilt of the body z axis from the vertical, rad.
    pub fn tilt(&self) -> f64 {
        (self.roll.cos() * self.pitch.cos()).clamp(-1.0, 1.0).acos()
    }

    /// The attitude whose gravity direction in the body frame is `g` (any
    /// length > 0): the inverse of [`Attitude::gravity_direction_body`].
    pub fn from_gravity_direction(g: [f64; 3]) -> Self {
        let n = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
        Self {
            roll: (-g[1]).atan2(-g[2]),
            pitch: (g[0] / n).clamp(-1.0, 1.0).asin(),
        }
    }
}

/// The gravity force components of (4.2) in the driving frame, as ratios to
/// the normal component F_z⃗.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceRatios {
    /// F_x⃗ / F_z⃗, –.
    pub longitudinal: f64,
    /// F_y⃗ / F_z⃗, –.
    pub lateral: f64,
}

/// R_x(ρ̄) of Eq. (4.3).
pub fn rotation_x(rho_bar: f64) -> Matrix3<f64> {
    let (s, c) = rho_bar.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// R_z(β) of Eq. (4.3) (and R_z(θ) of (2.4), (4.23), (4.25)).
pub fn rotation_z(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The instantaneous driving frame of Eq. (4.3)–(4.4): lateral driving
/// angle β and bogie angle ρ̄ (ρ1 = ρ2 = ρ̄ under the bogie control).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DrivingFrame {
    /// Lateral driving angle β = atan2(v̄_y, v̄_x), rad.
    pub beta: f64,
    /// Bogie angle ρ̄ between the body and the wheel plane, rad.
    pub rho_bar: f64,
}

impl DrivingFrame {
    /// The frame of the measured body twist `twist` = (v̄_x, v̄_y, ω̄): x⃗
    /// along its translational part (β = 0 at standstill).
    pub fn of_twist(twist: &[f64; 3], rho_bar: f64) -> Self {
        let beta = if twist[0].hypot(twist[1]) > STANDSTILL_SPEED {
            twist[1].atan2(twist[0])
        } else {
            0.0
        };
        Self { beta, rho_bar }
    }

    /// The rotation taking body-frame vectors into the driving frame,
    /// R_z(β)ᵀ R_x(ρ̄) (Eq. 4.4 with the sign convention of the module doc).
    pub fn body_to_driving(&self) -> Matrix3<f64> {
        rotation_z(self.beta).transpose() * rotation_x(self.rho_bar)
    }

    /// A planar twist (v_x, v_y, ω) of the wheel plane in the driving frame
    /// (v_x⃗, v_y⃗, ω⃗): rotation by β only (the twist is measured in the plane
    /// of motion).
    pub fn twist_to_driving(&self, twist: &[f64; 3]) -> [f64; 3] {
        let (s, c) = self.beta.sin_cos();
        [
            c * twist[0] + s * twist[1],
            -s * twist[0] + c * twist[1],
            twist[2],
        ]
    }

    /// The inverse of [`DrivingFrame::twist_to_driving`].
    pub fn twist_from_driving(&self, twist: &[f64; 3]) -> [f64; 3] {
        let (s, c) = self.beta.sin_cos();
        [
            c * twist[0] - s * twist[1],
            s * twist[0] + c * twist[1],
            twist[2],
        ]
    }

    /// A force given in the body frame, in the driving frame
    /// (F_x⃗, F_y⃗, F_z⃗) = R_z(β)ᵀ R_x(ρ̄) F.
    pub fn force_to_driving(&self, force_body: &[f64; 3]) -> [f64; 3] {
        let f = self.body_to_driving() * Vector3::from_row_slice(force_body);
        [f[0], f[1], f[2]]
    }

    /// The gravity force ratios F_x⃗/F_z⃗, F_y⃗/F_z⃗ of (4.2) for the body
    /// attitude `attitude`.
    pub fn gravity_ratios(&self, attitude: &Attitude) -> ForceRatios {
        ForceRatios::of_force(&self.force_to_driving(&attitude.gravity_direction_body()))
    }
}

impl ForceRatios {
    /// From a driving-frame force (F_x⃗, F_y⃗, F_z⃗). F_z⃗ = 0 (the wheel plane
    /// vertical) has no meaning for (4.2); the ratios are then 0.
    pub fn of_force(force: &[f64; 3]) -> Self {
        if force[2] == 0.0 {
            return Self::default();
        }
        Self {
            longitudinal: force[0] / force[2],
            lateral: force[1] / force[2],
        }
    }
}
