//! Node of the RTC whole-body controller (the `arm_torque_loop` process).
//! Arm: holds the Jaco2 at the pose it had when the loop started with a
//! joint PD (gravity compensation joins with the whole-body controller);
//! stale arm state → brakes (hold mode). Platform: with
//! `controller.kind = "passivity_torque"` it runs the passivity-based
//! platform tracking controller, with `"platform_impedance"` the platform
//! impedance of Exp. 3.1/3.2 ([`platform_tracking`]).

pub mod platform_tracking;

use etna_contracts::{arm_mode, flags, ArmCmd, Sample, SourceId};
use etna_control::arm_pd::JointPdConfig;
use etna_control::arm_pd::{JointPd, JACO2_JOINTS};
use etna_control::tracking_controller::{ControllerKind, ControllerSection, PoseSource};
use etna_runtime::{Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;
use platform_tracking::PlatformTrackingStage;

/// Arm state older than this many ticks engages the brakes.
pub const STATE_TIMEOUT_TICKS: u64 = 20;

etna_runtime::named_counters! {
    /// Counters of the whole-body controller node's diagnostics.
    pub struct ArmCounters {
        /// Ticks with stale arm state (brakes).
        stale_arm_state,
        /// Ticks with a saturated joint torque.
        saturated_torque,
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
    pd: JointPd,
    holding_set: bool,
    stale: u64,
    saturated: u64,
    platform: Option<PlatformTrackingStage>,
    pose_source: PoseSource,
}

impl ArmNode {
    /// Builds the node from the scenario's `[arm]` gains and, for
    /// `controller.kind = "passivity_torque"`, its `[controller]` section.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let arm = s
            .section("arm")
            .parse_checked(JointPdConfig::validate)
            .map_err(|e| e.to_string())?;
        let pd = JointPd::new(&arm, &[0.0; JACO2_JOINTS]).map_err(|e| e.to_string())?;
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
            pd,
            holding_set: false,
            stale: 0,
            saturated: 0,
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
        ArmCounters {
            stale_arm_state: self.stale,
            saturated_torque: self.saturated,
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
        match (&self.platform, self.pose_source) {
            (None, _) => TopicSet::of(&[Topic::platform_state, Topic::arm_state]),
            (Some(_), PoseSource::GroundTruth) => TopicSet::of(&[
                Topic::platform_state,
                Topic::arm_state,
                Topic::trajectory,
                Topic::ground_truth,
            ]),
            (Some(_), PoseSource::Estimator) => TopicSet::of(&[
                Topic::platform_state,
                Topic::arm_state,
                Topic::trajectory,
                Topic::pose,
            ]),
        }
    }
    fn outputs(&self) -> TopicSet {
        if self.platform.is_some() {
            TopicSet::of(&[Topic::arm_cmd, Topic::platform_wrench, Topic::steering_ref])
        } else {
            TopicSet::of(&[Topic::arm_cmd])
        }
    }
    fn period_ticks(&self) -> u64 {
        1
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        if let Some(platform) = self.platform.as_mut() {
            platform.step(ctx, bus, out);
        }
        let mut cmd = ArmCmd::zeroed();
        cmd.header.flags = flags::VALID;
        cmd.n_joints = JACO2_JOINTS as u32;
        match bus.arm_state.filter(|s| {
            s.header.is_fresh_at(ctx.tick, STATE_TIMEOUT_TICKS)
                && s.n_joints as usize >= JACO2_JOINTS
        }) {
            Some(state) => {
                let mut q = [0.0; JACO2_JOINTS];
                let mut qd = [0.0; JACO2_JOINTS];
                q.copy_from_slice(&state.q[..JACO2_JOINTS]);
                qd.copy_from_slice(&state.qd[..JACO2_JOINTS]);
                if !self.holding_set {
                    self.pd.set_hold(&q);
                    self.holding_set = true;
                }
                let r = self.pd.step(&q, &qd, None);
                if r.saturated.iter().any(|s| *s) {
                    self.saturated += 1;
                }
                cmd.mode = arm_mode::TORQUE;
                cmd.tau[..JACO2_JOINTS].copy_from_slice(&r.torque);
            }
            None => {
                self.stale += 1;
                cmd.mode = arm_mode::HOLD;
                cmd.header.flags |= flags::SAFE_STATE | flags::STALE_INPUT;
            }
        }
        out.arm_cmd = Some(cmd);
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
        self.stale
            + self
                .platform
                .as_ref()
                .map_or(0, |p| p.counters().stale_pose)
    }

    fn counters(&self) -> NamedCounters {
        self.counter_values().named()
    }
}
