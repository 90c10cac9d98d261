//! The arm controllers of the RTC arm loop and the switching between them:
//! joint hold (PD + gravity compensation), the GTC (3.95) tracking the OBC's
//! `etna/obc/arm_reference`, the whole-body impedance of §3.2 (arm and
//! platform, [`crate::whole_body_mode`]), the whole-body tracking of §3.3
//! ([`crate::whole_body_tracking_mode`]), and the momentum observer
//! (Exp. 3.11) beside them. Mode requests (`etna/obc/arm_mode`) are checked before they are
//! applied: a mode whose inputs are stale or invalid is refused and the
//! refusal reported. An applied switch is bumpless: for `switch_blend_s`
//! both laws run and the torque moves from the old law's to the new law's
//! with a C¹ blend, so the command has no jump at the switch.
//!
//! Plain struct, no IO: the node ([`crate::ArmNode`]) hands it the newest
//! samples and publishes what it returns.

use etna_contracts::{
    arm_control_mode, arm_mode, arm_outcome, arm_refusal, flags, ArmCmd, ArmModeCmd, ArmReference,
    ArmState as ArmStateSample, ArmStatus, Sample, WholeBodyStatus, MAX_ARM_JOINTS, TICK_S,
};
use etna_control::arm_pd::{JointPd, JACO2_JOINTS};
use etna_control::arm_section::ArmSection;
use etna_control::gtc::{
    ArmState, Gtc, GtcDesired, GtcOutcome, GtcWorkspace, MomentumObserver, ObserverWorkspace,
};
use etna_control::whole_body::WholeBodyOutcome;
use etna_model::arm::{self, ArmData, ArmModel};
use etna_model::PlatformModel;

use crate::whole_body_mode::{PlatformFeedback, WholeBodyMode};
use crate::whole_body_tracking_mode::WholeBodyTrackingMode;
use etna_contracts::{steering_drive, wrench_kind, WholeBodyTrackingStatus};
use etna_control::whole_body_tracking::{
    LimitedSteeringReference, PlatformInterface, TrackingOutcome,
};

const N: usize = JACO2_JOINTS;
const _: () = assert!(N <= MAX_ARM_JOINTS);

/// Publishers of mode requests told apart (source ids beyond share the last slot).
const REQUEST_SOURCES: usize = 16;

/// Arm state older than this many ticks engages the brakes.
pub const STATE_TIMEOUT_TICKS: u64 = 20;

/// Counters of the arm controller.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ArmControlCounters {
    /// Ticks with stale arm state (brakes).
    pub stale_arm_state: u64,
    /// Ticks with a clipped joint torque.
    pub saturated_torque: u64,
    /// Mode switches applied.
    pub mode_switches: u64,
    /// Mode requests refused.
    pub refused_switches: u64,
    /// Reference faults: a bad sample (hold with gravity compensation for
    /// that cycle) or a stale one (fall back to hold); in the whole-body
    /// mode, a cycle without a task (non-finite setpoint, singularity).
    pub reference_faults: u64,
    /// Ticks the whole-body mode had no fresh platform pose (fall back to hold).
    pub stale_platform: u64,
}

/// A switch in progress.
#[derive(Debug, Clone, Copy)]
struct Switch {
    from: u32,
    start_tick: u64,
}

/// The arm controller.
pub struct ArmController {
    model: ArmModel,
    data: ArmData,
    pd: JointPd,
    gravity_compensation: bool,
    gtc: Option<(Gtc, GtcWorkspace)>,
    /// Runs only with `[arm.gtc]`: its M, C, g cost ≈ 8 µs a tick, which a
    /// hold-only arm loop (the default graph) does not spend.
    observer: Option<(MomentumObserver, ObserverWorkspace)>,
    whole_body: Option<WholeBodyMode>,
    tracking: Option<WholeBodyTrackingMode>,
    blend_ticks: u64,
    reference_timeout_ticks: u64,
    mode: u32,
    switch: Option<Switch>,
    hold_set: bool,
    /// Newest request id answered, per publisher (`header.source_id`): the
    /// planner repeats its scheduled request, the CLI sends its own.
    last_request: [u32; REQUEST_SOURCES],
    /// Newest request id answered, of any publisher.
    answered_request: u32,
    requested_mode: u32,
    refusal: u32,
    counters: ArmControlCounters,
    torque_limit: [f64; N],
    /// The OBC's newest arm reference of this cycle (the tracking mode's
    /// streamed trajectory).
    streamed: Option<ArmReference>,
}

/// What one cycle gives the node to publish.
#[derive(Debug, Clone, Copy)]
pub struct ArmCycle {
    pub cmd: ArmCmd,
    pub status: ArmStatus,
    /// Platform force along ν of the whole-body mode (blended at a
    /// switch), N; 0 in the other modes.
    pub platform_force: f64,
    /// The whole-body controller's status, when `[arm.whole_body]` is
    /// configured (outcome INACTIVE while another mode runs).
    pub whole_body: Option<WholeBodyStatus>,
    /// [`wrench_kind`] of `platform_force`: BODY (τ_ν, 0, 0) at φ_i = 0 for
    /// the §3.2 mode, REDUCED at `steering` for the tracking mode.
    pub platform_wrench_kind: u32,
    /// The steering reference of the tracking mode (rate limited), `None`
    /// in the other modes (β = κ = ν = 0 holds the wheels).
    pub steering: Option<LimitedSteeringReference>,
    /// [`steering_drive`] of `steering`: VELOCITY when the wheel interface
    /// is to drive its ν on the velocity interface (no platform wrench then).
    pub platform_drive: u32,
    /// The active law (or the one fading out of a switch) commands the
    /// platform: only then does the node publish a wrench and a steering
    /// reference, so that in the other modes the OBC's velocity command
    /// drives (locomotion).
    pub commands_platform: bool,
    /// The tracking controller's status, when `[arm.whole_body_tracking]`
    /// is configured (outcome INACTIVE while another mode runs).
    pub whole_body_tracking: Option<WholeBodyTrackingStatus>,
}

/// Result of one law's step.
struct LawTorque {
    torque: [f64; N],
    platform_force: f64,
    /// The law commands the platform with this [`wrench_kind`].
    platform_kind: Option<u32>,
    steering: Option<LimitedSteeringReference>,
    /// [`steering_drive`] of `steering`.
    platform_drive: u32,
    outcome: u32,
    saturated: usize,
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl ArmController {
    /// Builds the controllers of `section` (validated here; the error names
    /// the key); `platform` carries the arm in the whole-body mode.
    pub fn new(section: &ArmSection, platform: &PlatformModel) -> Result<Self, String> {
        section.validate(N).map_err(|e| e.to_string())?;
        let model = arm::jaco2();
        if model.nq() != N {
            return Err(format!(
                "[arm] model has {} joints, the arm loop drives {N}",
                model.nq()
            ));
        }
        let pd = JointPd::new(&section.hold, &[0.0; N]).map_err(|e| e.to_string())?;
        let gtc = match &section.gtc {
            Some(c) => {
                let g = Gtc::new(model.clone(), c).map_err(|e| format!("[arm.gtc] {e}"))?;
                let ws = GtcWorkspace::new(&g);
                Some((g, ws))
            }
            None => None,
        };
        let armature = section
            .gtc
            .as_ref()
            .map_or_else(|| vec![0.02; N], |c| c.armature.clone());
        let observer =
            MomentumObserver::new(model.clone(), section.observer_gain, TICK_S, &armature)
                .map_err(|e| format!("[arm] {e}"))?;
        let observer_ws = ObserverWorkspace::new(&observer);
        let observer = section.gtc.is_some().then_some((observer, observer_ws));
        let ticks = |s: f64| (s / TICK_S).round() as u64;
        let mut torque_limit = section.hold.torque_limit;
        if let Some((g, _)) = &gtc {
            for (l, g) in torque_limit.iter_mut().zip(g.torque_limit().iter()) {
                *l = l.min(*g);
            }
        }
        let whole_body = match &section.whole_body {
            Some(w) => Some(WholeBodyMode::new(platform, w)?),
            None => None,
        };
        let tracking = match &section.whole_body_tracking {
            Some(w) => Some(WholeBodyTrackingMode::new(platform, w)?),
            None => None,
        };
        if let Some(w) = &whole_body {
            // Limits on the actuator command (Exp. 3.5 lowers joint 2) hold
            // in every mode; limits on τ alone leave g on top.
            let (limits, include_gravity) = w.arm_torque_limits();
            if include_gravity {
                for (l, w) in torque_limit.iter_mut().zip(limits.iter()) {
                    *l = l.min(*w);
                }
            }
        }
        Ok(Self {
            data: ArmData::new(&model),
            model,
            pd,
            gravity_compensation: section.gravity_compensation,
            gtc,
            observer,
            whole_body,
            tracking,
            blend_ticks: ticks(section.switch_blend_s),
            reference_timeout_ticks: ticks(section.reference_timeout_s).max(1),
            mode: arm_control_mode::HOLD,
            switch: None,
            hold_set: false,
            last_request: [0; REQUEST_SOURCES],
            answered_request: 0,
            requested_mode: arm_control_mode::HOLD,
            refusal: arm_refusal::NONE,
            counters: ArmControlCounters::default(),
            torque_limit,
            streamed: None,
        })
    }

    /// `[arm.whole_body]` is configured.
    pub fn has_whole_body(&self) -> bool {
        self.whole_body.is_some()
    }

    /// The active mode ([`arm_control_mode`]).
    pub fn mode(&self) -> u32 {
        self.mode
    }

    /// Counters so far.
    /// The age bound of the streamed joint reference, ticks (`[arm] reference_timeout_s`).
    pub fn reference_timeout_ticks(&self) -> u64 {
        self.reference_timeout_ticks
    }

    /// The counters so far.
    pub fn counters(&self) -> ArmControlCounters {
        self.counters
    }

    /// The reference at `tick`, extrapolated with its velocity and
    /// acceleration over the time since it was computed for; `None` if
    /// missing, stale or for fewer joints.
    #[allow(clippy::needless_range_loop)] // three arrays filled from four
    fn desired_at(&self, tick: u64, r: Option<&ArmReference>) -> Option<[[f64; N]; 3]> {
        let r = r.filter(|r| {
            r.header.is_fresh_at(tick, self.reference_timeout_ticks) && r.n_joints as usize >= N
        })?;
        let dt = (tick as f64 * TICK_S - r.t).clamp(
            -(self.reference_timeout_ticks as f64) * TICK_S,
            self.reference_timeout_ticks as f64 * TICK_S,
        );
        let mut d = [[0.0; N]; 3];
        for i in 0..N {
            d[0][i] = r.q[i] + r.qd[i] * dt + 0.5 * r.qdd[i] * dt * dt;
            d[1][i] = r.qd[i] + r.qdd[i] * dt;
            d[2][i] = r.qdd[i];
        }
        Some(d)
    }

    /// Why `mode` cannot run now, if it cannot.
    fn refusal_for(
        &self,
        mode: u32,
        desired: Option<&[[f64; N]; 3]>,
        beta: f64,
        platform: Option<&PlatformFeedback>,
    ) -> u32 {
        match mode {
            arm_control_mode::HOLD => arm_refusal::NONE,
            arm_control_mode::GTC => {
                let Some((gtc, _)) = &self.gtc else {
                    return arm_refusal::UNAVAILABLE;
                };
                let Some(d) = desired else {
                    return arm_refusal::STALE_REFERENCE;
                };
                let des = GtcDesired {
                    position: &d[0],
                    velocity: &d[1],
                    acceleration: &d[2],
                    beta,
                };
                if gtc.desired_fault(&des).is_some() {
                    arm_refusal::INVALID_REFERENCE
                } else {
                    arm_refusal::NONE
                }
            }
            arm_control_mode::WHOLE_BODY => match (&self.whole_body, platform) {
                (None, _) => arm_refusal::UNAVAILABLE,
                (Some(_), None) => arm_refusal::STALE_STATE,
                (Some(_), Some(_)) => arm_refusal::NONE,
            },
            arm_control_mode::WHOLE_BODY_TRACKING => match (&self.tracking, platform) {
                (None, _) => arm_refusal::UNAVAILABLE,
                (Some(_), None) => arm_refusal::STALE_STATE,
                (Some(_), Some(_)) => arm_refusal::NONE,
            },
            _ => arm_refusal::UNAVAILABLE,
        }
    }

    /// The torque of `mode`'s law.
    #[allow(clippy::too_many_arguments)]
    fn law(
        &mut self,
        mode: u32,
        tick: u64,
        q: &[f64; N],
        qd: &[f64; N],
        desired: Option<&[[f64; N]; 3]>,
        beta: f64,
        platform: Option<&PlatformFeedback>,
        status: &mut ArmStatus,
    ) -> LawTorque {
        if let (arm_control_mode::WHOLE_BODY, Some(wb), Some(p)) =
            (mode, self.whole_body.as_mut(), platform)
        {
            let c = wb.step(tick as f64 * TICK_S, q, qd, p);
            report_posture(status, q, wb.posture());
            let outcome = match c.outcome {
                WholeBodyOutcome::Controlled | WholeBodyOutcome::Clipped(_) => {
                    arm_outcome::CONTROLLING
                }
                WholeBodyOutcome::Hold(_) => arm_outcome::HOLD_FAULT,
                WholeBodyOutcome::ZeroTorque(_) => arm_outcome::ZERO_TORQUE,
            };
            return LawTorque {
                torque: c.arm,
                platform_force: c.platform_force,
                platform_kind: Some(wrench_kind::BODY),
                steering: None,
                platform_drive: steering_drive::STEERING_ONLY,
                outcome,
                saturated: c.saturated_joints,
            };
        }
        if let (arm_control_mode::WHOLE_BODY_TRACKING, Some(wbt), Some(p)) =
            (mode, self.tracking.as_mut(), platform)
        {
            let c = wbt.step(tick, tick as f64 * TICK_S, self.streamed.as_ref(), q, qd, p);
            report_posture(status, q, wbt.posture());
            let outcome = match c.outcome {
                TrackingOutcome::Hold(_) => arm_outcome::HOLD_FAULT,
                TrackingOutcome::ZeroTorque(_) => arm_outcome::ZERO_TORQUE,
                // A refused streamed sample: the desired pose is held.
                _ if c.reference_fault.is_some() => arm_outcome::HOLD_FAULT,
                _ => arm_outcome::CONTROLLING,
            };
            return LawTorque {
                torque: c.arm,
                platform_force: c.platform_force,
                platform_kind: match wbt.interface() {
                    PlatformInterface::Torque => Some(wrench_kind::REDUCED),
                    PlatformInterface::Velocity => None,
                },
                steering: Some(c.steering),
                platform_drive: match wbt.interface() {
                    PlatformInterface::Torque => steering_drive::STEERING_ONLY,
                    PlatformInterface::Velocity => steering_drive::VELOCITY,
                },
                outcome,
                saturated: 0,
            };
        }
        match (mode, &mut self.gtc, desired) {
            (arm_control_mode::GTC, Some((gtc, ws)), Some(d)) => {
                let step = gtc.step(
                    ws,
                    &ArmState {
                        position: q,
                        velocity: qd,
                    },
                    &GtcDesired {
                        position: &d[0],
                        velocity: &d[1],
                        acceleration: &d[2],
                        beta,
                    },
                );
                let mut torque = [0.0; N];
                torque.copy_from_slice(ws.torque());
                let outcome = match step.outcome {
                    GtcOutcome::Tracking => arm_outcome::CONTROLLING,
                    GtcOutcome::Hold(_) => arm_outcome::HOLD_FAULT,
                    GtcOutcome::ZeroTorque(_) => arm_outcome::ZERO_TORQUE,
                };
                if let Some(s) = step.storage {
                    status.v_gtc = s.v_gtc;
                    status.v_gtc_star = s.v_gtc_star.unwrap_or(0.0);
                }
                status.q_des[..N].copy_from_slice(&d[0]);
                for i in 0..N {
                    status.position_error[i] = ws.position_error()[i];
                }
                LawTorque {
                    torque,
                    platform_force: 0.0,
                    platform_kind: None,
                    steering: None,
                    platform_drive: steering_drive::STEERING_ONLY,
                    outcome,
                    saturated: step.saturated_joints,
                }
            }
            _ => {
                if !self.hold_set {
                    self.pd.set_hold(q);
                    self.hold_set = true;
                }
                let gravity = if self.gravity_compensation {
                    let g = arm::gravity(&self.model, &mut self.data, q);
                    let mut out = [0.0; N];
                    out.copy_from_slice(&g.as_slice()[..N]);
                    Some(out)
                } else {
                    None
                };
                let r = self.pd.step(q, qd, gravity.as_ref());
                let hold = *self.pd.hold();
                status.q_des[..N].copy_from_slice(&hold);
                for i in 0..N {
                    status.position_error[i] = q[i] - hold[i];
                }
                LawTorque {
                    torque: r.torque,
                    platform_force: 0.0,
                    platform_kind: None,
                    steering: None,
                    platform_drive: steering_drive::STEERING_ONLY,
                    outcome: arm_outcome::CONTROLLING,
                    saturated: r.saturated.iter().filter(|s| **s).count(),
                }
            }
        }
    }

    fn start_switch(&mut self, to: u32, tick: u64) {
        if to == self.mode {
            return;
        }
        if to == arm_control_mode::HOLD {
            // Hold the pose the arm has at the switch.
            self.hold_set = false;
        }
        if to == arm_control_mode::WHOLE_BODY {
            // Regulate the end-effector pose it has at the switch.
            if let Some(w) = self.whole_body.as_mut() {
                w.restart();
            }
        }
        if to == arm_control_mode::WHOLE_BODY_TRACKING {
            // Start the trajectory at the end-effector pose of the switch.
            if let Some(w) = self.tracking.as_mut() {
                w.restart();
            }
        }
        self.switch = (self.blend_ticks > 0).then_some(Switch {
            from: self.mode,
            start_tick: tick,
        });
        self.mode = to;
        self.counters.mode_switches += 1;
    }

    /// One cycle at `tick` with the newest samples; `platform` is the
    /// platform feedback of the whole-body mode (`None`: stale).
    pub fn step(
        &mut self,
        tick: u64,
        state: Option<&ArmStateSample>,
        reference: Option<&ArmReference>,
        mode_cmd: Option<&ArmModeCmd>,
        platform: Option<&PlatformFeedback>,
    ) -> ArmCycle {
        let mut cmd = ArmCmd::zeroed();
        cmd.header.flags = flags::VALID;
        cmd.n_joints = N as u32;
        let mut status = ArmStatus::zeroed();
        status.header.flags = flags::VALID;
        status.blend = 1.0;
        let state = state.filter(|s| {
            s.header.is_fresh_at(tick, STATE_TIMEOUT_TICKS) && s.n_joints as usize >= N
        });
        let Some(state) = state else {
            // Brakes; the next fresh state starts over in hold at its pose.
            self.counters.stale_arm_state += 1;
            self.mode = arm_control_mode::HOLD;
            self.switch = None;
            self.hold_set = false;
            if let Some((_, ws)) = self.observer.as_mut() {
                ws.reset();
            }
            cmd.mode = arm_mode::HOLD;
            cmd.header.flags |= flags::SAFE_STATE | flags::STALE_INPUT;
            status.header.flags |= flags::SAFE_STATE | flags::STALE_INPUT;
            status.outcome = arm_outcome::BRAKES;
            self.fill_status_common(&mut status);
            return ArmCycle {
                cmd,
                status,
                platform_force: 0.0,
                whole_body: self.whole_body.as_ref().map(|_| inactive_status()),
                platform_wrench_kind: wrench_kind::BODY,
                steering: None,
                platform_drive: steering_drive::STEERING_ONLY,
                commands_platform: false,
                whole_body_tracking: self.tracking.as_ref().map(|_| inactive_tracking_status()),
            };
        };
        let mut q = [0.0; N];
        let mut qd = [0.0; N];
        q.copy_from_slice(&state.q[..N]);
        qd.copy_from_slice(&state.qd[..N]);
        let desired = self.desired_at(tick, reference);
        self.streamed = reference.copied();
        let beta = reference.map_or(0.0, |r| r.beta);

        let source = |c: &ArmModeCmd| (c.header.source_id as usize).min(REQUEST_SOURCES - 1);
        if let Some(c) =
            mode_cmd.filter(|c| c.header.is_valid() && c.request_id != self.last_request[source(c)])
        {
            self.last_request[source(c)] = c.request_id;
            self.answered_request = c.request_id;
            self.requested_mode = c.mode;
            self.refusal = self.refusal_for(c.mode, desired.as_ref(), beta, platform);
            if self.refusal == arm_refusal::NONE {
                self.start_switch(c.mode, tick);
            } else {
                self.counters.refused_switches += 1;
            }
        }
        if self.mode == arm_control_mode::GTC && desired.is_none() {
            // The OBC stopped sending: hold where the arm is.
            self.counters.reference_faults += 1;
            self.start_switch(arm_control_mode::HOLD, tick);
        }
        if platform.is_none()
            && (needs_platform(self.mode) || self.switch.is_some_and(|s| needs_platform(s.from)))
        {
            // No platform pose: the whole-body laws cannot run; hold the arm.
            self.counters.stale_platform += 1;
            if needs_platform(self.mode) {
                self.start_switch(arm_control_mode::HOLD, tick);
            }
            if self.switch.is_some_and(|s| needs_platform(s.from)) {
                self.switch = None;
            }
        }

        status.mode = self.mode;
        let mut wb_ran = self.mode == arm_control_mode::WHOLE_BODY;
        let mut wbt_ran = self.mode == arm_control_mode::WHOLE_BODY_TRACKING;
        let new = self.law(
            self.mode,
            tick,
            &q,
            &qd,
            desired.as_ref(),
            beta,
            platform,
            &mut status,
        );
        let mut torque = new.torque;
        let mut platform_force = new.platform_force;
        let mut platform_kind = new.platform_kind;
        let mut steering = new.steering;
        let mut platform_drive = new.platform_drive;
        let mut saturated = new.saturated;
        if let Some(s) = self.switch {
            let elapsed = tick.saturating_sub(s.start_tick);
            if elapsed >= self.blend_ticks {
                self.switch = None;
            } else {
                let w = smoothstep(elapsed as f64 / self.blend_ticks as f64);
                // The old law's errors are not reported: only its torque blends in.
                let mut scratch = ArmStatus::zeroed();
                let old = self.law(
                    s.from,
                    tick,
                    &q,
                    &qd,
                    desired.as_ref(),
                    beta,
                    platform,
                    &mut scratch,
                );
                wb_ran |= s.from == arm_control_mode::WHOLE_BODY;
                wbt_ran |= s.from == arm_control_mode::WHOLE_BODY_TRACKING;
                for ((t, o), n) in torque.iter_mut().zip(&old.torque).zip(&new.torque) {
                    *t = (1.0 - w) * o + w * n;
                }
                // A platform force blends only with one of its own kind;
                // otherwise the old law's fades out with the switch.
                platform_force = match (old.platform_kind, new.platform_kind) {
                    (Some(a), Some(b)) if a == b => {
                        (1.0 - w) * old.platform_force + w * new.platform_force
                    }
                    (_, Some(_)) => w * new.platform_force,
                    (Some(k), None) => {
                        platform_kind = Some(k);
                        steering = steering.or(old.steering);
                        (1.0 - w) * old.platform_force
                    }
                    (None, None) => 0.0,
                };
                // A platform the old law drove on the velocity interface
                // slows down with the switch unless the new law drives it.
                if old.platform_drive == steering_drive::VELOCITY
                    && new.platform_drive != steering_drive::VELOCITY
                    && new.platform_kind.is_none()
                {
                    platform_drive = steering_drive::VELOCITY;
                    steering = old.steering.map(|mut r| {
                        r.nu *= 1.0 - w;
                        r
                    });
                }
                saturated = saturated.max(old.saturated);
                status.blend = w;
            }
        }
        if new.outcome == arm_outcome::HOLD_FAULT {
            self.counters.reference_faults += 1;
        }
        for (t, l) in torque.iter_mut().zip(&self.torque_limit) {
            *t = t.clamp(-l, *l);
        }
        if saturated > 0 {
            self.counters.saturated_torque += 1;
        }
        if let Some((observer, ws)) = self.observer.as_mut() {
            let estimate = observer.step(ws, &q, &qd, &torque);
            status.tau_ext_estimate[..N].copy_from_slice(estimate);
        }
        status.outcome = new.outcome;
        status.saturated_joints = saturated as u32;
        status.position_error_norm = norm(&status.position_error[..N]);
        let mut ed = [0.0; N];
        if self.mode == arm_control_mode::GTC {
            if let Some(d) = &desired {
                for i in 0..N {
                    ed[i] = qd[i] - d[1][i];
                }
            }
        } else {
            ed = qd;
        }
        status.velocity_error_norm = norm(&ed);
        status.tau_cmd[..N].copy_from_slice(&torque);
        self.fill_status_common(&mut status);
        cmd.mode = arm_mode::TORQUE;
        cmd.tau[..N].copy_from_slice(&torque);
        let whole_body = self.whole_body.as_ref().map(|w| {
            if wb_ran {
                *w.status()
            } else {
                inactive_status()
            }
        });
        let whole_body_tracking = self.tracking.as_ref().map(|w| {
            if wbt_ran {
                *w.status()
            } else {
                inactive_tracking_status()
            }
        });
        ArmCycle {
            cmd,
            status,
            platform_force,
            whole_body,
            platform_wrench_kind: platform_kind.unwrap_or(wrench_kind::BODY),
            steering,
            platform_drive,
            commands_platform: platform_kind.is_some() || steering.is_some(),
            whole_body_tracking,
        }
    }

    fn fill_status_common(&self, status: &mut ArmStatus) {
        status.mode = self.mode;
        status.requested_mode = self.requested_mode;
        status.request_id = self.answered_request;
        status.refusal = self.refusal;
        status.refused_switches = sat_u32(self.counters.refused_switches);
        status.reference_faults = sat_u32(self.counters.reference_faults);
    }
}

/// The null-space posture of a whole-body mode as the arm status's q_des,
/// and the joints' deviation from it.
fn report_posture(status: &mut ArmStatus, q: &[f64; N], posture: &[f64; N]) {
    status.q_des[..N].copy_from_slice(posture);
    for i in 0..N {
        status.position_error[i] = q[i] - posture[i];
    }
}

/// The modes that need the platform feedback.
fn needs_platform(mode: u32) -> bool {
    mode == arm_control_mode::WHOLE_BODY || mode == arm_control_mode::WHOLE_BODY_TRACKING
}

fn inactive_tracking_status() -> WholeBodyTrackingStatus {
    let mut s = WholeBodyTrackingStatus::zeroed();
    s.header.flags = flags::VALID;
    s
}

fn inactive_status() -> WholeBodyStatus {
    let mut s = WholeBodyStatus::zeroed();
    s.header.flags = flags::VALID;
    s
}

fn sat_u32(v: u64) -> u32 {
    v.min(u64::from(u32::MAX)) as u32
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}
