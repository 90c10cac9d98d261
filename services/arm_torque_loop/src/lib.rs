//! Node of the RTC whole-body controller (the `arm_torque_loop` process).
//! Arm ([`arm_control`]): joint hold (PD + gravity compensation) at the
//! pose it had when the loop started, the GTC (3.95) tracking
//! `etna/obc/arm_reference` on request (`etna/obc/arm_mode`), bumpless
//! switching, the momentum observer, and `etna/rtc/arm_status`; stale arm
//! state → brakes (hold mode). Platform: with
//! `controller.kind = "passivity_torque"` it runs the passivity-based
//! platform tracking controller, with `"platform_impedance"` the platform
//! impedance of Exp. 3.1/3.2 ([`platform_tracking`]).

pub mod arm_control;
pub mod platform_tracking;

use arm_control::ArmController;
pub use arm_control::STATE_TIMEOUT_TICKS;
use etna_contracts::{arm_mode, flags, ArmCmd, Sample, SourceId};
use etna_control::arm_pd::JACO2_JOINTS;
use etna_control::arm_section::ArmSection;
use etna_control::tracking_controller::{ControllerKind, ControllerSection, PoseSource};
use etna_runtime::{Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;
use platform_tracking::PlatformTrackingStage;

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
        /// Platform tracking: ticks with a stale pose.
        stale_pose,
        /// Platform tracking: ticks without a reference.
        no_reference,
        /// Platform tracking: ticks with the steering held (Remark 1).
        steering_held,
        /// Platform tracking: ticks with ν_ref limited.
        nu_limited,
    }
}

/// The arm loop node.
pub struct ArmNode {
    arm: ArmController,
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
        let arm = ArmController::new(&arm)?;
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
        Ok(Self {
            arm,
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
            stale_pose: p.stale_pose,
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
        match (&self.platform, self.pose_source) {
            (None, _) => arm,
            (Some(_), PoseSource::GroundTruth) => {
                arm.with(Topic::trajectory).with(Topic::ground_truth)
            }
            (Some(_), PoseSource::Estimator) => arm.with(Topic::trajectory).with(Topic::pose),
        }
    }
    fn outputs(&self) -> TopicSet {
        if self.platform.is_some() {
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

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        if let Some(platform) = self.platform.as_mut() {
            platform.step(ctx, bus, out);
        }
        let cycle = self.arm.step(
            ctx.tick,
            bus.arm_state.as_ref(),
            bus.arm_reference.as_ref(),
            bus.arm_mode.as_ref(),
        );
        out.arm_cmd = Some(cycle.cmd);
        out.arm_status = Some(cycle.status);
    }

    fn safe_outputs(&mut self, _ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
        if let Some(platform) = self.platform.as_mut() {
            platform.safe_outputs(out);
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
            + self
                .platform
                .as_ref()
                .map_or(0, |p| p.counters().stale_pose)
    }

    fn counters(&self) -> NamedCounters {
        self.counter_values().named()
    }
}
