//! Node of the RTC arm torque loop v1: holds the Jaco2 at the pose it had
//! when the loop started with a joint PD (gravity compensation joins once
//! the arm model is wired in). Stale arm state → brakes (hold mode).

use etna_contracts::{arm_mode, flags, ArmCmd, Sample, SourceId};
use etna_control::arm_pd::{JointPd, JACO2_JOINTS};
use etna_runtime::{Bus, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;

/// Arm state older than this many ticks engages the brakes.
pub const STATE_TIMEOUT_TICKS: u64 = 20;

/// The arm loop node.
pub struct ArmNode {
    pd: JointPd,
    holding_set: bool,
    stale: u64,
    saturated: u64,
}

impl ArmNode {
    /// Builds the node from the scenario's `[arm]` gains.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let pd = JointPd::new(&s.arm, &[0.0; JACO2_JOINTS]).map_err(|e| e.to_string())?;
        Ok(Self {
            pd,
            holding_set: false,
            stale: 0,
            saturated: 0,
        })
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
        TopicSet::of(&[Topic::platform_state, Topic::arm_state])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::arm_cmd])
    }
    fn period_ticks(&self) -> u64 {
        1
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let mut cmd = ArmCmd::zeroed();
        cmd.header.flags = flags::VALID;
        cmd.n_joints = JACO2_JOINTS as u32;
        match bus.arm_state.filter(|s| {
            s.header.is_valid()
                && ctx.tick.saturating_sub(s.header.tick) <= STATE_TIMEOUT_TICKS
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
        let mut cmd = ArmCmd::zeroed();
        cmd.header.flags = flags::VALID | flags::SAFE_STATE;
        cmd.mode = arm_mode::HOLD;
        cmd.n_joints = JACO2_JOINTS as u32;
        out.arm_cmd = Some(cmd);
    }

    fn faults(&self) -> u64 {
        self.stale
    }

    /// 0: ticks with stale arm state, 1: ticks with a saturated joint torque.
    fn counters(&self) -> [u64; 8] {
        [self.stale, self.saturated, 0, 0, 0, 0, 0, 0]
    }
}
