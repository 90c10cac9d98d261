//! The task-space kinematic stability condition of the whole-body tracking
//! controller, Eq. (3.79)–(3.80), with the task augmented by three arm
//! joints q_y, and its locked-steering form at the end of the trajectory
//! (§3.3.3, first variant: the last of q_y alone stays in the null space).
//!
//! With q = (x, y, θ, η) and q̇ = S(q, φ) v, v = (ν, η̇), the platform part of
//! q̇ is R_z(θ) Σ(β, κ) ν = R_z(θ) ᵇw with the body twist ᵇw = (v_x, v_y, ω).
//! While tracking, (3.80) fixes η̇_y, and (3.79) is linear in the six
//! unknowns (ᵇw, η̇_free) of the platform and the other three joints:
//!
//! ```text
//! [J_xy R_z(θ) | J_θ | J_free] (ᵇw, η̇_free) = ẋ_des − Ω_x x̃ − J_y η̇_y,ref
//! ```
//!
//! and (ν, β, κ) follow from ᵇw as in (3.83)–(3.85): ν = |ᵇw_xy|,
//! β = atan2(w_y, w_x), κ = ω/ν. With the steering locked at (β̄, κ̄) the
//! unknowns are ν and five joints, and (3.80) fixes the last of q_y only.
//! Below a minimum |ᵇw_xy| the steering direction is undefined: the solver
//! then keeps the last (β, κ) and solves the locked form, which satisfies
//! (3.79) exactly with the arm taking up what the platform cannot.
//!
//! q_y defaults to joints 1, 4, 6 instead of the thesis' 4, 5, 6 (see
//! [`DEFAULT_NULL_JOINTS`]).
//!
//! The torque law (3.74) needs v̇_ref, and the reduced dynamics need
//! φ̇_ref = (β̇, κ̇). Both are the total time derivative of the solution
//! along the measured motion: differentiating J_a q̇_ref = ẋ_des − Ω_x x̃
//! gives J_a q̈_ref = ẍ_des − Ω_x (ẋ − ẋ_des) − J̇_a q̇_ref, with the same
//! 6 × 6 matrix on the unknown rates ([`TaskKinematicStability::rates`]). No
//! numerical differentiation, so no lag and no noise gain.

use crate::parameter::InvalidParameter;
use nalgebra::{Matrix6, SMatrix, Vector3, Vector6};
use std::cell::Cell;

/// Configuration coordinates q = (x, y, θ, η_1..6).
pub const NQ: usize = 9;
/// Task dimension m (position and yaw-pitch-roll of the end effector).
pub const M: usize = 6;
/// Number of null-space coordinates q_y while tracking.
pub const N_Y: usize = 3;
/// The default q_y: arm joints 1, 4, 6 (0-based 0, 3, 5). The thesis
/// (Exp. 3.7) uses joints 4, 5, 6; with the arm upright on the platform,
/// joint 1 turns the arm about a vertical axis just as the platform's yaw
/// does, so platform, joints 1–3 with the wrist fixed reach only five task
/// coordinates (no roll) and (3.79)–(3.80) is singular everywhere. Fixing
/// joint 1 instead gives the platform the planar motion alone. See
/// docs/architecture.md.
pub const DEFAULT_NULL_JOINTS: [usize; N_Y] = [0, 3, 5];

/// Gains of (3.79)–(3.80) and the steering hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskKinematicGains {
    /// Ω_x, 1/s (Table 3.1, Exp. 3.7: (0.7, 0.5, 0.5, 0.1, 0.1, 0.1)).
    pub omega_x: [f64; M],
    /// L of (3.80), 1/s (Table 3.1: 0.1), per null-space joint.
    pub null_space: [f64; N_Y],
    /// The null-space coordinates q_y while tracking: arm joint indices
    /// (0-based, distinct). The last one alone stays in the null space
    /// when the steering is locked.
    pub null_joints: [usize; N_Y],
    /// Below this |ᵇw_xy| the steering is held, m/s.
    pub min_speed: f64,
}

impl Default for TaskKinematicGains {
    fn default() -> Self {
        Self {
            omega_x: [0.7, 0.5, 0.5, 0.1, 0.1, 0.1],
            null_space: [0.1; N_Y],
            null_joints: DEFAULT_NULL_JOINTS,
            min_speed: 0.005,
        }
    }
}

impl TaskKinematicGains {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        for (key, v) in [
            ("omega_x", &self.omega_x[..]),
            ("null_space", &self.null_space[..]),
        ] {
            if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
                return Err(InvalidParameter::new(
                    key,
                    format!("gains must be finite and > 0, got {x}"),
                ));
            }
        }
        let j = self.null_joints;
        if j.iter().any(|k| *k >= 6) || j[0] == j[1] || j[0] == j[2] || j[1] == j[2] {
            return Err(InvalidParameter::new(
                "null_space_joints",
                format!(
                    "must be three distinct arm joints 1–6, got {:?}",
                    j.map(|k| k.wrapping_add(1))
                ),
            ));
        }
        if !(self.min_speed.is_finite() && self.min_speed > 0.0) {
            return Err(InvalidParameter::new(
                "min_speed",
                format!("must be finite and > 0, got {}", self.min_speed),
            ));
        }
        Ok(())
    }
}

/// The tracking errors and desired rates the condition is solved for.
#[derive(Debug, Clone, Copy)]
pub struct TaskKinematicInput<'a> {
    /// Analytical Jacobian ∂x/∂q of the task x = (p, ψ, θ, ϕ), 6 × 9.
    pub jacobian: &'a SMatrix<f64, M, NQ>,
    /// Platform heading θ, rad.
    pub heading: f64,
    /// x̃ = x − x_des (angles wrapped).
    pub task_error: &'a Vector6<f64>,
    /// ẋ_des.
    pub task_velocity_des: &'a Vector6<f64>,
    /// η − η_des of all six joints (only the null-space ones are used).
    pub joint_error: &'a [f64; 6],
    /// η̇_des of all six joints (only the null-space ones are used).
    pub joint_velocity_des: &'a [f64; 6],
}

/// (φ_ref, v_ref) solving the condition.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TaskKinematicReference {
    /// ν_ref, m/s.
    pub nu: f64,
    /// β_ref, rad.
    pub beta: f64,
    /// κ_ref, 1/m.
    pub kappa: f64,
    /// η̇_ref, rad/s.
    pub joint_rates: [f64; 6],
    /// The steering was held at its last (β, κ) (locked form solved).
    pub holding: bool,
    /// Smallest singular value of the 6 × 6 system (distance to a
    /// singularity of the augmented task).
    pub sigma_min: f64,
    /// Solved damped (σ_min below [`DAMPING_THRESHOLD`]): (3.79) holds
    /// only approximately.
    pub damped: bool,
}

impl TaskKinematicReference {
    /// ᵇw = Σ(β, κ) ν, the platform body twist.
    pub fn body_twist(&self) -> [f64; 3] {
        let (s, c) = self.beta.sin_cos();
        [c * self.nu, s * self.nu, self.kappa * self.nu]
    }
}

/// The measured motion and the desired accelerations that the rates of the
/// reference are taken along ([`TaskKinematicStability::rates`]).
#[derive(Debug, Clone, Copy)]
pub struct TaskKinematicMotion<'a> {
    /// J̇_a along the measured q̇, 6 × 9.
    pub jacobian_rate: &'a SMatrix<f64, M, NQ>,
    /// Measured θ̇, rad/s.
    pub heading_rate: f64,
    /// Measured ẋ = J_a q̇.
    pub task_velocity: &'a Vector6<f64>,
    /// ẍ_des.
    pub task_acceleration_des: &'a Vector6<f64>,
    /// Measured η̇, rad/s.
    pub joint_velocity: &'a [f64; 6],
    /// η̈_des of all six joints (only the null-space ones are used).
    pub joint_acceleration_des: &'a [f64; 6],
}

/// Time derivative of a [`TaskKinematicReference`]: v̇_ref = (ν̇, η̈) and φ̇_ref.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TaskKinematicRates {
    /// ν̇_ref, m/s².
    pub nu_dot: f64,
    /// β̇_ref, rad/s.
    pub beta_dot: f64,
    /// κ̇_ref, 1/(m s).
    pub kappa_dot: f64,
    /// η̈_ref, rad/s².
    pub joint_accelerations: [f64; 6],
}

/// The system matrix was singular (task singularity of the augmented task).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SingularTask;

/// Solver of (3.79)–(3.80), keeping the last steering for the hold.
#[derive(Debug, Clone, PartialEq)]
pub struct TaskKinematicStability {
    gains: TaskKinematicGains,
    /// The arm joints (0-based) solved from (3.79) while tracking.
    free: [usize; 6 - N_Y],
    /// … and with the steering locked.
    locked_free: [usize; 5],
    held_beta: f64,
    held_kappa: f64,
    /// The last factorization (shared by a solve and its rates).
    factorization: Cell<Option<Factorization>>,
}

impl TaskKinematicStability {
    /// From gains (validated here).
    pub fn new(gains: &TaskKinematicGains) -> Result<Self, InvalidParameter> {
        gains.validate()?;
        let mut free = [0; 6 - N_Y];
        for (slot, k) in free
            .iter_mut()
            .zip((0..6).filter(|k| !gains.null_joints.contains(k)))
        {
            *slot = k;
        }
        let kept = gains.null_joints[N_Y - 1];
        let mut locked_free = [0; 5];
        for (slot, k) in locked_free.iter_mut().zip((0..6).filter(|k| *k != kept)) {
            *slot = k;
        }
        Ok(Self {
            gains: *gains,
            free,
            locked_free,
            held_beta: 0.0,
            held_kappa: 0.0,
            factorization: Cell::new(None),
        })
    }

    /// The steering held below the minimum speed (e.g. measured at start).
    pub fn hold(&mut self, beta: f64, kappa: f64) {
        self.held_beta = beta;
        self.held_kappa = kappa;
    }

    /// The gains.
    pub fn gains(&self) -> &TaskKinematicGains {
        &self.gains
    }

    /// The null-space joints (0-based) of the tracking or the locked form,
    /// with their L.
    pub fn null_joints(&self, locked: bool) -> impl Iterator<Item = (usize, f64)> + '_ {
        let first = if locked { N_Y - 1 } else { 0 };
        (first..N_Y).map(|i| (self.gains.null_joints[i], self.gains.null_space[i]))
    }

    /// Solves a z = b, reusing the factorization of the last a if it is the same.
    fn solve6(&self, a: Matrix6<f64>, b: Vector6<f64>) -> Result<Solved, SingularTask> {
        if let Some(f) = self.factorization.get().filter(|f| f.a == a) {
            return f.solve(&b);
        }
        let f = Factorization::new(a).ok_or(SingularTask)?;
        self.factorization.set(Some(f));
        f.solve(&b)
    }

    /// ẋ_des − Ω_x x̃, the right-hand side of (3.79).
    fn task_rhs(&self, input: &TaskKinematicInput<'_>) -> Vector6<f64> {
        let mut rhs = *input.task_velocity_des;
        for i in 0..M {
            rhs[i] -= self.gains.omega_x[i] * input.task_error[i];
        }
        rhs
    }

    /// Tracking: (ν, β, κ) and the three free joints from (3.79), the
    /// null-space joints from (3.80). Falls back to [`Self::solve_locked`]
    /// at the held steering below the minimum speed.
    pub fn solve(
        &mut self,
        input: &TaskKinematicInput<'_>,
    ) -> Result<TaskKinematicReference, SingularTask> {
        let j = input.jacobian;
        let mut out = TaskKinematicReference::default();
        let mut b = self.task_rhs(input);
        for (k, l) in self.null_joints(false) {
            // η̇_k,ref = η̇_k,des − L η̃_k, Eq. (3.80).
            out.joint_rates[k] = input.joint_velocity_des[k] - l * input.joint_error[k];
            for r in 0..M {
                b[r] -= j[(r, 3 + k)] * out.joint_rates[k];
            }
        }
        let solved = self.solve6(tracking_matrix(j, input.heading, &self.free), b)?;
        let z = solved.z;
        out.sigma_min = solved.sigma_min;
        out.damped = solved.damped;
        let speed = z[0].hypot(z[1]);
        if speed < self.gains.min_speed {
            return self.solve_locked(input, self.held_beta, self.held_kappa);
        }
        out.nu = speed;
        out.beta = z[1].atan2(z[0]);
        out.kappa = z[2] / speed;
        for (i, k) in self.free.iter().enumerate() {
            out.joint_rates[*k] = z[3 + i];
        }
        self.held_beta = out.beta;
        self.held_kappa = out.kappa;
        Ok(out)
    }

    /// Locked steering (β̄, κ̄) (§3.3.3): ν and five joints from (3.79), the
    /// last null-space joint alone from (3.80).
    pub fn solve_locked(
        &self,
        input: &TaskKinematicInput<'_>,
        beta: f64,
        kappa: f64,
    ) -> Result<TaskKinematicReference, SingularTask> {
        let j = input.jacobian;
        let mut out = TaskKinematicReference {
            beta,
            kappa,
            holding: true,
            ..TaskKinematicReference::default()
        };
        let mut b = self.task_rhs(input);
        for (k, l) in self.null_joints(true) {
            out.joint_rates[k] = input.joint_velocity_des[k] - l * input.joint_error[k];
            for r in 0..M {
                b[r] -= j[(r, 3 + k)] * out.joint_rates[k];
            }
        }
        let a = locked_matrix(j, input.heading, beta, kappa, &self.locked_free);
        let solved = self.solve6(a, b)?;
        let z = solved.z;
        out.sigma_min = solved.sigma_min;
        out.damped = solved.damped;
        out.nu = z[0];
        for (i, k) in self.locked_free.iter().enumerate() {
            out.joint_rates[*k] = z[1 + i];
        }
        Ok(out)
    }

    /// The rates of a solution of [`Self::solve`] or [`Self::solve_locked`]
    /// along the measured motion: ν̇_ref, η̈_ref and φ̇_ref = (β̇, κ̇) (zero
    /// when the steering is locked or held). `input` must be the one
    /// `reference` was solved from.
    pub fn rates(
        &self,
        input: &TaskKinematicInput<'_>,
        motion: &TaskKinematicMotion<'_>,
        reference: &TaskKinematicReference,
    ) -> Result<TaskKinematicRates, SingularTask> {
        let j = input.jacobian;
        let w = reference.body_twist();
        let (s, c) = input.heading.sin_cos();
        // q̇_ref = (R_z ᵇw, η̇_ref) and d/dt(R_z) ᵇw along the measured θ̇.
        let mut qd_ref = SMatrix::<f64, NQ, 1>::zeros();
        qd_ref[0] = c * w[0] - s * w[1];
        qd_ref[1] = s * w[0] + c * w[1];
        qd_ref[2] = w[2];
        for k in 0..6 {
            qd_ref[3 + k] = reference.joint_rates[k];
        }
        let th = motion.heading_rate;
        let rot_rate = [th * (-s * w[0] - c * w[1]), th * (c * w[0] - s * w[1])];
        // ẍ_des − Ω_x (ẋ − ẋ_des) − J̇_a q̇_ref − J_ξ Ṙ_z ᵇw.
        let mut b = *motion.task_acceleration_des - motion.jacobian_rate * qd_ref;
        for r in 0..M {
            b[r] -= self.gains.omega_x[r] * (motion.task_velocity[r] - input.task_velocity_des[r])
                + j[(r, 0)] * rot_rate[0]
                + j[(r, 1)] * rot_rate[1];
        }
        // η̈_k,ref = η̈_k,des − L (η̇_k − η̇_k,des), the derivative of (3.80).
        let mut out = TaskKinematicRates::default();
        for (k, l) in self.null_joints(reference.holding) {
            out.joint_accelerations[k] = motion.joint_acceleration_des[k]
                - l * (motion.joint_velocity[k] - input.joint_velocity_des[k]);
            for r in 0..M {
                b[r] -= j[(r, 3 + k)] * out.joint_accelerations[k];
            }
        }
        if reference.holding {
            let a = locked_matrix(
                j,
                input.heading,
                reference.beta,
                reference.kappa,
                &self.locked_free,
            );
            let z = self.solve6(a, b)?.z;
            out.nu_dot = z[0];
            for (i, k) in self.locked_free.iter().enumerate() {
                out.joint_accelerations[*k] = z[1 + i];
            }
            return Ok(out);
        }
        let z = self
            .solve6(tracking_matrix(j, input.heading, &self.free), b)?
            .z;
        // ν = |ᵇw_xy|, β = atan2(w_y, w_x), κ = ω / ν differentiated.
        let nu = reference.nu;
        out.nu_dot = (w[0] * z[0] + w[1] * z[1]) / nu;
        out.beta_dot = (w[0] * z[1] - w[1] * z[0]) / (nu * nu);
        out.kappa_dot = (z[2] - reference.kappa * out.nu_dot) / nu;
        for (i, k) in self.free.iter().enumerate() {
            out.joint_accelerations[*k] = z[3 + i];
        }
        Ok(out)
    }
}

/// The matrix of (3.79) on (ᵇw, η̇_free): world (ẋ, ẏ) = R_z(θ) (v_x, v_y).
fn tracking_matrix(j: &SMatrix<f64, M, NQ>, heading: f64, free: &[usize; 3]) -> Matrix6<f64> {
    let (s, c) = heading.sin_cos();
    Matrix6::from_fn(|r, col| match col {
        0 => j[(r, 0)] * c + j[(r, 1)] * s,
        1 => -j[(r, 0)] * s + j[(r, 1)] * c,
        2 => j[(r, 2)],
        _ => j[(r, 3 + free[col - 3])],
    })
}

/// The matrix of (3.79) on (ν, η̇_free) for the locked steering (β̄, κ̄):
/// the platform column is J_ξ R_z(θ) Σ(β̄, κ̄).
fn locked_matrix(
    j: &SMatrix<f64, M, NQ>,
    heading: f64,
    beta: f64,
    kappa: f64,
    free: &[usize; 5],
) -> Matrix6<f64> {
    let (s, c) = heading.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let world = Vector3::new(c * cb - s * sb, s * cb + c * sb, kappa);
    Matrix6::from_fn(|r, col| match col {
        0 => j[(r, 0)] * world[0] + j[(r, 1)] * world[1] + j[(r, 2)] * world[2],
        _ => j[(r, 3 + free[col - 1])],
    })
}

/// Below this smallest singular value of the 6 × 6 system, (3.79) is solved
/// in the damped least-squares sense (Nakamura's singularity-robust
/// inverse): near a singularity of the augmented task an exact solution
/// needs unbounded rates (ν_ref of 1000 m/s was seen on the physics
/// simulator), the damped one trades a small error in (3.79) for bounded
/// ones.
pub const DAMPING_THRESHOLD: f64 = 0.03;
/// The damping λ at σ_min = 0 (it rises as 1 − (σ_min / threshold)²).
pub const MAX_DAMPING: f64 = 0.03;

/// z of A z = b with the singular values of A.
struct Solved {
    z: Vector6<f64>,
    sigma_min: f64,
    damped: bool,
}

/// The SVD of one 6 × 6 system with its damping: the solve and the rates
/// of the same tick share the matrix, so the second one reuses it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Factorization {
    a: Matrix6<f64>,
    u: Matrix6<f64>,
    v_t: Matrix6<f64>,
    sv: Vector6<f64>,
    lambda2: f64,
}

impl Factorization {
    /// `None` for a non-finite or structurally singular a (σ_min ≤ 10⁻⁹ σ_max).
    fn new(a: Matrix6<f64>) -> Option<Self> {
        let scale = a.amax();
        if !(scale.is_finite() && scale > 0.0) {
            return None;
        }
        let svd = a.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let sv = svd.singular_values;
        let (sigma_min, sigma_max) = (sv.min(), sv.max());
        if sigma_min.is_nan() || sigma_min <= 1e-9 * sigma_max {
            return None;
        }
        let lambda2 = if sigma_min < DAMPING_THRESHOLD {
            (1.0 - (sigma_min / DAMPING_THRESHOLD).powi(2)) * MAX_DAMPING * MAX_DAMPING
        } else {
            0.0
        };
        Some(Self {
            a,
            u,
            v_t,
            sv,
            lambda2,
        })
    }

    /// z = V diag(σ / (σ² + λ²)) Uᵀ b: exact, or damped below [`DAMPING_THRESHOLD`].
    fn solve(&self, b: &Vector6<f64>) -> Result<Solved, SingularTask> {
        if !b.iter().all(|x| x.is_finite()) {
            return Err(SingularTask);
        }
        let ub = self.u.transpose() * b;
        let sv = &self.sv;
        let scaled = Vector6::from_fn(|i, _| sv[i] / (sv[i] * sv[i] + self.lambda2) * ub[i]);
        Ok(Solved {
            z: self.v_t.transpose() * scaled,
            sigma_min: sv.min(),
            damped: self.lambda2 > 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use rand::{Rng as _, SeedableRng};

    /// Seeded cases: uniform numbers in [lo, hi).
    struct Rng(rand_chacha::ChaCha8Rng);
    impl Rng {
        fn seeded(seed: u64) -> Self {
            Self(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
        }
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0.random_range(lo..hi)
        }
    }

    struct Case {
        jacobian: SMatrix<f64, M, NQ>,
        heading: f64,
        task_error: Vector6<f64>,
        task_velocity_des: Vector6<f64>,
        joint_error: [f64; 6],
        joint_velocity_des: [f64; 6],
    }

    impl Case {
        /// A random case whose tracking and locked systems are far from
        /// singular (σ_min > 0.1: solved exactly, not damped).
        fn random(r: &mut Rng) -> Self {
            loop {
                let c = Self::any(r);
                let free = [1, 2, 4];
                let locked_free = [0, 1, 2, 3, 4];
                let sigma = |a: Matrix6<f64>| a.singular_values().min();
                if sigma(tracking_matrix(&c.jacobian, c.heading, &free)) > 0.1
                    && sigma(locked_matrix(
                        &c.jacobian,
                        c.heading,
                        0.0,
                        0.0,
                        &locked_free,
                    )) > 0.1
                {
                    return c;
                }
            }
        }

        fn any(r: &mut Rng) -> Self {
            Self {
                jacobian: SMatrix::from_fn(|_, _| r.uniform(-1.0, 1.0)),
                heading: r.uniform(-3.0, 3.0),
                task_error: Vector6::from_fn(|_, _| r.uniform(-0.05, 0.05)),
                task_velocity_des: Vector6::from_fn(|_, _| r.uniform(-0.15, 0.15)),
                joint_error: std::array::from_fn(|_| r.uniform(-0.2, 0.2)),
                joint_velocity_des: std::array::from_fn(|_| r.uniform(-0.1, 0.1)),
            }
        }

        fn input(&self) -> TaskKinematicInput<'_> {
            TaskKinematicInput {
                jacobian: &self.jacobian,
                heading: self.heading,
                task_error: &self.task_error,
                task_velocity_des: &self.task_velocity_des,
                joint_error: &self.joint_error,
                joint_velocity_des: &self.joint_velocity_des,
            }
        }

        /// J S(φ_ref) v_ref, computed from q̇ = (R_z Σ ν, η̇) directly.
        fn task_rate(&self, r: &TaskKinematicReference) -> Vector6<f64> {
            let w = r.body_twist();
            let (s, c) = self.heading.sin_cos();
            let mut qd = SMatrix::<f64, NQ, 1>::zeros();
            qd[0] = c * w[0] - s * w[1];
            qd[1] = s * w[0] + c * w[1];
            qd[2] = w[2];
            for k in 0..6 {
                qd[3 + k] = r.joint_rates[k];
            }
            self.jacobian * qd
        }
    }

    #[test]
    fn tracking_solution_satisfies_3_79_and_3_80() {
        let gains = TaskKinematicGains::default();
        let mut ks = TaskKinematicStability::new(&gains).unwrap();
        let mut rng = Rng::seeded(7);
        let mut solved = 0;
        for _ in 0..50 {
            let case = Case::random(&mut rng);
            let r = ks.solve(&case.input()).unwrap();
            if r.holding {
                continue;
            }
            solved += 1;
            assert!(r.nu > 0.0, "positive ν with the four-quadrant β");
            let rhs = Vector6::from_fn(|i, _| {
                case.task_velocity_des[i] - gains.omega_x[i] * case.task_error[i]
            });
            let lhs = case.task_rate(&r);
            assert!((lhs - rhs).amax() < 1e-10, "(3.79): {lhs} vs {rhs}");
            for k in DEFAULT_NULL_JOINTS {
                let want = case.joint_velocity_des[k] - 0.1 * case.joint_error[k];
                assert!(
                    (r.joint_rates[k] - want).abs() < 1e-15,
                    "(3.80) joint {}",
                    k + 1
                );
            }
        }
        assert!(solved >= 45, "only {solved} of 50 cases moved the platform");
    }

    #[test]
    fn locked_steering_satisfies_3_79_with_joint_6_alone_in_the_null_space() {
        let gains = TaskKinematicGains::default();
        let ks = TaskKinematicStability::new(&gains).unwrap();
        let mut rng = Rng::seeded(11);
        for _ in 0..50 {
            let case = Case::random(&mut rng);
            let (beta, kappa) = (rng.uniform(-1.5, 1.5), rng.uniform(-0.5, 0.5));
            let r = ks.solve_locked(&case.input(), beta, kappa).unwrap();
            assert!(r.holding && r.beta == beta && r.kappa == kappa);
            if r.damped {
                continue; // (3.79) holds only approximately near a singularity
            }
            let rhs = Vector6::from_fn(|i, _| {
                case.task_velocity_des[i] - gains.omega_x[i] * case.task_error[i]
            });
            assert!((case.task_rate(&r) - rhs).amax() < 1e-10);
            let want = case.joint_velocity_des[5] - 0.1 * case.joint_error[5];
            assert!((r.joint_rates[5] - want).abs() < 1e-15);
        }
    }

    #[test]
    fn without_platform_motion_the_steering_is_held_and_the_arm_does_the_task() {
        let gains = TaskKinematicGains::default();
        let mut ks = TaskKinematicStability::new(&gains).unwrap();
        ks.hold(0.3, 0.1);
        let mut rng = Rng::seeded(3);
        let mut case = Case::random(&mut rng);
        // A task rate the free arm joints alone produce: ᵇw = 0.
        let free = [1, 2, 4];
        let eta = Vector3::new(0.1, -0.2, 0.05);
        case.joint_error = [0.0; 6];
        case.joint_velocity_des = [0.0; 6];
        case.task_error = Vector6::zeros();
        case.task_velocity_des = Vector6::from_fn(|i, _| {
            (0..3)
                .map(|k| case.jacobian[(i, 3 + free[k])] * eta[k])
                .sum()
        });
        let r = ks.solve(&case.input()).unwrap();
        assert!(r.holding);
        assert_eq!((r.beta, r.kappa), (0.3, 0.1));
        assert!(r.nu.abs() < 1e-9, "ν {}", r.nu);
        for k in 0..3 {
            assert!((r.joint_rates[free[k]] - eta[k]).abs() < 1e-9);
        }
        assert!((case.task_rate(&r) - case.task_velocity_des).amax() < 1e-10);
    }

    #[test]
    fn a_singular_augmented_task_is_reported() {
        let gains = TaskKinematicGains::default();
        let mut ks = TaskKinematicStability::new(&gains).unwrap();
        let mut rng = Rng::seeded(5);
        let mut case = Case::random(&mut rng);
        // Joint 2 (free) moves the task like the heading: two equal columns.
        for r in 0..M {
            case.jacobian[(r, 4)] = case.jacobian[(r, 2)];
        }
        assert_eq!(ks.solve(&case.input()), Err(SingularTask));
        // Nearly singular: solved damped, with bounded rates.
        for r in 0..M {
            case.jacobian[(r, 4)] += 1e-4 * (r as f64 - 2.5);
        }
        let near = ks.solve(&case.input()).unwrap();
        assert!(near.damped && near.sigma_min < 1e-3, "{near:?}");
        let b = case.task_velocity_des.norm() + 0.7 * case.task_error.norm() + 1.0;
        assert!(near.nu < b / MAX_DAMPING, "ν {} unbounded", near.nu);
        assert!(near.joint_rates.iter().all(|w| w.abs() < b / MAX_DAMPING));
        let mut bad = TaskKinematicGains::default();
        bad.omega_x[2] = 0.0;
        assert_eq!(
            TaskKinematicStability::new(&bad).unwrap_err().key,
            "omega_x"
        );
        let bad = TaskKinematicGains {
            null_joints: [0, 3, 3],
            ..TaskKinematicGains::default()
        };
        assert_eq!(
            TaskKinematicStability::new(&bad).unwrap_err().key,
            "null_space_joints"
        );
    }

    #[test]
    fn rates_are_the_derivative_of_the_solution_along_the_motion() {
        // Everything moves linearly in time: J(t) = J0 + J̇ t, θ(t) = θ0 + θ̇ t,
        // x̃(t) = x̃0 + (ẋ − ẋ_des) t, ẋ_des(t) = ẋ_des,0 + ẍ_des t, and the
        // same for the joints; the rates at t = 0 must match central
        // differences of the solutions at ±h.
        let gains = TaskKinematicGains::default();
        let mut rng = Rng::seeded(21);
        let mut checked = [0, 0];
        for _ in 0..40 {
            let case = Case::random(&mut rng);
            let j_dot = SMatrix::<f64, M, NQ>::from_fn(|_, _| rng.uniform(-0.5, 0.5));
            let heading_rate = rng.uniform(-0.3, 0.3);
            let x_dot = Vector6::from_fn(|_, _| rng.uniform(-0.1, 0.1));
            let x_ddot_des = Vector6::from_fn(|_, _| rng.uniform(-0.1, 0.1));
            let eta_dot: [f64; 6] = std::array::from_fn(|_| rng.uniform(-0.2, 0.2));
            let eta_ddot_des: [f64; 6] = std::array::from_fn(|_| rng.uniform(-0.1, 0.1));
            let lock = (rng.uniform(-1.0, 1.0), rng.uniform(-0.3, 0.3));
            let at = |t: f64| Case {
                jacobian: case.jacobian + j_dot * t,
                heading: case.heading + heading_rate * t,
                task_error: case.task_error + (x_dot - case.task_velocity_des) * t,
                task_velocity_des: case.task_velocity_des + x_ddot_des * t,
                joint_error: std::array::from_fn(|k| {
                    case.joint_error[k] + (eta_dot[k] - case.joint_velocity_des[k]) * t
                }),
                joint_velocity_des: std::array::from_fn(|k| {
                    case.joint_velocity_des[k] + eta_ddot_des[k] * t
                }),
            };
            let motion = TaskKinematicMotion {
                jacobian_rate: &j_dot,
                heading_rate,
                task_velocity: &x_dot,
                task_acceleration_des: &x_ddot_des,
                joint_velocity: &eta_dot,
                joint_acceleration_des: &eta_ddot_des,
            };
            for locked in [false, true] {
                let ks = TaskKinematicStability::new(&gains).unwrap();
                let solve = |c: &Case| {
                    if locked {
                        ks.solve_locked(&c.input(), lock.0, lock.1)
                    } else {
                        ks.clone().solve(&c.input())
                    }
                };
                let r0 = solve(&case).unwrap();
                if r0.holding != locked || r0.nu.abs() < 0.02 || r0.damped || r0.sigma_min < 0.05 {
                    continue; // near the steering singularity: no clean difference
                }
                let rates = ks.rates(&case.input(), &motion, &r0).unwrap();
                let h = 1e-6;
                let (rp, rm) = (solve(&at(h)).unwrap(), solve(&at(-h)).unwrap());
                let d = |a: f64, b: f64| (a - b) / (2.0 * h);
                let close = |got: f64, want: f64, what: &str| {
                    assert!(
                        (got - want).abs() < 1e-5 * (1.0 + want.abs()),
                        "{what} (locked {locked}): {got} vs {want}"
                    );
                };
                close(rates.nu_dot, d(rp.nu, rm.nu), "ν̇");
                close(rates.beta_dot, d(rp.beta, rm.beta), "β̇");
                close(rates.kappa_dot, d(rp.kappa, rm.kappa), "κ̇");
                for k in 0..6 {
                    close(
                        rates.joint_accelerations[k],
                        d(rp.joint_rates[k], rm.joint_rates[k]),
                        "η̈",
                    );
                }
                checked[locked as usize] += 1;
            }
        }
        assert!(checked[0] >= 30 && checked[1] >= 30, "{checked:?}");
    }
}
