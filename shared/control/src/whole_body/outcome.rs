//! What one whole-body step did: controlled, or fell back because its
//! input was bad or the QP failed. The caller counts the faults
//! ([`WholeBodyFaultCounters`]).

use crate::mpc::QpStatus;

/// Why a step did not run the controller of §3.2.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WholeBodyFault {
    /// q, v, a wheel speed or the steering configuration is NaN or infinite:
    /// no model term can be evaluated.
    NonFiniteState,
    /// The desired pose, velocity, acceleration or posture is not finite.
    NonFiniteDesired,
    /// J M⁻¹ Jᵀ is singular (kinematic singularity of the whole body).
    SingularTask,
    /// The end effector's pitch is ±90°: the yaw-pitch-roll coordinates of
    /// the task are singular.
    EulerSingularity,
    /// The double diagonalisation (3.16) failed (Λ not positive definite).
    Damping,
    /// The Goldfarb–Idnani solver did not return an optimum.
    Qp(QpStatus),
}

/// The outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WholeBodyOutcome {
    /// τ* of the QP (3.24)–(3.30) plus gravity (3.20).
    Controlled,
    /// The QP failed: the closed form g + Jᵀ F_imp + N τ_N,des clipped to
    /// the limits (3.27).
    Clipped(WholeBodyFault),
    /// Bad desired sample or singular task: gravity compensation only,
    /// clipped to the limits.
    Hold(WholeBodyFault),
    /// Bad measurement: zero torque and zero platform force.
    ZeroTorque(WholeBodyFault),
}

impl WholeBodyOutcome {
    /// The fault, if the step was not [`WholeBodyOutcome::Controlled`].
    pub fn fault(&self) -> Option<WholeBodyFault> {
        match *self {
            WholeBodyOutcome::Controlled => None,
            WholeBodyOutcome::Clipped(f)
            | WholeBodyOutcome::Hold(f)
            | WholeBodyOutcome::ZeroTorque(f) => Some(f),
        }
    }
}

/// Named fault counters of a whole-body loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WholeBodyFaultCounters {
    pub non_finite_state: u64,
    pub non_finite_desired: u64,
    pub singular_task: u64,
    pub euler_singularity: u64,
    pub damping: u64,
    pub qp_failed: u64,
    /// Steps in which a torque or wheel-force limit (3.27) was active (not
    /// a fault).
    pub limited_steps: u64,
}

impl WholeBodyFaultCounters {
    /// Counts the fault of `outcome` and whether a limit was active.
    pub fn record(&mut self, outcome: &WholeBodyOutcome, limit_active: bool) {
        self.limited_steps += u64::from(limit_active);
        match outcome.fault() {
            None => {}
            Some(WholeBodyFault::NonFiniteState) => self.non_finite_state += 1,
            Some(WholeBodyFault::NonFiniteDesired) => self.non_finite_desired += 1,
            Some(WholeBodyFault::SingularTask) => self.singular_task += 1,
            Some(WholeBodyFault::EulerSingularity) => self.euler_singularity += 1,
            Some(WholeBodyFault::Damping) => self.damping += 1,
            Some(WholeBodyFault::Qp(_)) => self.qp_failed += 1,
        }
    }

    /// All faults (active limits are not faults).
    pub fn faults(&self) -> u64 {
        self.non_finite_state
            + self.non_finite_desired
            + self.singular_task
            + self.euler_singularity
            + self.damping
            + self.qp_failed
    }
}
