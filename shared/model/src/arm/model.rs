//! The immutable kinematic tree of a fixed-base arm (§2.2.2), Pinocchio's
//! `Model`: one-DOF joints in topological order (joint index = index in q),
//! the spatial inertia carried by each joint (URDF links joined by fixed
//! joints are merged into the body of their parent), and named frames.

use super::spatial::{Inertia, Motion, Pose};
use nalgebra::Vector3;

/// One-DOF joint kinds. URDF `continuous` is a `Revolute` without position
/// limits; `fixed` joints are merged away at build time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    Revolute,
    Prismatic,
}

/// Joint limits (SI units). Unlimited positions are ±∞.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower: f64,
    pub upper: f64,
    /// |q̇| ≤ this (rad/s or m/s); ∞ if not given.
    pub velocity: f64,
    /// |τ| ≤ this (N m or N); ∞ if not given.
    pub effort: f64,
}

impl JointLimits {
    pub fn unlimited() -> Self {
        Self {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity: f64::INFINITY,
            effort: f64::INFINITY,
        }
    }
}

/// A one-DOF joint of the tree.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub name: String,
    pub kind: JointKind,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Pose of the joint frame at q = 0 in the parent joint frame (or in the
    /// base frame for `parent == None`).
    pub placement: Pose,
    /// Parent joint; `None` = attached to the fixed base.
    pub parent: Option<usize>,
    pub limits: JointLimits,
}

impl Joint {
    /// Motion subspace S in the joint frame.
    #[inline]
    pub fn motion_subspace(&self) -> Motion {
        match self.kind {
            JointKind::Revolute => Motion::new(Vector3::zeros(), self.axis),
            JointKind::Prismatic => Motion::new(self.axis, Vector3::zeros()),
        }
    }

    /// Pose of the joint frame in the parent joint frame at position `q`.
    #[inline]
    pub fn transform(&self, q: f64) -> Pose {
        match self.kind {
            JointKind::Revolute => Pose {
                rotation: self.placement.rotation
                    * super::spatial::rotation_about_axis(&self.axis, q),
                translation: self.placement.translation,
            },
            JointKind::Prismatic => Pose {
                rotation: self.placement.rotation,
                translation: self.placement.translation + self.placement.rotation * (self.axis * q),
            },
        }
    }
}

/// A named frame rigidly attached to a joint body (or to the base).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub name: String,
    /// `None` = the fixed base.
    pub parent: Option<usize>,
    /// Pose in the parent joint frame.
    pub placement: Pose,
}

/// Identifier of a frame in [`ArmModel::frames`].
pub type FrameId = usize;

/// Immutable kinematic tree, built once (e.g. from URDF, see
/// [`ArmModel::from_urdf_file`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    pub name: String,
    /// Joints in topological order (parents before children); joint i moves
    /// coordinate q[i].
    pub joints: Vec<Joint>,
    /// Spatial inertia of the body moved by joint i, in joint frame i.
    pub inertias: Vec<Inertia>,
    /// Inertia of the bodies rigidly attached to the base (no effect on a
    /// fixed-base arm; carried by the platform in the WMM model).
    pub base_inertia: Inertia,
    /// Name of the base (root) frame.
    pub base_name: String,
    pub frames: Vec<Frame>,
    /// The task frame (end effector).
    pub tip: FrameId,
    /// Gravity acceleration in the base frame (default (0, 0, −9.81)).
    pub gravity: Vector3<f64>,
}

impl ArmModel {
    /// Number of joints = dim q.
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// Frame by name.
    pub fn frame_id(&self, name: &str) -> Option<FrameId> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// Joint by name.
    pub fn joint_id(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Total mass of the moving bodies.
    pub fn moving_mass(&self) -> f64 {
        self.inertias.iter().map(|y| y.mass).sum()
    }

    /// Selects another task frame.
    pub fn with_tip(mut self, tip: FrameId) -> Self {
        assert!(tip < self.frames.len(), "frame id {tip} out of range");
        self.tip = tip;
        self
    }

    /// The tree mounted on a planar base: prepends a prismatic x, a prismatic
    /// y and a revolute z (yaw) joint, so that q = (x, y, θ, η) is the
    /// WMM coordinate of §2.2.3, Eq. (2.26). The yaw body carries
    /// `base_body` (given about the platform frame) plus this tree's
    /// `base_inertia`; the tree's base frame sits at `mount` in the platform
    /// frame. Frames `platform` (the body frame) and the old base keep their
    /// names.
    pub fn on_planar_base(&self, base_body: Inertia, mount: Pose) -> ArmModel {
        let unlimited = JointLimits::unlimited();
        let planar = |name: &str, kind, axis: Vector3<f64>, parent| Joint {
            name: name.to_string(),
            kind,
            axis,
            placement: Pose::identity(),
            parent,
            limits: unlimited,
        };
        let mut joints = vec![
            planar("base_x", JointKind::Prismatic, Vector3::x(), None),
            planar("base_y", JointKind::Prismatic, Vector3::y(), Some(0)),
            planar("base_yaw", JointKind::Revolute, Vector3::z(), Some(1)),
        ];
        let yaw = 2;
        for j in &self.joints {
            let mut j = j.clone();
            match j.parent {
                None => {
                    j.parent = Some(yaw);
                    j.placement = mount.compose(&j.placement);
                }
                Some(p) => j.parent = Some(p + 3),
            }
            joints.push(j);
        }
        let mut inertias = vec![
            Inertia::zero(),
            Inertia::zero(),
            base_body.add(&mount.act_inertia(&self.base_inertia)),
        ];
        inertias.extend(self.inertias.iter().copied());
        let mut frames = vec![Frame {
            name: "platform".to_string(),
            parent: Some(yaw),
            placement: Pose::identity(),
        }];
        for f in &self.frames {
            let mut f = f.clone();
            match f.parent {
                None => {
                    f.parent = Some(yaw);
                    f.placement = mount.compose(&f.placement);
                }
                Some(p) => f.parent = Some(p + 3),
            }
            frames.push(f);
        }
        ArmModel {
            name: format!("{} on planar base", self.name),
            joints,
            inertias,
            base_inertia: Inertia::zero(),
            base_name: "world".to_string(),
            frames,
            tip: self.tip + 1,
            gravity: self.gravity,
        }
    }
}
