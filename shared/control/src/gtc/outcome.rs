//! What one GTC step did: tracked, or held because its input was bad. The
//! caller counts the faults ([`GtcFaultCounters`]).

/// Why a step did not track the desired sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GtcFault {
    /// η_des, η̇_des or η̈_des of this joint is NaN or infinite.
    NonFiniteDesired { joint: usize },
    /// η_des of this joint is outside the model's position limits.
    DesiredBeyondPositionLimit { joint: usize },
    /// |η̇_des| of this joint exceeds the model's velocity limit.
    DesiredBeyondVelocityLimit { joint: usize },
    /// β(t) of H_m = (α + β(t)) M_m (3.114) is negative or not finite.
    InvalidBeta,
    /// The task-space variant's Jacobian is (nearly) singular.
    SingularJacobian,
    /// The measured η or η̇ of this joint is not finite: no model term can
    /// be evaluated, the step commands zero torque.
    NonFiniteState { joint: usize },
}

/// The outcome of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GtcOutcome {
    /// τ of the configured law, Eq. (3.95) (or 3.86 / 3.89).
    Tracking,
    /// Bad desired sample: hold with gravity compensation, i.e. the law
    /// with η_des = η, η̇_des = η̈_des = 0 and K_m = 0, which gives
    /// τ = g_m(η) − (M_m Ω_m + H_m) η̇ (the effective D-gain of Table 3.2
    /// brakes the arm, gravity is compensated).
    Hold(GtcFault),
    /// Bad measurement: zero torque.
    ZeroTorque(GtcFault),
}

impl GtcOutcome {
    /// The fault, if the step did not track.
    pub fn fault(&self) -> Option<GtcFault> {
        match *self {
            GtcOutcome::Tracking => None,
            GtcOutcome::Hold(f) | GtcOutcome::ZeroTorque(f) => Some(f),
        }
    }
}

/// Named fault counters of a GTC loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct GtcFaultCounters {
    pub non_finite_desired: u64,
    pub desired_beyond_position_limit: u64,
    pub desired_beyond_velocity_limit: u64,
    pub invalid_beta: u64,
    pub singular_jacobian: u64,
    pub non_finite_state: u64,
    /// Steps whose torque was clipped to the torque limits on some joint.
    pub saturated_steps: u64,
}

impl GtcFaultCounters {
    /// Counts the fault of `outcome` (nothing for [`GtcOutcome::Tracking`]).
    pub fn record(&mut self, outcome: &GtcOutcome) {
        match outcome.fault() {
            None => {}
            Some(GtcFault::NonFiniteDesired { .. }) => self.non_finite_desired += 1,
            Some(GtcFault::DesiredBeyondPositionLimit { .. }) => {
                self.desired_beyond_position_limit += 1
            }
            Some(GtcFault::DesiredBeyondVelocityLimit { .. }) => {
                self.desired_beyond_velocity_limit += 1
            }
            Some(GtcFault::InvalidBeta) => self.invalid_beta += 1,
            Some(GtcFault::SingularJacobian) => self.singular_jacobian += 1,
            Some(GtcFault::NonFiniteState { .. }) => self.non_finite_state += 1,
        }
    }

    /// All faults (saturation is not one).
    pub fn faults(&self) -> u64 {
        self.non_finite_desired
            + self.desired_beyond_position_limit
            + self.desired_beyond_velocity_limit
            + self.invalid_beta
            + self.singular_jacobian
            + self.non_finite_state
    }
}
