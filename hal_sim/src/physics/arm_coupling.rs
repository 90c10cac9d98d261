//! The seam between the platform body and the arm.
//!
//! The platform integrator hands the arm the motion of its mount
//! ([`MountMotion`]: body-frame acceleration, angular velocity and gravity)
//! and receives the arm's reaction wrench on the platform at the mount. A
//! recursive-Newton–Euler arm (etna_model::arm) with a moving base plugs in
//! here; until it lands, [`HeldArm`] keeps the joints at their initial
//! angles (brakes engaged) and its mass is part of the platform mass.

use crate::simulator::{ActuatorCommand, MAX_ARM_JOINTS};

/// Motion of the arm mount, body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MountMotion {
    /// Linear acceleration of the platform centre without gravity, m/s².
    pub linear_acceleration: [f64; 3],
    /// Angular velocity, rad/s.
    pub angular_velocity: [f64; 3],
    /// Gravity, m/s².
    pub gravity: [f64; 3],
}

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

/// Arm dynamics coupled to the moving platform.
pub trait ArmCoupling: Send {
    /// Advances the arm by `dt` with the mount moving as `mount`; returns the
    /// reaction wrench (f, m) the arm exerts on the platform at its centre,
    /// body frame, N and N m (beyond the static weight already in the platform mass).
    fn step(&mut self, mount: &MountMotion, command: &ActuatorCommand, dt: f64) -> [f64; 6];
    /// Joint state after the last step.
    fn joints(&self) -> &ArmJoints;
}

/// Arm held rigid at its initial pose (brakes / position hold); commanded
/// torques are recorded, not applied. Its weight is part of the platform mass.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldArm {
    joints: ArmJoints,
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

impl ArmCoupling for HeldArm {
    fn step(&mut self, _mount: &MountMotion, command: &ActuatorCommand, _dt: f64) -> [f64; 6] {
        let n = self.joints.count;
        self.joints.tau[..n].copy_from_slice(&command.arm_torque[..n]);
        [0.0; 6]
    }

    fn joints(&self) -> &ArmJoints {
        &self.joints
    }
}
