//! The task-space kinematic stability condition of the whole-body tracking
//! controller, Eq. (3.79)–(3.80), with the task augmented by arm joints
//! 4–6 (Exp. 3.7), and its locked-steering form at the end of the
//! trajectory (§3.3.3, first variant: joint 6 alone stays in the null space).
//!
//! With q = (x, y, θ, η) and q̇ = S(q, φ) v, v = (ν, η̇), the platform part of
//! q̇ is R_z(θ) Σ(β, κ) ν = R_z(θ) ᵇw with the body twist ᵇw = (v_x, v_y, ω).
//! While tracking, (3.80) fixes η̇_4..6, and (3.79) is linear in the six
//! unknowns (ᵇw, η̇_1..3):
//!
//! ```text
//! [J_xy R_z(θ) | J_θ | J_η1..3] (ᵇw, η̇_1..3) = ẋ_des − Ω_x x̃ − J_η4..6 η̇_4..6,ref
//! ```
//!
//! and (ν, β, κ) follow from ᵇw as in (3.83)–(3.85): ν = |ᵇw_xy|,
//! β = atan2(w_y, w_x), κ = ω/ν. With the steering locked at (β̄, κ̄) the
//! unknowns are (ν, η̇_1..5) and (3.80) fixes η̇_6 only. Below a minimum
//! |ᵇw_xy| the steering direction is undefined: the solver then keeps the
//! last (β, κ) and solves the locked form, which satisfies (3.79) exactly
//! with the arm taking up what the platform cannot.

use crate::parameter::InvalidParameter;
use nalgebra::{Matrix6, SMatrix, Vector3, Vector6};

/// Configuration coordinates q = (x, y, θ, η_1..6).
pub const NQ: usize = 9;
/// Task dimension m (position and yaw-pitch-roll of the end effector).
pub const M: usize = 6;
/// Null-space coordinates q_y while tracking: arm joints 4, 5, 6.
pub const N_Y: usize = 3;

/// Gains of (3.79)–(3.80) and the steering hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskKinematicGains {
    /// Ω_x, 1/s (Table 3.1, Exp. 3.7: (0.7, 0.5, 0.5, 0.1, 0.1, 0.1)).
    pub omega_x: [f64; M],
    /// L of (3.80), 1/s (Table 3.1: 0.1).
    pub null_space: [f64; N_Y],
    /// Below this |ᵇw_xy| the steering is held, m/s.
    pub min_speed: f64,
}

impl Default for TaskKinematicGains {
    fn default() -> Self {
        Self {
            omega_x: [0.7, 0.5, 0.5, 0.1, 0.1, 0.1],
            null_space: [0.1; N_Y],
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
}

impl TaskKinematicReference {
    /// ᵇw = Σ(β, κ) ν, the platform body twist.
    pub fn body_twist(&self) -> [f64; 3] {
        let (s, c) = self.beta.sin_cos();
        [c * self.nu, s * self.nu, self.kappa * self.nu]
    }
}

/// The system matrix was singular (task singularity of the augmented task).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SingularTask;

/// Solver of (3.79)–(3.80), keeping the last steering for the hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskKinematicStability {
    gains: TaskKinematicGains,
    held_beta: f64,
    held_kappa: f64,
}

impl TaskKinematicStability {
    /// From gains (validated here).
    pub fn new(gains: &TaskKinematicGains) -> Result<Self, InvalidParameter> {
        gains.validate()?;
        Ok(Self {
            gains: *gains,
            held_beta: 0.0,
            held_kappa: 0.0,
        })
    }

    /// The steering held below the minimum speed (e.g. measured at start).
    pub fn hold(&mut self, beta: f64, kappa: f64) {
        self.held_beta = beta;
        self.held_kappa = kappa;
    }

    /// ẋ_des − Ω_x x̃, the right-hand side of (3.79).
    fn task_rhs(&self, input: &TaskKinematicInput<'_>) -> Vector6<f64> {
        let mut rhs = *input.task_velocity_des;
        for i in 0..M {
            rhs[i] -= self.gains.omega_x[i] * input.task_error[i];
        }
        rhs
    }

    /// η̇_j,ref = η̇_j,des − L η̃_j, Eq. (3.80), for arm joint index `j` ≥ 3.
    fn null_rate(&self, input: &TaskKinematicInput<'_>, j: usize) -> f64 {
        input.joint_velocity_des[j] - self.gains.null_space[j - 3] * input.joint_error[j]
    }

    /// Tracking: (ν, β, κ, η̇_1..3) free, η̇_4..6 from (3.80). Falls back to
    /// [`Self::solve_locked`] at the held steering below the minimum speed.
    pub fn solve(
        &mut self,
        input: &TaskKinematicInput<'_>,
    ) -> Result<TaskKinematicReference, SingularTask> {
        let j = input.jacobian;
        let mut out = TaskKinematicReference::default();
        let mut b = self.task_rhs(input);
        for k in 3..6 {
            out.joint_rates[k] = self.null_rate(input, k);
            for r in 0..M {
                b[r] -= j[(r, 3 + k)] * out.joint_rates[k];
            }
        }
        let (s, c) = input.heading.sin_cos();
        let mut a = Matrix6::<f64>::zeros();
        for r in 0..M {
            // World (ẋ, ẏ) = R_z(θ) (v_x, v_y).
            a[(r, 0)] = j[(r, 0)] * c + j[(r, 1)] * s;
            a[(r, 1)] = -j[(r, 0)] * s + j[(r, 1)] * c;
            a[(r, 2)] = j[(r, 2)];
            for k in 0..3 {
                a[(r, 3 + k)] = j[(r, 3 + k)];
            }
        }
        let z = solve6(a, b)?;
        let speed = z[0].hypot(z[1]);
        if speed < self.gains.min_speed {
            return self.solve_locked(input, self.held_beta, self.held_kappa);
        }
        out.nu = speed;
        out.beta = z[1].atan2(z[0]);
        out.kappa = z[2] / speed;
        out.joint_rates[..3].copy_from_slice(&[z[3], z[4], z[5]]);
        self.held_beta = out.beta;
        self.held_kappa = out.kappa;
        Ok(out)
    }

    /// Locked steering (β̄, κ̄) (§3.3.3): (ν, η̇_1..5) free, η̇_6 from (3.80).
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
        out.joint_rates[5] = self.null_rate(input, 5);
        let mut b = self.task_rhs(input);
        for r in 0..M {
            b[r] -= j[(r, 8)] * out.joint_rates[5];
        }
        // The platform column: J_q,plf R_z(θ) Σ(β̄, κ̄).
        let (s, c) = input.heading.sin_cos();
        let (sb, cb) = beta.sin_cos();
        let world = Vector3::new(c * cb - s * sb, s * cb + c * sb, kappa);
        let mut a = Matrix6::<f64>::zeros();
        for r in 0..M {
            a[(r, 0)] = j[(r, 0)] * world[0] + j[(r, 1)] * world[1] + j[(r, 2)] * world[2];
            for k in 0..5 {
                a[(r, 1 + k)] = j[(r, 3 + k)];
            }
        }
        let z = solve6(a, b)?;
        out.nu = z[0];
        out.joint_rates[..5].copy_from_slice(&[z[1], z[2], z[3], z[4], z[5]]);
        Ok(out)
    }
}

/// Solves a z = b by LU with partial pivoting; a pivot below 10⁻¹⁰ of the
/// largest entry counts as singular.
fn solve6(a: Matrix6<f64>, b: Vector6<f64>) -> Result<Vector6<f64>, SingularTask> {
    let scale = a.amax();
    if !(scale.is_finite() && scale > 0.0 && b.iter().all(|x| x.is_finite())) {
        return Err(SingularTask);
    }
    let lu = a.lu();
    let u = lu.u();
    if (0..M).any(|i| u[(i, i)].abs() < 1e-10 * scale) {
        return Err(SingularTask);
    }
    lu.solve(&b).ok_or(SingularTask)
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
        fn random(r: &mut Rng) -> Self {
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
            for k in 3..6 {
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
        // A task rate the arm joints 1–3 alone produce: ᵇw = 0.
        let eta = Vector3::new(0.1, -0.2, 0.05);
        case.joint_error = [0.0; 6];
        case.joint_velocity_des = [0.0; 6];
        case.task_error = Vector6::zeros();
        case.task_velocity_des =
            Vector6::from_fn(|i, _| (0..3).map(|k| case.jacobian[(i, 3 + k)] * eta[k]).sum());
        let r = ks.solve(&case.input()).unwrap();
        assert!(r.holding);
        assert_eq!((r.beta, r.kappa), (0.3, 0.1));
        assert!(r.nu.abs() < 1e-9, "ν {}", r.nu);
        for k in 0..3 {
            assert!((r.joint_rates[k] - eta[k]).abs() < 1e-9);
        }
        assert!((case.task_rate(&r) - case.task_velocity_des).amax() < 1e-10);
    }

    #[test]
    fn a_singular_augmented_task_is_reported() {
        let gains = TaskKinematicGains::default();
        let mut ks = TaskKinematicStability::new(&gains).unwrap();
        let mut rng = Rng::seeded(5);
        let mut case = Case::random(&mut rng);
        // Joint 1 moves the task like the heading: two equal columns.
        for r in 0..M {
            case.jacobian[(r, 3)] = case.jacobian[(r, 2)];
        }
        assert_eq!(ks.solve(&case.input()), Err(SingularTask));
        let mut bad = TaskKinematicGains::default();
        bad.omega_x[2] = 0.0;
        assert_eq!(
            TaskKinematicStability::new(&bad).unwrap_err().key,
            "omega_x"
        );
    }
}
