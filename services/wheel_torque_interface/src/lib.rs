//! Node of the RTC wheel interface, velocity mode: wheel speeds from the
//! commanded body velocity (Eq. 2.6–2.8), zero while the measured steering
//! is not consistent with the setpoints (Remark 1), zero when the command
//! is stale. Torque mode joins with the allocation QP (§3.1).

use etna_contracts::{drive_mode, flags, Sample, SourceId, WheelCmd, N_WHEELS};
use etna_control::steering::SteeringOutput;
use etna_control::wheel_velocity::WheelVelocityInterface;
use etna_runtime::{Bus, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;

/// The wheel interface node.
pub struct WheelNode {
    core: WheelVelocityInterface,
    tolerance: f64,
    timeout_ticks: u64,
    stale: u64,
    gated: u64,
}

impl WheelNode {
    /// Builds the node from the scenario's platform, `[steering]` and `[wheels]`.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        Ok(Self {
            core: WheelVelocityInterface::new(&s.platform),
            tolerance: s.steering.consistency_tolerance_deg.to_radians(),
            timeout_ticks: (s.wheels.command_timeout_s * 1000.0).round() as u64,
            stale: 0,
            gated: 0,
        })
    }
}

impl Node for WheelNode {
    fn name(&self) -> &'static str {
        "wheel_torque_interface"
    }
    fn source(&self) -> SourceId {
        SourceId::WheelTorqueInterface
    }
    fn side(&self) -> Side {
        Side::Rtc
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::of(&[
            Topic::platform_state,
            Topic::velocity_cmd,
            Topic::steering_status,
        ])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::wheel_cmd])
    }
    fn period_ticks(&self) -> u64 {
        1
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let Some(state) = bus.platform_state else {
            return;
        };
        let mut cmd = WheelCmd::zeroed();
        cmd.mode = drive_mode::VELOCITY;
        cmd.header.flags = flags::VALID;
        let fresh = |h: &etna_contracts::Header| {
            h.is_valid() && ctx.tick.saturating_sub(h.tick) <= self.timeout_ticks
        };
        match (
            bus.velocity_cmd.filter(|v| fresh(&v.header)),
            bus.steering_status.filter(|s| fresh(&s.header)),
        ) {
            (Some(v), Some(status)) => {
                // Consistency against the steering measured now, not the status' one-tick-old view.
                let mut max_error = 0.0f64;
                for i in 0..N_WHEELS {
                    max_error = max_error.max((state.steering_angle[i] - status.setpoint[i]).abs());
                }
                let steering = SteeringOutput {
                    setpoint: status.setpoint,
                    direction: status.direction,
                    max_error,
                    consistent: max_error <= self.tolerance,
                    holding: status.holding != 0,
                    held: [false; N_WHEELS],
                };
                let r = self.core.step(&v.velocity, &steering);
                if r.gated {
                    self.gated += 1;
                }
                cmd.speed = r.wheel_speed;
            }
            _ => {
                self.stale += 1;
                cmd.header.flags |= flags::STALE_INPUT | flags::SAFE_STATE;
            }
        }
        cmd.faults = self.stale.min(u64::from(u32::MAX)) as u32;
        out.wheel_cmd = Some(cmd);
    }

    fn safe_outputs(&mut self, _ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
        let mut cmd = WheelCmd::zeroed();
        cmd.header.flags = flags::VALID | flags::SAFE_STATE;
        out.wheel_cmd = Some(cmd);
    }

    fn faults(&self) -> u64 {
        self.stale
    }

    /// 0: stale-command ticks, 1: ticks gated by inconsistent steering (Remark 1), 2: velocity clips.
    fn counters(&self) -> [u64; 8] {
        [
            self.stale,
            self.gated,
            self.core.clip_count(),
            0,
            0,
            0,
            0,
            0,
        ]
    }
}
