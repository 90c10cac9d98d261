//! The arm on the moving platform: the combined rigid-body model of
//! Eq. (2.26) for q = (ξ, η), ξ = (x, y, θ), built with
//! [`ArmModel::on_planar_base`] (prismatic x, prismatic y, revolute yaw in
//! front of the URDF chain, as `etna_model::wmm::WmmModel` does) but with a
//! massless base body: the chassis' own inertia stays in `platform_body`
//! (it carries the terrain terms), this tree adds everything the arm
//! contributes — its inertia seen by ξ, the coupling blocks M̄_ξη and its
//! Coriolis and gravity terms — so that the platform feels the arm's
//! reaction and the joints feel the platform's motion through one M̄(q).
//!
//! Modelling choice on terrain: the tree is planar (world-horizontal x, y,
//! yaw about the vertical); the chassis tilt enters only through the
//! gravity vector, which is the true gravity expressed in the chassis frame
//! and rotated by R_z(θ) — the arm's joint gravity torques are exact on a
//! slope, its kinetic energy neglects the roll/pitch rates of the
//! quasi-static suspension (as `platform_body` does for the chassis). On
//! flat ground the model is exact and conservative.
//!
//! Joint friction (viscous + tanh-regularised Coulomb) and end stops beyond
//! the URDF position limits (unilateral spring-damper) are returned with
//! their derivatives so the integrator can take them implicitly.

use crate::simulator::MAX_ARM_JOINTS;
use etna_model::arm::{self, ArmData, ArmModel, FrameId, Inertia, Pose};
use nalgebra::{DMatrix, DVector};

use super::params::ArmParams;

/// Number of planar base coordinates ξ.
pub const N_BASE: usize = 3;
const NQ_MAX: usize = N_BASE + MAX_ARM_JOINTS;

/// A joint-space generalised force with its derivatives, per arm joint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointForce {
    /// τ_f(η, η̇), N m.
    pub force: [f64; MAX_ARM_JOINTS],
    /// ∂τ_f/∂η̇ (diagonal), N m s/rad.
    pub d_velocity: [f64; MAX_ARM_JOINTS],
    /// ∂τ_f/∂η (diagonal), N m/rad.
    pub d_position: [f64; MAX_ARM_JOINTS],
}

/// Arm tree on the planar base with its preallocated workspace.
#[derive(Debug, Clone)]
pub struct MovingBaseArm {
    tree: ArmModel,
    data: ArmData,
    n: usize,
    tip: FrameId,
    q: [f64; NQ_MAX],
    qd: [f64; NQ_MAX],
    lower: [f64; MAX_ARM_JOINTS],
    upper: [f64; MAX_ARM_JOINTS],
    params: ArmParams,
    mass: f64,
}

impl MovingBaseArm {
    /// `arm` mounted at `mount` (platform body frame); at most
    /// [`MAX_ARM_JOINTS`] joints.
    pub fn new(arm: &ArmModel, mount: Pose, params: &ArmParams) -> Result<Self, String> {
        let n = arm.nq();
        if n > MAX_ARM_JOINTS {
            return Err(format!(
                "arm `{}` has {n} joints, at most {MAX_ARM_JOINTS} are supported",
                arm.name
            ));
        }
        let tree = arm.on_planar_base(Inertia::zero(), mount);
        let data = ArmData::new(&tree);
        let mut lower = [f64::NEG_INFINITY; MAX_ARM_JOINTS];
        let mut upper = [f64::INFINITY; MAX_ARM_JOINTS];
        for (k, j) in arm.joints.iter().enumerate() {
            lower[k] = j.limits.lower;
            upper[k] = j.limits.upper;
        }
        let mass = tree.inertias.iter().map(|y| y.mass).sum();
        Ok(Self {
            tip: tree.tip,
            tree,
            data,
            n,
            q: [0.0; NQ_MAX],
            qd: [0.0; NQ_MAX],
            lower,
            upper,
            params: params.clone(),
            mass,
        })
    }

    /// Number of arm joints n_m.
    pub fn joints(&self) -> usize {
        self.n
    }

    /// Total arm mass including the base link, kg.
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// Sets the state (ξ, ξ̇, η, η̇) and the gravity vector of the tree frame.
    pub fn set_state(
        &mut self,
        base_q: [f64; 3],
        base_qd: [f64; 3],
        eta: &[f64],
        eta_dot: &[f64],
        gravity: [f64; 3],
    ) {
        let n = self.n;
        self.q[..N_BASE].copy_from_slice(&base_q);
        self.qd[..N_BASE].copy_from_slice(&base_qd);
        self.q[N_BASE..N_BASE + n].copy_from_slice(&eta[..n]);
        self.qd[N_BASE..N_BASE + n].copy_from_slice(&eta_dot[..n]);
        self.tree.gravity = nalgebra::Vector3::from(gravity);
    }

    fn nq(&self) -> usize {
        N_BASE + self.n
    }

    /// M̄(q) (CRBA, plus the joint armature on the η diagonal) and
    /// h = C̄(q, q̇) q̇ + ḡ(q) (RNEA) at the state of
    /// [`MovingBaseArm::set_state`], Eq. (2.26).
    pub fn dynamics(&mut self) -> (&DMatrix<f64>, &DVector<f64>) {
        let nq = self.nq();
        arm::crba(&self.tree, &mut self.data, &self.q[..nq]);
        arm::nonlinear_effects(&self.tree, &mut self.data, &self.q[..nq], &self.qd[..nq]);
        for k in N_BASE..nq {
            self.data.mass_matrix[(k, k)] += self.params.joint_armature;
        }
        (&self.data.mass_matrix, &self.data.nonlinear_effects)
    }

    /// 6 × (3 + n_m) Jacobian of the end-effector frame, world-aligned, at its origin (Eq. 2.37).
    pub fn tip_jacobian(&mut self) -> &DMatrix<f64> {
        let nq = self.nq();
        arm::frame_jacobian(&self.tree, &mut self.data, &self.q[..nq], self.tip)
    }

    /// Kinetic energy ½ q̇ᵀ M̄ q̇ of the arm and its potential −Σ m_i g·c_i
    /// (zero at the tree origin, i.e. the contact plane under the platform
    /// centre) plus the end stops' spring energy, J.
    pub fn energy(&mut self) -> (f64, f64) {
        let nq = self.nq();
        arm::crba(&self.tree, &mut self.data, &self.q[..nq]);
        for k in N_BASE..nq {
            self.data.mass_matrix[(k, k)] += self.params.joint_armature;
        }
        let m = &self.data.mass_matrix;
        let mut kinetic = 0.0;
        for r in 0..nq {
            for c in 0..nq {
                kinetic += 0.5 * self.qd[r] * m[(r, c)] * self.qd[c];
            }
        }
        let g = self.tree.gravity;
        let mut potential = 0.0;
        for (pose, y) in self.data.o_m_i.iter().zip(&self.tree.inertias) {
            let moment = pose.translation * y.mass + pose.rotation * y.first_moment;
            potential -= g.dot(&moment);
        }
        for k in 0..self.n {
            let q = self.q[N_BASE + k];
            let beyond = (q - self.upper[k]).max(0.0) + (q - self.lower[k]).min(0.0);
            potential += 0.5 * self.params.limit_stiffness * beyond * beyond;
        }
        (kinetic, potential)
    }

    /// Centre of mass of the arm in the platform frame (yaw-aligned, origin
    /// at the contact plane under the platform centre), m, at the
    /// configuration of the last [`MovingBaseArm::dynamics`] or energy call.
    pub fn centre_of_mass(&self) -> [f64; 3] {
        let mut moment = nalgebra::Vector3::zeros();
        for (pose, y) in self.data.o_m_i.iter().zip(&self.tree.inertias) {
            moment += pose.translation * y.mass + pose.rotation * y.first_moment;
        }
        let c = moment / self.mass;
        let (dx, dy) = (c.x - self.q[0], c.y - self.q[1]);
        let (s, co) = self.q[2].sin_cos();
        [co * dx + s * dy, -s * dx + co * dy, c.z]
    }

    /// Horizontal linear momentum of the arm, rows x, y of M̄ q̇, kg m/s.
    pub fn horizontal_momentum(&mut self) -> [f64; 2] {
        let nq = self.nq();
        arm::crba(&self.tree, &mut self.data, &self.q[..nq]);
        let m = &self.data.mass_matrix;
        let row = |r: usize| (0..nq).map(|c| m[(r, c)] * self.qd[c]).sum::<f64>();
        [row(0), row(1)]
    }

    /// Joint friction and end-stop torques at (η, η̇), with their diagonal derivatives.
    pub fn joint_forces(&self, eta: &[f64], eta_dot: &[f64]) -> JointForce {
        let p = &self.params;
        let mut out = JointForce::default();
        for k in 0..self.n {
            let (q, w) = (eta[k], eta_dot[k]);
            let t = (w / p.friction_regularization_speed).tanh();
            out.force[k] = -p.joint_viscous * w - p.joint_coulomb * t;
            out.d_velocity[k] = -p.joint_viscous
                - p.joint_coulomb * (1.0 - t * t) / p.friction_regularization_speed;
            let beyond = if q < self.lower[k] {
                q - self.lower[k]
            } else if q > self.upper[k] {
                q - self.upper[k]
            } else {
                0.0
            };
            if beyond != 0.0 {
                out.force[k] -= p.limit_stiffness * beyond + p.limit_damping * w;
                out.d_position[k] = -p.limit_stiffness;
                out.d_velocity[k] -= p.limit_damping;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lru2() -> MovingBaseArm {
        let params = crate::physics::PhysicsParams::default();
        let (arm, mount) = params.build_arm().unwrap();
        MovingBaseArm::new(&arm, mount, &params.arm).unwrap()
    }

    #[test]
    fn base_rows_carry_the_arm_mass_and_the_mass_matrix_is_symmetric_positive_definite() {
        let mut a = lru2();
        let eta = [4.8, 2.9, 1.0, 4.2, 1.4, 1.3];
        a.set_state(
            [1.0, 2.0, 0.3],
            [0.0; 3],
            &eta,
            &[0.0; 6],
            [0.0, 0.0, -etna_model::STANDARD_GRAVITY],
        );
        let mass = a.mass();
        let (m, h) = a.dynamics();
        // Translating the base moves every arm body rigidly: M̄_xx = M̄_yy = Σ m_i.
        assert!((m[(0, 0)] - mass).abs() < 1e-12 && (m[(1, 1)] - mass).abs() < 1e-12);
        assert!((m - m.transpose()).norm() < 1e-12);
        assert!(m.clone().cholesky().is_some());
        // At rest on flat ground gravity has no horizontal or yaw component.
        assert!(h[0].abs() < 1e-12 && h[1].abs() < 1e-12 && h[2].abs() < 1e-12);
        assert!((4.7..4.75).contains(&mass), "Jaco2 mass {mass}");
    }

    #[test]
    fn potential_gradient_is_the_gravity_term() {
        let mut a = lru2();
        let eta = [0.3, 2.4, 1.7, 0.9, 2.0, -0.4];
        let g = [0.4, -0.2, -9.7];
        let pot = |a: &mut MovingBaseArm, e: &[f64; 6]| {
            a.set_state([0.5, -0.2, 0.7], [0.0; 3], e, &[0.0; 6], g);
            a.energy().1
        };
        a.set_state([0.5, -0.2, 0.7], [0.0; 3], &eta, &[0.0; 6], g);
        let (_, h) = a.dynamics();
        let h = h.clone();
        for k in 0..6 {
            let (mut up, mut down) = (eta, eta);
            up[k] += 1e-6;
            down[k] -= 1e-6;
            let fd = (pot(&mut a, &up) - pot(&mut a, &down)) / 2e-6;
            assert!(
                (fd - h[N_BASE + k]).abs() < 1e-6,
                "joint {k}: {fd} vs {}",
                h[N_BASE + k]
            );
        }
    }
}
