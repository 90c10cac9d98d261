//! Node of the RTC wheel interface, in velocity or torque mode.
//!
//! - Velocity mode: wheel speeds from the commanded body velocity
//!   (Eq. 2.6–2.8): from `etna/rtc/steering_ref` when it asks to drive
//!   (`drive = steering_drive::VELOCITY`: the body velocity (2.14) of its
//!   (β, κ, ν), the velocity-interface variant of §3.3), otherwise
//!   `etna/obc/velocity_cmd`. The RTC drive reference wins, as it does in the
//!   steering loop, so steering and wheel speeds follow the same command.
//! - Torque mode: wheel forces allocated from `etna/rtc/platform_wrench`
//!   (body wrench: full (3.4)–(3.7) or simplified (3.8)–(3.10) form; reduced
//!   wrench: (3.12)–(3.14) with (β, κ) from `etna/rtc/steering_ref`), sent as
//!   wheel torques τ = r_w f_w (drive_mode::TORQUE; positive drives forward).
//!
//! In both modes the command is zero while the measured steering is not
//! consistent with the setpoints (Remark 1), when the command is stale,
//! when the measured steering state is older than `state_timeout_s`, or when
//! the wrench is not finite; each case is counted. Before the first command
//! of either mode has ever arrived the output is zero too, but nothing is
//! stale yet: those ticks are not counted as faults. Mode selection and the
//! bumpless transfer: see `etna_control::allocation::mode_switch`
//! (`[wheels] mode`, `switching`, `transfer_s`).

use etna_contracts::{
    drive_mode, flags, steering_drive, wrench_kind, Header, PlatformState, Sample, SourceId,
    SteeringStatus, WheelCmd, N_WHEELS,
};
use etna_control::allocation::{
    select_mode, AllocationStatus, BumplessTransfer, DriveMode, ModeSwitching, WheelForceAllocator,
    WrenchDemand,
};
use etna_control::drive_friction::DriveFrictionConfig;
use etna_control::steering::SteeringLoopConfig;
use etna_control::steering::SteeringOutput;
use etna_control::wheel_velocity::WheelVelocityInterface;
use etna_model::platform::velocity_kinematics::{body_velocity, BodyVelocity, SteeringParameters};
use etna_runtime::{
    Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet, Watchdog,
};
use etna_scenario::Scenario;

mod wheel_section;
pub use wheel_section::WheelSection;

etna_runtime::named_counters! {
    /// Counters of the wheel interface's diagnostics.
    pub struct WheelCounters {
        /// Ticks without a fresh command for the active mode.
        stale_command,
        /// Ticks gated by inconsistent steering (Remark 1).
        gated,
        /// Velocity commands scaled down to the wheel speed limit.
        velocity_clips,
        /// Allocations solved by the fallback (solver failure).
        solver_fallbacks,
        /// Non-finite wrench or allocation input (zero torque sent).
        invalid_input,
        /// Ticks with the platform state or steering status older than the timeout.
        stale_state,
        /// Mode switches (velocity ↔ torque).
        mode_switches,
        /// Allocations with at least one wheel force at its limit.
        force_limited,
    }
}

/// What the active mode asks the drives for this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Command {
    /// A command computed from fresh, valid input.
    Live([f64; N_WHEELS]),
    /// Zero by rule (Remark 1 gating, invalid input): never ramped.
    Zero,
}

/// The wheel interface node.
pub struct WheelNode {
    velocity: WheelVelocityInterface,
    allocator: WheelForceAllocator,
    drive_friction: DriveFrictionConfig,
    torque_limit: f64,
    tolerance: f64,
    command_timeout_ticks: u64,
    state_timeout_ticks: u64,
    preferred: DriveMode,
    switching: ModeSwitching,
    mode: DriveMode,
    transfer: BumplessTransfer,
    /// A velocity command or wrench has arrived at least once: from then on
    /// a missing one is stale.
    command_seen: bool,
    counts: WheelCounters,
}

fn ticks(seconds: f64) -> u64 {
    etna_contracts::ticks_from_seconds(seconds)
}

impl WheelNode {
    /// Builds the node from the scenario's platform, `[steering]` and
    /// `[wheels]` (with `[wheels.allocation]`).
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let w: WheelSection = s.section("wheels").parse().map_err(|e| e.to_string())?;
        let steering = s
            .section("steering")
            .parse_checked(SteeringLoopConfig::validate)
            .map_err(|e| e.to_string())?;
        let allocator = WheelForceAllocator::new(&s.platform, &w.allocation)
            .map_err(|e| format!("[wheels.allocation] {e}"))?;
        let torque_limit = allocator.model().force_limit() * s.platform.wheel_radius;
        Ok(Self {
            velocity: WheelVelocityInterface::new(&s.platform),
            allocator,
            drive_friction: w.drive_friction,
            torque_limit,
            tolerance: steering.consistency_tolerance_deg.to_radians(),
            command_timeout_ticks: ticks(w.command_timeout_s),
            state_timeout_ticks: ticks(w.state_timeout_s),
            preferred: w.mode,
            switching: w.switching,
            mode: w.mode,
            transfer: BumplessTransfer::new(ticks(w.transfer_s)),
            command_seen: false,
            counts: WheelCounters::default(),
        })
    }

    /// The counters so far.
    pub fn counter_values(&self) -> WheelCounters {
        self.counts
    }

    /// The drive mode of the last step.
    pub fn mode(&self) -> DriveMode {
        self.mode
    }

    fn fresh(&self, ctx: &StepContext, h: &Header, timeout: u64) -> bool {
        h.is_fresh_at(ctx.tick, timeout)
    }

    /// Remark 1 against the steering measured now, not the status' one-tick-old view.
    fn steering(&self, state: &PlatformState, status: &SteeringStatus) -> SteeringOutput {
        let mut max_error = 0.0f64;
        for i in 0..N_WHEELS {
            let e = (state.steering_angle[i] - status.setpoint[i]).abs();
            max_error = if e.is_nan() {
                f64::INFINITY
            } else {
                max_error.max(e)
            };
        }
        SteeringOutput {
            setpoint: status.setpoint,
            direction: status.direction,
            max_error,
            consistent: max_error <= self.tolerance,
            holding: status.holding != 0,
            held: [false; N_WHEELS],
        }
    }

    /// The body velocity velocity mode follows: a fresh driving steering
    /// reference's (2.14), else a fresh OBC command (yaw-rate limited, as
    /// in the steering loop), else `None`.
    fn velocity_command(&self, ctx: &StepContext, bus: &Bus) -> Option<BodyVelocity> {
        let timeout = self.command_timeout_ticks;
        if let Some(r) = bus
            .steering_ref
            .filter(|r| r.drive == steering_drive::VELOCITY && self.fresh(ctx, &r.header, timeout))
        {
            // Not yaw-rate limited: clipping ω alone would move the ICR
            // away from the steering the loop sets for (β, κ).
            return Some(body_velocity(&SteeringParameters {
                beta: r.beta,
                kappa: r.kappa,
                nu: r.nu,
            }));
        }
        bus.velocity_cmd
            .filter(|v| self.fresh(ctx, &v.header, timeout))
            .map(|v| etna_control::yaw_rate_limit::limit_yaw_rate(&v.velocity))
    }

    /// Wheel speeds (velocity mode), or `None` without a fresh command.
    fn velocity_target(
        &mut self,
        ctx: &StepContext,
        bus: &Bus,
        steering: &SteeringOutput,
    ) -> Option<Command> {
        let v_cmd = self.velocity_command(ctx, bus)?;
        if v_cmd.iter().any(|v| !v.is_finite()) {
            self.counts.invalid_input += 1;
            return Some(Command::Zero);
        }
        let clips = self.velocity.clip_count();
        let r = self.velocity.step(&v_cmd, steering);
        self.counts.velocity_clips += self.velocity.clip_count() - clips;
        if r.gated {
            self.counts.gated += 1;
            return Some(Command::Zero);
        }
        Some(Command::Live(r.wheel_speed))
    }

    /// Wheel torques (torque mode), or `None` without a fresh wrench (or,
    /// for a reduced wrench, without a fresh steering reference).
    fn torque_target(
        &mut self,
        ctx: &StepContext,
        bus: &Bus,
        state: &PlatformState,
        steering: &SteeringOutput,
    ) -> Option<Command> {
        let w = bus
            .platform_wrench
            .filter(|w| self.fresh(ctx, &w.header, self.command_timeout_ticks))?;
        let demand = match w.kind {
            wrench_kind::BODY => WrenchDemand::Body(w.wrench),
            wrench_kind::REDUCED => {
                let s = bus
                    .steering_ref
                    .filter(|s| self.fresh(ctx, &s.header, self.command_timeout_ticks))?;
                WrenchDemand::Reduced {
                    tau: w.wrench[0],
                    beta: s.beta,
                    kappa: s.kappa,
                }
            }
            _ => {
                self.counts.invalid_input += 1;
                return Some(Command::Zero);
            }
        };
        if !steering.consistent {
            self.counts.gated += 1;
            return Some(Command::Zero);
        }
        let out = self
            .allocator
            .solve(&demand, &state.steering_angle, &state.wheel_speed);
        match out.status {
            AllocationStatus::InvalidInput => {
                self.counts.invalid_input += 1;
                return Some(Command::Zero);
            }
            AllocationStatus::Fallback => self.counts.solver_fallbacks += 1,
            AllocationStatus::Optimal => {}
        }
        if out.at_limit.iter().any(|a| *a) {
            self.counts.force_limited += 1;
        }
        let mut torque = out.torque;
        self.drive_friction
            .apply(&mut torque, &state.wheel_speed, self.torque_limit);
        Some(Command::Live(torque))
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
            Topic::platform_wrench,
            Topic::steering_ref,
        ])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::wheel_cmd])
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn watchdogs(&self) -> Vec<Watchdog> {
        [
            Topic::velocity_cmd,
            Topic::platform_wrench,
            Topic::steering_ref,
        ]
        .map(|topic| Watchdog {
            topic,
            timeout_ticks: self.command_timeout_ticks,
            key: "[wheels] `command_timeout_s`",
        })
        .to_vec()
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let Some(state) = bus.platform_state else {
            return;
        };
        let cmd_timeout = self.command_timeout_ticks;
        self.command_seen |= bus.velocity_cmd.is_some_and(|v| v.header.is_valid())
            || bus.platform_wrench.is_some_and(|w| w.header.is_valid())
            || bus
                .steering_ref
                .is_some_and(|r| r.header.is_valid() && r.drive == steering_drive::VELOCITY);
        let velocity_fresh = self.velocity_command(ctx, bus).is_some();
        let wrench_fresh = bus
            .platform_wrench
            .is_some_and(|w| self.fresh(ctx, &w.header, cmd_timeout));
        let mode = select_mode(
            self.switching,
            self.preferred,
            self.mode,
            velocity_fresh,
            wrench_fresh,
        );
        if mode != self.mode {
            self.counts.mode_switches += 1;
            // Start the new mode's command at what the drives measure now.
            let measured = match mode {
                DriveMode::Torque => state.wheel_torque,
                DriveMode::Velocity => state.wheel_speed,
            };
            self.transfer.start(ctx.tick, &measured);
            self.mode = mode;
        }

        let mut cmd = WheelCmd::zeroed();
        cmd.header.flags = flags::VALID;
        cmd.mode = match self.mode {
            DriveMode::Velocity => drive_mode::VELOCITY,
            DriveMode::Torque => drive_mode::TORQUE,
        };
        let state_timeout = self.state_timeout_ticks;
        let status = bus
            .steering_status
            .filter(|s| self.fresh(ctx, &s.header, state_timeout));
        let target = match status {
            Some(status) if self.fresh(ctx, &state.header, state_timeout) => {
                let steering = self.steering(&state, &status);
                let target = match self.mode {
                    DriveMode::Velocity => self.velocity_target(ctx, bus, &steering),
                    DriveMode::Torque => self.torque_target(ctx, bus, &state, &steering),
                };
                if target.is_none() {
                    cmd.header.flags |= flags::SAFE_STATE;
                    if self.command_seen {
                        self.counts.stale_command += 1;
                        cmd.header.flags |= flags::STALE_INPUT;
                    }
                }
                target
            }
            _ => {
                self.counts.stale_state += 1;
                cmd.header.flags |= flags::STALE_INPUT | flags::SAFE_STATE | flags::FAULT;
                None
            }
        };
        // A safe zero is never ramped: only a live command is blended in.
        let mut value = match target {
            Some(Command::Live(t)) => self.transfer.apply(ctx.tick, &t),
            Some(Command::Zero) | None => [0.0; N_WHEELS],
        };
        if value.iter().any(|v| !v.is_finite()) {
            self.counts.invalid_input += 1;
            value = [0.0; N_WHEELS];
        }
        match self.mode {
            DriveMode::Velocity => cmd.speed = value,
            DriveMode::Torque => cmd.torque = value,
        }
        cmd.faults = self.faults().min(u64::from(u32::MAX)) as u32;
        out.wheel_cmd = Some(cmd);
    }

    fn safe_outputs(&mut self, _ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
        let mut cmd = WheelCmd::zeroed();
        cmd.header.flags = flags::VALID | flags::SAFE_STATE;
        out.wheel_cmd = Some(cmd);
    }

    /// Stale commands, stale steering state, invalid inputs and solver fallbacks.
    fn faults(&self) -> u64 {
        self.counts.stale_command
            + self.counts.stale_state
            + self.counts.invalid_input
            + self.counts.solver_fallbacks
    }

    fn counters(&self) -> NamedCounters {
        self.counts.named()
    }
}
