//! Spatial algebra (Featherstone, "Rigid Body Dynamics Algorithms", ch. 2) in
//! the ordering Pinocchio uses: motions are (linear, angular), forces are
//! (force, moment), both expressed in a frame and taken about its origin.
//!
//! Everything is `Copy` and lives on the stack so that the recursive
//! algorithms never allocate.

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// Skew-symmetric cross-product matrix: `skew(a) * b == a × b`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rotation of URDF `rpy` (fixed-axis roll about x, then pitch about y, then
/// yaw about z): `R = Rz(yaw) Ry(pitch) Rx(roll)`. The same matrix is the
/// yaw-pitch-roll (ψ, θ, ϕ) Euler parameterisation of the thesis (§3.3).
pub fn rotation_from_rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Inverse of [`rotation_from_rpy`]: (roll, pitch, yaw) with pitch in
/// [−π/2, π/2]; at pitch = ±π/2 (gimbal lock) roll is set to 0.
pub fn rpy_from_rotation(r: &Matrix3<f64>) -> Vector3<f64> {
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    if r[(2, 0)].abs() < 1.0 - 1e-12 {
        Vector3::new(
            r[(2, 1)].atan2(r[(2, 2)]),
            pitch,
            r[(1, 0)].atan2(r[(0, 0)]),
        )
    } else {
        Vector3::new(0.0, pitch, (-r[(0, 1)]).atan2(r[(1, 1)]))
    }
}

/// Rotation by `angle` about the unit vector `axis` (Rodrigues).
#[inline]
pub fn rotation_about_axis(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let (x, y, z) = (axis.x, axis.y, axis.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// A rigid transform: the pose of a child frame in its parent frame,
/// `x_parent = rotation * x_child + translation` (an element of SE(3)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// URDF `<origin xyz rpy>`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self {
            rotation: rotation_from_rpy(rpy[0], rpy[1], rpy[2]),
            translation: Vector3::from(xyz),
        }
    }

    /// `self * other`: pose of `other`'s child in `self`'s parent.
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.rotation.transpose();
        Pose {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// Motion in child coordinates → parent coordinates.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let angular = self.rotation * m.angular;
        Motion {
            linear: self.rotation * m.linear + self.translation.cross(&angular),
            angular,
        }
    }

    /// Motion in parent coordinates → child coordinates.
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rotation.transpose();
        Motion {
            linear: rt * (m.linear - self.translation.cross(&m.angular)),
            angular: rt * m.angular,
        }
    }

    /// Force in child coordinates → parent coordinates.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let linear = self.rotation * f.linear;
        Force {
            linear,
            angular: self.rotation * f.angular + self.translation.cross(&linear),
        }
    }

    /// Spatial inertia in child coordinates → parent coordinates.
    #[inline]
    pub fn act_inertia(&self, y: &Inertia) -> Inertia {
        let p = &self.translation;
        let rh = self.rotation * y.first_moment;
        let rot = self.rotation * y.rotational * self.rotation.transpose();
        // I' = R I Rᵀ − ([Rh]×[p]× + [p]×[Rh]× + m[p]×²), using
        // [a]×[b]× = b aᵀ − (a·b) 1.
        let cross = p * rh.transpose() + rh * p.transpose()
            - Matrix3::from_diagonal_element(2.0 * rh.dot(p))
            + y.mass * (p * p.transpose() - Matrix3::from_diagonal_element(p.norm_squared()));
        Inertia {
            mass: y.mass,
            first_moment: rh + y.mass * p,
            rotational: rot - cross,
        }
    }
}

/// Spatial motion vector (twist or its derivative): linear part about the
/// frame origin, angular part.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Motion {
    pub fn zero() -> Self {
        Self::default()
    }

    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// `self × m` (motion cross product).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// `self ×* f` (force cross product, the dual of [`Self::cross_motion`]).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion {
            linear: self.linear * s,
            angular: self.angular * s,
        }
    }

    #[inline]
    pub fn add(&self, o: &Motion) -> Motion {
        Motion {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }

    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }

    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            linear: Vector3::new(v[0], v[1], v[2]),
            angular: Vector3::new(v[3], v[4], v[5]),
        }
    }

    /// 6×6 matrix of `self ×` acting on motions.
    pub fn cross_motion_matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        let w = skew(&self.angular);
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        x.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&skew(&self.linear));
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
        x
    }

    /// 6×6 matrix of `self ×*` acting on forces (= −(self ×)ᵀ).
    pub fn cross_force_matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        let w = skew(&self.angular);
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&skew(&self.linear));
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
        x
    }
}

/// Spatial force vector (wrench): force, and moment about the frame origin.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force {
    pub linear: Vector3<f64>,
    pub angular: Vector3<f64>,
}

impl Force {
    pub fn zero() -> Self {
        Self::default()
    }

    /// Power pairing ⟨f, m⟩.
    #[inline]
    pub fn dot(&self, m: &Motion) -> f64 {
        self.linear.dot(&m.linear) + self.angular.dot(&m.angular)
    }

    #[inline]
    pub fn add(&self, o: &Force) -> Force {
        Force {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }

    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }
}

/// Spatial inertia of a rigid body about the origin of the frame it is
/// expressed in: mass m, first moment h = m c (c: centre of mass) and
/// rotational inertia about the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertia {
    pub mass: f64,
    pub first_moment: Vector3<f64>,
    pub rotational: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            rotational: Matrix3::zeros(),
        }
    }

    /// From mass, centre of mass and the rotational inertia about the centre
    /// of mass (URDF `<inertial>` after rotating it into the link frame).
    pub fn from_com(mass: f64, com: Vector3<f64>, inertia_about_com: Matrix3<f64>) -> Self {
        // Parallel-axis theorem: I_o = I_c − m [c]×².
        let cc = skew(&com);
        Self {
            mass,
            first_moment: com * mass,
            rotational: inertia_about_com - mass * cc * cc,
        }
    }

    /// Centre of mass (origin for a massless body).
    pub fn com(&self) -> Vector3<f64> {
        if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        }
    }

    /// Rotational inertia about the centre of mass.
    pub fn inertia_about_com(&self) -> Matrix3<f64> {
        let cc = skew(&self.com());
        self.rotational + self.mass * cc * cc
    }

    #[inline]
    pub fn add(&self, o: &Inertia) -> Inertia {
        Inertia {
            mass: self.mass + o.mass,
            first_moment: self.first_moment + o.first_moment,
            rotational: self.rotational + o.rotational,
        }
    }

    /// Momentum `I v` of the body moving with twist `v`.
    #[inline]
    pub fn apply(&self, v: &Motion) -> Force {
        let h = &self.first_moment;
        Force {
            linear: v.linear * self.mass - h.cross(&v.angular),
            angular: self.rotational * v.angular + h.cross(&v.linear),
        }
    }

    /// 6×6 matrix `[[m 1, −[h]×], [[h]×, I_o]]`.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let mut y = Matrix6::zeros();
        let hx = skew(&self.first_moment);
        y.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::from_diagonal_element(self.mass));
        y.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hx));
        y.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx);
        y.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotational);
        y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_pose() -> Pose {
        Pose::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -0.7, 1.9])
    }

    #[test]
    fn rpy_round_trip() {
        let rpy = Vector3::new(0.4, -0.7, 1.9);
        let r = rotation_from_rpy(rpy.x, rpy.y, rpy.z);
        assert!((rpy_from_rotation(&r) - rpy).norm() < 1e-12);
        assert!((r * r.transpose() - Matrix3::identity()).norm() < 1e-12);
    }

    #[test]
    fn inertia_transform_matches_parallel_axis_theorem() {
        let y = Inertia::from_com(
            2.0,
            Vector3::new(0.1, 0.0, -0.05),
            Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.03)),
        );
        let x = sample_pose();
        let moved = x.act_inertia(&y);
        let com = x.transform_point(&y.com());
        let ic = x.rotation * y.inertia_about_com() * x.rotation.transpose();
        let expected = Inertia::from_com(2.0, com, ic);
        assert!((moved.rotational - expected.rotational).norm() < 1e-12);
        assert!((moved.first_moment - expected.first_moment).norm() < 1e-12);
    }

    #[test]
    fn power_is_invariant_under_frame_change() {
        let x = sample_pose();
        let m = Motion::new(Vector3::new(0.1, 0.2, -0.3), Vector3::new(-1.0, 0.5, 0.25));
        let f = Force {
            linear: Vector3::new(3.0, -1.0, 2.0),
            angular: Vector3::new(0.2, 0.1, -0.4),
        };
        let p_child = f.dot(&m);
        let p_parent = x.act_force(&f).dot(&x.act_motion(&m));
        assert!((p_child - p_parent).abs() < 1e-12);
        assert!((x.act_inv_motion(&x.act_motion(&m)).to_vector() - m.to_vector()).norm() < 1e-12);
        // Momentum transforms like a force.
        let y = Inertia::from_com(
            1.5,
            Vector3::new(0.0, 0.1, 0.2),
            Matrix3::from_diagonal(&Vector3::new(0.02, 0.01, 0.03)),
        );
        let h_parent = x.act_inertia(&y).apply(&x.act_motion(&m));
        let h_child = x.act_force(&y.apply(&m));
        assert!((h_parent.to_vector() - h_child.to_vector()).norm() < 1e-12);
        assert!((y.to_matrix() * m.to_vector() - y.apply(&m).to_vector()).norm() < 1e-12);
        assert!(
            (m.cross_force_matrix() + m.cross_motion_matrix().transpose()).norm() < 1e-15,
            "×* = −(×)ᵀ"
        );
    }
}
