//! Node of the RTC whole-body controller (the `arm_torque_loop` process).
//! Arm ([`arm_control`]): joint hold (PD + gravity compensation) at the
//! pose it had when the loop started, the GTC (3.95) tracking
//! `etna/obc/arm_reference` on request (`etna/obc/arm_mode`), bumpless
//! switching, the momentum observer, and `etna/rtc/arm_status`; stale arm
//! state → brakes (hold mode). Whole body ([`whole_body_mode`], with
//! `[arm.whole_body]`): the Cartesian impedance of §3.2 over arm and
//! platform, which then also commands `etna/rtc/platform_wrench` (the
//! body wrench (τ_ν, 0, 0) at φ_i = 0) and `etna/rtc/steering_ref`, and reports
//! `etna/rtc/whole_body_status`. Whole-body tracking
//! ([`whole_body_tracking_mode`], with `[arm.whole_body_tracking]`): the
//! §3.3 controller, which commands the reduced wrench τ_ν and the
//! steering reference (β, κ, ν) from the kinematic stability condition and
//! reports `etna/rtc/whole_body_tracking_status`. The wrench and the
//! steering reference are published only while a whole-body mode runs or
//! fades out of a switch; in the other modes the OBC's velocity command
//! drives the platform (locomotion), and the wheel interface (`switching =
//! "follow_input"`) follows whichever is fresh. Platform: with
//! `controller.kind = "passivity_torque"` it runs the passivity-based
//! platform tracking controller, with `"platform_impedance"` the platform
//! impedance of Exp. 3.1/3.2 ([`platform_tracking`]).

pub mod arm_control;
pub mod platform_tracking;
pub mod whole_body_mode;
pub mod whole_body_tracking_mode;

use arm_control::ArmController;
pub use arm_control::STATE_TIMEOUT_TICKS;
use etna_contracts::{
    arm_mode, flags, steering_drive, wrench_kind, ArmCmd, PlatformWrench, Sample, SourceId,
    SteeringRef,
};
use etna_control::arm_pd::JACO2_JOINTS;
use etna_control::arm_section::ArmSection;
use etna_control::tracking_controller::{ControllerKind, ControllerSection, PoseSource};
use etna_estimation::PoseBetweenFixes;
use etna_runtime::{
    Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet, Watchdog,
};
use etna_scenario::Scenario;
use platform_tracking::PlatformTrackingStage;
use whole_body_mode::PlatformFeedback;

etna_runtime::named_counters! {
    /// Counters of the whole-body controller node's diagnostics.
    pub struct ArmCounters {
        /// Ticks with stale arm state (brakes).
        stale_arm_state,
        /// Ticks with a saturated joint torque.
        saturated_torque,
        /// Arm mode requests refused (stale or invalid inputs, unavailable mode).
        refused_switches,
        /// Arm reference faults (bad sample: hold with gravity compensation; stale: hold).
        reference_faults,
        /// Platform tracking or whole-body mode: ticks with a stale pose.
        stale_pose,
        /// Platform tracking: ticks without a reference.
        no_reference,
        /// Platform tracking: ticks with the steering held (Remark 1).
        steering_held,
        /// Platform tracking: ticks with ν_ref limited.
        nu_limited,
    }
}

/// The platform feedback of the whole-body mode: the newest pose fix of
/// its source propagated with the wheel odometry of every tick.
struct WholeBodyPlatform {
    pose: PoseBetweenFixes,
    pose_source: PoseSource,
    timeout_ticks: u64,
    wheel_radius: f64,
    /// Steering status older than this is not consistent.
    status_timeout_ticks: u64,
}

impl WholeBodyPlatform {
    fn feedback(&mut self, ctx: &StepContext, bus: &Bus) -> Option<PlatformFeedback> {
        let state = bus.platform_state?;
        platform_tracking::take_pose_fix(&mut self.pose, self.pose_source, bus);
        let body_velocity = self.pose.advance(
            &state.steering_angle,
            &state.wheel_speed,
            etna_contracts::TICK_S,
        );
        let fresh = self.pose.last_fix_tick().is_some_and(|t| {
            etna_contracts::header::is_fresh_tick(t, ctx.tick, self.timeout_ticks)
        });
        let pose = self.pose.pose().filter(|_| fresh)?;
        let steering_consistent = bus.steering_status.is_some_and(|s| {
            s.header.is_valid()
                && s.consistent == 1
                && s.header.is_fresh_at(ctx.tick, self.status_timeout_ticks)
        });
        Some(PlatformFeedback {
            pose,
            body_velocity,
            wheel_speeds: state.wheel_speed.map(|w| w * self.wheel_radius),
            steering_consistent,
        })
    }
}

/// The arm loop node.
pub struct ArmNode {
    arm: ArmController,
    /// The platform feedback of the whole-body modes.
    whole_body: Option<WholeBodyPlatform>,
    /// `[arm.whole_body_tracking]` is configured.
    tracking: bool,
    /// The scenario has the planner publish an arm reference and mode requests.
    arm_inputs: bool,
    platform: Option<PlatformTrackingStage>,
    pose_source: PoseSource,
}

impl ArmNode {
    /// Builds the node from the scenario's `[arm]` gains and, for
    /// `controller.kind = "passivity_torque"`, its `[controller]` section.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let section = s.section("arm");
        let arm: ArmSection = section
            .parse_checked(|a: &ArmSection| a.validate(JACO2_JOINTS))
            .map_err(|e| e.to_string())?;
        let arm_inputs = arm.planner_publishes();
        // The §3.2 and §3.3 modes share the platform feedback.
        let sources: Vec<(PoseSource, f64)> = arm
            .whole_body
            .iter()
            .map(|w| (w.pose_source, w.pose_timeout_s))
            .chain(
                arm.whole_body_tracking
                    .iter()
                    .map(|w| (w.pose_source, w.pose_timeout_s)),
            )
            .collect();
        if let [a, b] = sources[..] {
            if a != b {
                return Err(format!(
                    "[arm.whole_body] and [arm.whole_body_tracking] share the platform \
                     feedback: give them the same pose_source and pose_timeout_s \
                     (got {a:?} and {b:?})"
                ));
            }
        }
        let whole_body = match sources.first() {
            Some(&(pose_source, timeout_s)) => Some(WholeBodyPlatform {
                pose: PoseBetweenFixes::new(&s.platform)
                    .map_err(|e| format!("platform geometry: {e}"))?,
                pose_source,
                timeout_ticks: etna_contracts::ticks_from_seconds(timeout_s),
                wheel_radius: s.platform.wheel_radius,
                status_timeout_ticks: STATE_TIMEOUT_TICKS,
            }),
            None => None,
        };
        let tracking = arm.whole_body_tracking.is_some();
        let arm = ArmController::new(&arm, &s.platform)?;
        let controller: ControllerSection = s
            .section("controller")
            .parse_checked(ControllerSection::validate)
            .map_err(|e| e.to_string())?;
        let platform = match controller.kind {
            ControllerKind::PassivityTorque | ControllerKind::PlatformImpedance => {
                Some(PlatformTrackingStage::new(&s.platform, &controller)?)
            }
            _ => None,
        };
        if platform.is_some() && whole_body.is_some() {
            return Err(format!(
                "[arm.whole_body] / [arm.whole_body_tracking] and controller.kind = {:?} \
                 would both command the platform wrench: give one of them",
                controller.kind
            ));
        }
        Ok(Self {
            arm,
            whole_body,
            tracking,
            arm_inputs,
            platform,
            pose_source: controller.pose_source,
        })
    }

    /// The platform tracking stage, when it runs.
    pub fn platform_tracking(&self) -> Option<&PlatformTrackingStage> {
        self.platform.as_ref()
    }
}

impl ArmNode {
    /// The counters so far (platform tracking ones 0 without the platform stage).
    pub fn counter_values(&self) -> ArmCounters {
        let p = self
            .platform
            .as_ref()
            .map(|p| p.counters())
            .unwrap_or_default();
        let a = self.arm.counters();
        ArmCounters {
            stale_arm_state: a.stale_arm_state,
            saturated_torque: a.saturated_torque,
            refused_switches: a.refused_switches,
            reference_faults: a.reference_faults,
            stale_pose: p.stale_pose + a.stale_platform,
            no_reference: p.no_reference,
            steering_held: p.holding,
            nu_limited: p.saturated,
        }
    }
}

impl Node for ArmNode {
    fn name(&self) -> &'static str {
        "arm_torque_loop"
    }
    fn source(&self) -> SourceId {
        SourceId::ArmTorqueLoop
    }
    fn side(&self) -> Side {
        Side::Rtc
    }
    fn inputs(&self) -> TopicSet {
        // Without an arm reference in the scenario only hold can run: the
        // arm loop then does not read the planner's arm topics.
        let arm = if self.arm_inputs {
            TopicSet::of(&[
                Topic::platform_state,
                Topic::arm_state,
                Topic::arm_reference,
                Topic::arm_mode,
            ])
        } else {
            TopicSet::of(&[Topic::platform_state, Topic::arm_state])
        };
        if let Some(w) = &self.whole_body {
            let arm = if self.tracking {
                arm.with(Topic::steering_status)
            } else {
                arm
            };
            return match w.pose_source {
                PoseSource::GroundTruth => arm.with(Topic::ground_truth),
                PoseSource::Estimator => arm.with(Topic::pose),
            };
        }
        match (&self.platform, self.pose_source) {
            (None, _) => arm,
            (Some(_), PoseSource::GroundTruth) => {
                arm.with(Topic::trajectory).with(Topic::ground_truth)
            }
            (Some(_), PoseSource::Estimator) => arm.with(Topic::trajectory).with(Topic::pose),
        }
    }
    fn outputs(&self) -> TopicSet {
        if self.whole_body.is_some() {
            let mut topics = TopicSet::of(&[
                Topic::arm_cmd,
                Topic::arm_status,
                Topic::platform_wrench,
                Topic::steering_ref,
            ]);
            if self.arm.has_whole_body() {
                topics = topics.with(Topic::whole_body_status);
            }
            if self.tracking {
                topics = topics.with(Topic::whole_body_tracking_status);
            }
            topics
        } else if self.platform.is_some() {
            TopicSet::of(&[
                Topic::arm_cmd,
                Topic::arm_status,
                Topic::platform_wrench,
                Topic::steering_ref,
            ])
        } else {
            TopicSet::of(&[Topic::arm_cmd, Topic::arm_status])
        }
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn watchdogs(&self) -> Vec<Watchdog> {
        let pose_topic = |source| match source {
            PoseSource::GroundTruth => Topic::ground_truth,
            PoseSource::Estimator => Topic::pose,
        };
        let mut w = Vec::new();
        if self.arm_inputs {
            w.push(Watchdog {
                topic: Topic::arm_reference,
                timeout_ticks: self.arm.reference_timeout_ticks(),
                key: "[arm] `reference_timeout_s`",
            });
        }
        if let Some(p) = &self.whole_body {
            w.push(Watchdog {
                topic: pose_topic(p.pose_source),
                timeout_ticks: p.timeout_ticks,
                key: if self.tracking {
                    "[arm.whole_body_tracking] `pose_timeout_s`"
                } else {
                    "[arm.whole_body] `pose_timeout_s`"
                },
            });
        }
        if let Some(p) = &self.platform {
            w.push(Watchdog {
                topic: pose_topic(self.pose_source),
                timeout_ticks: p.pose_timeout_ticks(),
                key: "[controller] `pose_timeout_s`",
            });
        }
        w
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        if let Some(platform) = self.platform.as_mut() {
            platform.step(ctx, bus, out);
        }
        let feedback = self.whole_body.as_mut().and_then(|w| w.feedback(ctx, bus));
        let cycle = self.arm.step(
            ctx.tick,
            bus.arm_state.as_ref(),
            bus.arm_reference.as_ref(),
            bus.arm_mode.as_ref(),
            feedback.as_ref(),
        );
        out.arm_cmd = Some(cycle.cmd);
        out.arm_status = Some(cycle.status);
        out.whole_body_status = cycle.whole_body;
        out.whole_body_tracking_status = cycle.whole_body_tracking;
        if self.whole_body.is_some() && cycle.commands_platform {
            // §3.2: φ_i = 0 throughout (§3.2.3): ν is the body x, and the
            // body wrench (τ_ν, 0, 0) is allocated with (3.8)–(3.10) and the
            // `[wheels.allocation]` Q_e, as in the thesis' experiments;
            // ν = 0 in the steering reference lets the steering loop hold.
            // §3.3: the reduced wrench τ_ν at the steering reference sent,
            // allocated with (3.12)–(3.14).
            // §3.3 on the velocity interface: no wrench; the wheel
            // interface drives ν along the steering reference.
            if cycle.platform_drive != steering_drive::VELOCITY {
                let mut wrench = PlatformWrench::zeroed();
                wrench.header.flags = flags::VALID;
                wrench.kind = cycle.platform_wrench_kind;
                wrench.wrench = [cycle.platform_force, 0.0, 0.0];
                out.platform_wrench = Some(wrench);
            }
            let mut steering = SteeringRef::zeroed();
            steering.header.flags = flags::VALID;
            steering.drive = cycle.platform_drive;
            if let Some(r) = cycle.steering {
                steering.beta = r.beta;
                steering.kappa = r.kappa;
                steering.beta_rate = r.beta_rate;
                steering.kappa_rate = r.kappa_rate;
                steering.nu = r.nu;
            }
            out.steering_ref = Some(steering);
        }
    }

    fn safe_outputs(&mut self, _ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
        if let Some(platform) = self.platform.as_mut() {
            platform.safe_outputs(out);
        }
        if self.whole_body.is_some() {
            let mut wrench = PlatformWrench::zeroed();
            wrench.kind = wrench_kind::BODY;
            wrench.header.flags = flags::VALID | flags::SAFE_STATE;
            out.platform_wrench = Some(wrench);
            let mut steering = SteeringRef::zeroed();
            steering.header.flags = flags::VALID | flags::SAFE_STATE | flags::HOLDING;
            out.steering_ref = Some(steering);
        }
        let mut cmd = ArmCmd::zeroed();
        cmd.header.flags = flags::VALID | flags::SAFE_STATE;
        cmd.mode = arm_mode::HOLD;
        cmd.n_joints = JACO2_JOINTS as u32;
        out.arm_cmd = Some(cmd);
    }

    fn faults(&self) -> u64 {
        let a = self.arm.counters();
        a.stale_arm_state
            + a.reference_faults
            + a.stale_platform
            + self
                .platform
                .as_ref()
                .map_or(0, |p| p.counters().stale_pose)
    }

    fn counters(&self) -> NamedCounters {
        self.counter_values().named()
    }
}
