//! How the arm is attached to the platform in the physics core.
//!
//! Earlier this was a trait seam (mount motion in, reaction wrench out).
//! A wrench seam cannot be energy-consistent at one step: the arm's reaction
//! depends on the platform acceleration of the same step and vice versa. The
//! dynamic arm is therefore integrated *jointly* with the platform (one
//! linear system with the combined M̄(q), see `sim`), and this module only
//! selects between that and the rigid arm.

use super::arm_dynamics::MovingBaseArm;
use crate::simulator::MAX_ARM_JOINTS;

/// Joint state of the arm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmJoints {
    /// Number of joints.
    pub count: usize,
    /// Positions, rad.
    pub q: [f64; MAX_ARM_JOINTS],
    /// Velocities, rad/s.
    pub qd: [f64; MAX_ARM_JOINTS],
    /// Applied torques, N m.
    pub tau: [f64; MAX_ARM_JOINTS],
}

/// Arm held rigid at its initial pose (brakes / position hold); commanded
/// torques are recorded, not applied. Its weight is part of the platform mass.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldArm {
    /// Joint state (constant positions, zero velocities).
    pub joints: ArmJoints,
}

impl HeldArm {
    /// Arm held at `q` (empty: no arm, LRU1).
    pub fn new(q: &[f64]) -> Self {
        let count = q.len().min(MAX_ARM_JOINTS);
        let mut joints = ArmJoints {
            count,
            ..ArmJoints::default()
        };
        joints.q[..count].copy_from_slice(&q[..count]);
        Self { joints }
    }
}

/// The arm of a [`super::PhysicsSim`].
#[derive(Debug, Clone)]
pub enum ArmCoupling {
    /// Rigid arm (or none): LRU1, or `physics.arm.coupling = "held"`.
    Held(HeldArm),
    /// Joints integrated with the platform through M̄(q).
    Dynamic {
        /// Tree model and workspace.
        model: Box<MovingBaseArm>,
        /// Joint state.
        joints: ArmJoints,
    },
}

impl ArmCoupling {
    /// Joint state after the last step.
    pub fn joints(&self) -> &ArmJoints {
        match self {
            Self::Held(h) => &h.joints,
            Self::Dynamic { joints, .. } => joints,
        }
    }
}
