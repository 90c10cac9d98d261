//! Samples between the whole-body / steering layer and the platform loops (`etna/rtc/*`).

use crate::sample::{RangeCheck, SampleError};
use crate::{arm_control_mode, sample, MAX_ARM_JOINTS, N_WHEELS};
use iceoryx2::prelude::ZeroCopySend;

/// Meaning of [`PlatformWrench::kind`].
pub mod wrench_kind {
    /// Body wrench (F_x, F_y, M_z) in the body frame, Eq. (2.18).
    pub const BODY: u32 = 0;
    /// Reduced wrench in the constraint-consistent coordinate ν, Eq. (2.33).
    pub const REDUCED: u32 = 1;
}

/// Why the arm loop refused a mode request ([`ArmStatus::refusal`]).
pub mod arm_refusal {
    /// Nothing refused.
    pub const NONE: u32 = 0;
    /// The mode's reference (`etna/obc/arm_reference`) is missing or stale.
    pub const STALE_REFERENCE: u32 = 1;
    /// The reference is there but invalid (NaN, beyond the joint limits).
    pub const INVALID_REFERENCE: u32 = 2;
    /// The arm or platform state the mode needs is stale.
    pub const STALE_STATE: u32 = 3;
    /// The mode is not configured in this scenario.
    pub const UNAVAILABLE: u32 = 4;
}

/// What the arm controller did this cycle ([`ArmStatus::outcome`]).
pub mod arm_outcome {
    /// The active mode's law ran.
    pub const CONTROLLING: u32 = 0;
    /// The reference was bad this cycle: hold with gravity compensation (a counted fault).
    pub const HOLD_FAULT: u32 = 1;
    /// A non-finite measurement: zero torque.
    pub const ZERO_TORQUE: u32 = 2;
    /// Stale arm state: brakes.
    pub const BRAKES: u32 = 3;
}

sample! {
    /// Status of the arm controller (RTC, 1 kHz): the mode, the answer to the
    /// last mode request, the tracking errors and storage functions of the
    /// GTC (3.98, 3.105), and the momentum observer's τ̂_ext.
    pub struct ArmStatus = "etna.ArmStatus", size 368 {
        /// Active mode ([`arm_control_mode`]).
        mode: u32 => "",
        /// Mode of the newest request.
        requested_mode: u32 => "",
        /// `request_id` of the newest request answered (0: none yet).
        request_id: u32 => "",
        /// Requests refused so far.
        refused_switches: u32 => "",
        /// Why the newest request was refused ([`arm_refusal`]); NONE if applied.
        refusal: u32 => "",
        /// Reference samples refused so far (hold with gravity compensation).
        reference_faults: u32 => "",
        /// [`arm_outcome`] of this cycle.
        outcome: u32 => "",
        /// Joints whose torque was clipped this cycle.
        saturated_joints: u32 => "",
        /// Weight of the new mode's torque during a bumpless switch (1 outside one).
        blend: f64 => "",
        /// V_GTC, Eq. (3.98) (0 outside GTC).
        v_gtc: f64 => "J",
        /// V*_GTC, Eq. (3.105), with a diagonal H_m (0 otherwise).
        v_gtc_star: f64 => "J",
        /// ‖η̃‖₂.
        position_error_norm: f64 => "rad",
        /// ‖η̃̇‖₂.
        velocity_error_norm: f64 => "rad/s",
        /// η_des used this cycle (the hold pose in hold mode).
        q_des: [f64; MAX_ARM_JOINTS] => "rad",
        /// η̃ = η − η_des.
        position_error: [f64; MAX_ARM_JOINTS] => "rad",
        /// Momentum observer's estimate of the external joint torques (gain 25 1/s,
        /// Exp. 3.11); zero unless the scenario configures `[arm.gtc]`.
        tau_ext_estimate: [f64; MAX_ARM_JOINTS] => "N m",
        /// Commanded joint torques.
        tau_cmd: [f64; MAX_ARM_JOINTS] => "N m",
    }
}

impl RangeCheck for ArmStatus {
    fn check_ranges(&self) -> Result<(), SampleError> {
        let bad = |field: &'static str, reason: String| {
            Err(SampleError {
                type_name: "etna.ArmStatus",
                field,
                reason,
            })
        };
        if self.mode > arm_control_mode::MAX || self.requested_mode > arm_control_mode::MAX {
            return bad(
                "mode",
                format!("mode {} / requested {} > 2", self.mode, self.requested_mode),
            );
        }
        if self.refusal > arm_refusal::UNAVAILABLE || self.outcome > arm_outcome::BRAKES {
            return bad(
                "refusal",
                format!(
                    "refusal {} / outcome {} out of range",
                    self.refusal, self.outcome
                ),
            );
        }
        if !(0.0..=1.0).contains(&self.blend) {
            return bad("blend", format!("{} is outside [0, 1]", self.blend));
        }
        Ok(())
    }
}

/// Dimension of v = (ν, η̇) of the whole-body controller (platform + 6 joints).
pub const WHOLE_BODY_NV: usize = 7;

/// What the whole-body controller did this cycle ([`WholeBodyStatus::outcome`]).
pub mod whole_body_outcome {
    /// Not running (another arm mode, no blend from or to it).
    pub const INACTIVE: u32 = 0;
    /// The QP (3.24)–(3.30) was solved.
    pub const CONTROLLED: u32 = 1;
    /// The QP failed: its unconstrained optimum, clipped to the limits.
    pub const CLIPPED: u32 = 2;
    /// No task this cycle (non-finite desired pose, Euler or task
    /// singularity): gravity compensation only, a counted fault.
    pub const HOLD_FAULT: u32 = 3;
    /// A non-finite measurement: zero torque.
    pub const ZERO_TORQUE: u32 = 4;
}

sample! {
    /// Status of the whole-body Cartesian impedance controller (§3.2) in
    /// the RTC arm loop, 1 kHz: the end-effector pose and its setpoint,
    /// the torques of Fig. 3.3 and 3.5 over v = (ν, η̇) (the platform
    /// force along ν first, then arm joints 1–6), and the error norms
    /// √J_R, √J_N of (3.29)–(3.30).
    pub struct WholeBodyStatus = "etna.WholeBodyStatus", size 568 {
        /// [`whole_body_outcome`] of this cycle.
        outcome: u32 => "",
        /// Bit i set: entry i of v = (ν, η̇) is at its limit (3.27).
        limit_active: u32 => "",
        /// End-effector pose x = (p, ψ, θ, ϕ) in the world frame (yaw, pitch, roll).
        ee_pose: [f64; 6] => "m, rad",
        /// Its setpoint x_des.
        ee_pose_des: [f64; 6] => "m, rad",
        /// x̃ = x − x_des (angles wrapped).
        pose_error: [f64; 6] => "m, rad",
        /// F_imp, Eq. (3.15).
        impedance_wrench: [f64; 6] => "N, N m",
        /// Platform pose (x, y, θ) the controller used.
        platform_pose: [f64; 3] => "m, m, rad",
        /// Platform velocity ν along the static steering direction.
        nu: f64 => "m/s",
        /// Jᵀ F_imp: the torque of a classical impedance controller (Fig. 3.5 b).
        impedance_torque: [f64; WHOLE_BODY_NV] => "N, N m",
        /// τ_R = (I − N) τ, Eq. (3.25).
        range_torque: [f64; WHOLE_BODY_NV] => "N, N m",
        /// τ_N = N τ, Eq. (3.26).
        null_space_torque: [f64; WHOLE_BODY_NV] => "N, N m",
        /// N τ_N,des, the projected null-space reference of (3.30).
        null_space_reference: [f64; WHOLE_BODY_NV] => "N, N m",
        /// g + τ: the platform force τ_ν and the arm torques commanded (3.20).
        command: [f64; WHOLE_BODY_NV] => "N, N m",
        /// √J_R, Eq. (3.29).
        sqrt_range_cost: f64 => "",
        /// √J_N, Eq. (3.30).
        sqrt_null_space_cost: f64 => "",
    }
}

impl RangeCheck for WholeBodyStatus {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.outcome > whole_body_outcome::ZERO_TORQUE {
            return Err(SampleError {
                type_name: "etna.WholeBodyStatus",
                field: "outcome",
                reason: format!("{} > {}", self.outcome, whole_body_outcome::ZERO_TORQUE),
            });
        }
        if self.limit_active >> WHOLE_BODY_NV != 0 {
            return Err(SampleError {
                type_name: "etna.WholeBodyStatus",
                field: "limit_active",
                reason: format!("bits beyond {WHOLE_BODY_NV} set: {:#x}", self.limit_active),
            });
        }
        Ok(())
    }
}

/// What the whole-body tracking controller did this cycle
/// ([`WholeBodyTrackingStatus::outcome`]).
pub mod tracking_outcome {
    /// Not running (another arm mode, no blend from or to it).
    pub const INACTIVE: u32 = 0;
    /// (3.74) with the steering from (3.79).
    pub const TRACKING: u32 = 1;
    /// (3.74) with the steering held while the platform reference stands still.
    pub const STEERING_HELD: u32 = 2;
    /// End of trajectory: steering locked, regulation (§3.3.3).
    pub const REGULATING: u32 = 3;
    /// No task this cycle (bad desired sample, singularity): gravity
    /// compensation only, a counted fault.
    pub const HOLD_FAULT: u32 = 4;
    /// A non-finite measurement: zero torque.
    pub const ZERO_TORQUE: u32 = 5;
}

/// Bits of [`WholeBodyTrackingStatus::steering_flags`].
pub mod tracking_steering {
    /// The steering sent equals the controller's and the wheels are there (Remark 1).
    pub const CONSISTENT: u32 = 1;
    /// The steering step was cut by the rate limit (Table 2.2).
    pub const RATE_LIMITED: u32 = 2;
    /// ν_ref was cut to the inconsistent-steering limit.
    pub const SPEED_LIMITED: u32 = 4;
    /// The platform runs on its velocity interface (3.52)–(3.58).
    pub const VELOCITY_INTERFACE: u32 = 8;
}

sample! {
    /// Status of the whole-body tracking controller (§3.3) in the RTC arm
    /// loop, 1 kHz: the end-effector pose, its desired value and error, the
    /// storage function V_{x,y} (3.76) in its three parts, the controller's
    /// steering reference and what was sent, and the command over
    /// v = (ν, η̇).
    pub struct WholeBodyTrackingStatus = "etna.WholeBodyTrackingStatus", size 384 {
        /// [`tracking_outcome`] of this cycle.
        outcome: u32 => "",
        /// [`tracking_steering`] bits.
        steering_flags: u32 => "",
        /// Time along the trajectory (since the switch), s.
        trajectory_time: f64 => "s",
        /// End-effector pose x = (p, ψ, θ, ϕ) in the world frame.
        ee_pose: [f64; 6] => "m, rad",
        /// x_des.
        ee_pose_des: [f64; 6] => "m, rad",
        /// x̃ = x − x_des (angles wrapped).
        pose_error: [f64; 6] => "m, rad",
        /// V_{x,y}: kinetic ½ sᵀMs, task ½ x̃ᵀK_x x̃, null space ½ q̃_yᵀGq̃_y.
        storage: [f64; 3] => "J",
        /// Platform pose (x, y, θ) the controller used.
        platform_pose: [f64; 3] => "m, m, rad",
        /// The controller's (β_ref, κ_ref, ν_ref) from (3.79).
        steering_reference: [f64; 3] => "rad, 1/m, m/s",
        /// (β, κ, ν) sent to the steering loop (rate and speed limited).
        steering_sent: [f64; 3] => "rad, 1/m, m/s",
        /// Measured ν projected on Σ(φ_ref).
        nu: f64 => "m/s",
        /// The command: platform force τ_ν and arm torques (3.74).
        command: [f64; WHOLE_BODY_NV] => "N, N m",
        /// q̃_y of the null-space joints in use (0 where dropped).
        null_space_error: [f64; 3] => "rad",
    }
}

impl RangeCheck for WholeBodyTrackingStatus {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.outcome > tracking_outcome::ZERO_TORQUE {
            return Err(SampleError {
                type_name: "etna.WholeBodyTrackingStatus",
                field: "outcome",
                reason: format!("{} > {}", self.outcome, tracking_outcome::ZERO_TORQUE),
            });
        }
        if self.steering_flags >> 4 != 0 {
            return Err(SampleError {
                type_name: "etna.WholeBodyTrackingStatus",
                field: "steering_flags",
                reason: format!("unknown bits set: {:#x}", self.steering_flags),
            });
        }
        Ok(())
    }
}

sample! {
    /// Commanded platform wrench for the torque interface (§3.1).
    pub struct PlatformWrench = "etna.PlatformWrench", size 72 {
        /// 0 body wrench, 1 reduced wrench.
        kind: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
        /// (F_x, F_y, M_z), or (τ_ν, 0, 0) for the reduced form.
        wrench: [f64; 3] => "N, N, N m",
    }
}

/// Meaning of [`SteeringRef::drive`]: who turns the wheels.
pub mod steering_drive {
    /// The reference steers only; the wheels follow the platform wrench
    /// (torque interface) or the OBC's velocity command.
    pub const STEERING_ONLY: u32 = 0;
    /// The wheel interface drives ν along (β, κ) on its velocity interface,
    /// Eq. (2.14) (the velocity-interface variant of §3.3, (3.52)–(3.58));
    /// this wins over `etna/obc/velocity_cmd`.
    pub const VELOCITY: u32 = 1;
}

sample! {
    /// Steering reference in the (β, κ) parameterisation, Eq. (2.14).
    pub struct SteeringRef = "etna.SteeringRef", size 88 {
        /// Lateral driving angle β.
        beta: f64 => "rad",
        /// Path curvature κ.
        kappa: f64 => "1/m",
        /// β̇.
        beta_rate: f64 => "rad/s",
        /// κ̇.
        kappa_rate: f64 => "1/(m s)",
        /// Tangential velocity ν (sign gives the travel direction).
        nu: f64 => "m/s",
        /// [`steering_drive`]: 0 steering only, 1 the wheels drive ν on the velocity interface.
        drive: u32 => "",
        /// Reserved, zero.
        reserved: u32 => "",
    }
}

sample! {
    /// Steering loop status: setpoints chosen and whether the measured steering follows them (Remark 1).
    pub struct SteeringStatus = "etna.SteeringStatus", size 136 {
        /// Steering setpoint per wheel after flip selection.
        setpoint: [f64; N_WHEELS] => "rad",
        /// +1, or −1 where the wheel is flipped by π and must roll backwards.
        direction: [f64; N_WHEELS] => "",
        /// Largest |φ_measured − φ_setpoint|.
        max_error: f64 => "rad",
        /// 1 if every wheel is within the consistency tolerance.
        consistent: u32 => "",
        /// 1 while the setpoint is held (body velocity below the singularity threshold).
        holding: u32 => "",
        /// Tick of the command the setpoints follow (its header's tick); 0
        /// without a fresh command.
        command_tick: u64 => "",
        /// First tick of this loop's current run of fresh commands that are
        /// not safe-state holds: since when it has followed the controller's
        /// live commands (on one host from a tick after the first was
        /// computed; on two, when the link delivered it). 0 outside a run.
        live_since_tick: u64 => "",
    }
}

impl RangeCheck for PlatformWrench {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.kind > wrench_kind::REDUCED {
            return Err(SampleError {
                type_name: "etna.PlatformWrench",
                field: "kind",
                reason: format!("unknown wrench kind {}", self.kind),
            });
        }
        Ok(())
    }
}
impl RangeCheck for SteeringRef {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.drive > steering_drive::VELOCITY || self.reserved != 0 {
            return Err(SampleError {
                type_name: "etna.SteeringRef",
                field: "drive",
                reason: format!(
                    "unknown drive {} (0 steering only, 1 velocity) / reserved {} (0)",
                    self.drive, self.reserved
                ),
            });
        }
        Ok(())
    }
}
impl RangeCheck for SteeringStatus {
    fn check_ranges(&self) -> Result<(), SampleError> {
        if self.live_since_tick > self.header.tick {
            return Err(SampleError {
                type_name: "etna.SteeringStatus",
                field: "live_since_tick",
                reason: format!(
                    "live commands followed since tick {}, after the status' own tick {}",
                    self.live_since_tick, self.header.tick
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{flags, Sample};

    #[test]
    fn a_steering_reference_with_an_unknown_drive_is_refused_naming_the_field() {
        let mut r = SteeringRef::zeroed();
        r.header.flags = flags::VALID;
        assert!(r.validate().is_ok());
        r.drive = steering_drive::VELOCITY;
        assert!(r.validate().is_ok());
        r.drive = 2;
        let e = r.validate().unwrap_err();
        assert_eq!(e.field, "drive");
        r.drive = 0;
        r.reserved = 1;
        assert!(r.validate().is_err());
    }

    #[test]
    fn a_steering_status_following_commands_since_after_its_own_tick_is_refused() {
        let mut s = SteeringStatus::zeroed();
        s.header.flags = flags::VALID;
        s.header.tick = 321;
        assert!(s.validate().is_ok(), "no command");
        (s.command_tick, s.live_since_tick) = (320, 301);
        assert!(s.validate().is_ok());
        s.live_since_tick = 322;
        let e = s.validate().unwrap_err();
        assert_eq!(e.field, "live_since_tick");
    }
}
