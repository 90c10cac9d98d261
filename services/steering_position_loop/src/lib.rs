//! Node of the RTC steering position loop: the newest steering reference
//! (β, κ, ν) or velocity command in, steering setpoints and the consistency
//! status (Remark 1) out, every tick.

use etna_contracts::{flags, Sample, SourceId, SteeringCmd, SteeringStatus};
use etna_control::steering::{SteeringCommand, SteeringLoopConfig, SteeringPositionLoop};
use etna_model::platform::velocity_kinematics::SteeringParameters;
use etna_runtime::{
    Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet, Watchdog,
};
use etna_scenario::Scenario;

/// Where the command watchdog is configured.
const COMMAND_TIMEOUT_KEY: &str = "[steering] `command_timeout_s`";

/// The steering loop node.
pub struct SteeringNode {
    core: SteeringPositionLoop,
    /// Commands older than this many ticks are ignored: the steering holds.
    command_timeout_ticks: u64,
    stale_commands: u64,
    /// First tick of the current run of fresh live (not safe-state) commands.
    live_since: Option<u64>,
}

impl SteeringNode {
    /// Builds the node from the scenario's platform and `[steering]` section.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let config = s
            .section("steering")
            .parse_checked(SteeringLoopConfig::validate)
            .map_err(|e| e.to_string())?;
        let core = SteeringPositionLoop::new(&s.platform, &config).map_err(|e| e.to_string())?;
        Ok(Self {
            core,
            command_timeout_ticks: etna_contracts::ticks_from_seconds(config.command_timeout_s),
            stale_commands: 0,
            live_since: None,
        })
    }
}

etna_runtime::named_counters! {
    /// Counters of the steering loop's diagnostics.
    pub struct SteeringCounters {
        /// Ticks without a fresh steering reference or velocity command.
        stale_command,
    }
}

impl SteeringNode {
    /// The counters so far.
    pub fn counter_values(&self) -> SteeringCounters {
        SteeringCounters {
            stale_command: self.stale_commands,
        }
    }
}

impl Node for SteeringNode {
    fn name(&self) -> &'static str {
        "steering_position_loop"
    }
    fn source(&self) -> SourceId {
        SourceId::SteeringPositionLoop
    }
    fn side(&self) -> Side {
        Side::Rtc
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::of(&[
            Topic::platform_state,
            Topic::velocity_cmd,
            Topic::steering_ref,
        ])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::steering_cmd, Topic::steering_status])
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn watchdogs(&self) -> Vec<Watchdog> {
        [Topic::velocity_cmd, Topic::steering_ref]
            .map(|topic| Watchdog {
                topic,
                timeout_ticks: self.command_timeout_ticks,
                key: COMMAND_TIMEOUT_KEY,
            })
            .to_vec()
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let Some(state) = bus.platform_state else {
            return;
        };
        let timeout = self.command_timeout_ticks;
        let mut stale = false;
        let fresh = |tick: u64, h: &etna_contracts::Header| h.is_fresh_at(tick, timeout);
        // The command's (tick, flags).
        let mut followed = None;
        // A whole-body controller's steering reference wins over a velocity command.
        let command = if let Some(r) = bus.steering_ref.filter(|r| fresh(ctx.tick, &r.header)) {
            followed = Some((r.header.tick, r.header.flags));
            SteeringCommand::Parameters(SteeringParameters {
                beta: r.beta,
                kappa: r.kappa,
                nu: r.nu,
            })
        } else if let Some(v) = bus.velocity_cmd.filter(|v| fresh(ctx.tick, &v.header)) {
            followed = Some((v.header.tick, v.header.flags));
            SteeringCommand::BodyVelocity(etna_control::yaw_rate_limit::limit_yaw_rate(&v.velocity))
        } else {
            self.stale_commands += 1;
            stale = true;
            // Zero velocity: every wheel holds its setpoint.
            SteeringCommand::BodyVelocity([0.0; 3])
        };
        let result = self.core.step(&command, &state.steering_angle);

        let mut cmd = SteeringCmd::zeroed();
        // Holding on a stale command is the steering's safe state; the
        // flags put that in the recording, tick by tick.
        cmd.header.flags = flags::VALID
            | if stale {
                flags::SAFE_STATE | flags::STALE_INPUT
            } else {
                0
            };
        cmd.angle = result.setpoint;
        out.steering_cmd = Some(cmd);

        let mut status = SteeringStatus::zeroed();
        status.header.flags = flags::VALID | if result.holding { flags::HOLDING } else { 0 };
        status.setpoint = result.setpoint;
        status.direction = result.direction;
        status.max_error = if result.max_error.is_finite() {
            result.max_error
        } else {
            f64::MAX
        };
        status.consistent = u32::from(result.consistent);
        status.holding = u32::from(result.holding);
        // Since when the controller's live commands arrive: its
        // pre-steering wait must not start before the rover could move.
        let live = followed.is_some_and(|(_, f)| f & flags::SAFE_STATE == 0);
        self.live_since = if live {
            Some(*self.live_since.get_or_insert(ctx.tick))
        } else {
            None
        };
        status.command_tick = followed.map_or(0, |(tick, _)| tick);
        status.live_since_tick = self.live_since.unwrap_or(0);
        out.steering_status = Some(status);
    }

    fn counters(&self) -> NamedCounters {
        self.counter_values().named()
    }
}
