//! [`HalNode`]: the `etna/hal/*` contract over any [`Hardware`], with the
//! HAL-boundary rules of the architecture brief.

use crate::command::ActuatorCommand;
use crate::contract;
use crate::counters::HalCounters;
use crate::hardware::{Cycle, Hardware, HardwareError, HardwareInfo, HardwareStage, HardwareState};
use crate::limits::{finite, CommandLimits};
use etna_contracts::{arm_mode, drive_mode, flags, Header, SourceId, N_WHEELS, TICK_NS, TICK_S};
use etna_runtime::{Bus, Node, Outbox, Side, StepContext, Topic, TopicSet};

/// Commands older than this count as lost, ns (50 ms).
pub const COMMAND_TIMEOUT_NS: u64 = 50_000_000;
/// [`COMMAND_TIMEOUT_NS`] in HAL ticks.
pub const COMMAND_TIMEOUT_TICKS: u64 = COMMAND_TIMEOUT_NS / TICK_NS;

/// Where the hardware is in its lifecycle (ros2_control's states; the
/// transient ones are the calls themselves).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lifecycle {
    /// Configured, drives disabled (before activation or after deactivation).
    Inactive,
    /// Commanded every tick.
    Active,
    /// A lifecycle call failed; `on_error` ran. Latched for the run: the HAL
    /// writes only safe commands and flags every sample `FAULT | SAFE_STATE`.
    Fault,
}

/// The HAL process core over hardware `H`.
///
/// Per tick k > 0 it builds the command from the newest commands on the bus
/// (the commands of tick k−1 act over (k−1, k], the one-cycle delay of an
/// EtherCAT bus), applies the rules, writes it, then reads the measurements
/// of tick k and publishes them; at tick 0 it only reads. After the last tick
/// (or in `safe_outputs`) it deactivates the hardware.
///
/// Fault policy: a read or write error calls [`Hardware::on_error`] and
/// latches [`Lifecycle::Fault`] rather than stopping the HAL, because the HAL
/// is the graph's clock master: the graph keeps running on safe commands, the
/// recorder keeps the measured state (flagged `FAULT | SAFE_STATE`) and the
/// diagnostics show the fault counters. A tick whose read failed publishes no
/// state, so consumers see it go stale. The operator's reset
/// ([`Node::reset_faults`], `etna-deploy set hal-reset`) brings it back
/// through [`Hardware::reset`] where the hardware has one; otherwise
/// recovery needs a restart.
pub struct HalNode<H: Hardware> {
    hardware: H,
    info: HardwareInfo,
    limits: CommandLimits,
    ticks: u64,
    lifecycle: Lifecycle,
    finished: bool,
    counters: HalCounters,
    command: ActuatorCommand,
    state: HardwareState,
    /// Steering angles of the last successful read: where a held steering stays.
    measured_steering: [f64; N_WHEELS],
    last_error: Option<HardwareError>,
    /// Fault resets that brought the hardware back ([`Node::reset_faults`]).
    resets: u64,
}

impl<H: Hardware> HalNode<H> {
    /// Configures and activates `hardware` and returns a HAL that runs it
    /// for `ticks` ticks with commands clipped to `limits`. Fails if a
    /// transition fails or the hardware's arm does not match the limits.
    pub fn new(mut hardware: H, limits: CommandLimits, ticks: u64) -> Result<Self, HardwareError> {
        let info = hardware.configure()?;
        if info.arm_joints != limits.arm_joints {
            return Err(HardwareError::new(
                HardwareStage::Configure,
                format!(
                    "{} drives {} arm joints but {} arm torque limits are given",
                    info.name, info.arm_joints, limits.arm_joints
                ),
            ));
        }
        hardware.activate()?;
        Ok(Self {
            hardware,
            info,
            limits,
            ticks,
            lifecycle: Lifecycle::Active,
            finished: false,
            counters: HalCounters::default(),
            command: ActuatorCommand::default(),
            state: HardwareState::default(),
            measured_steering: [0.0; N_WHEELS],
            last_error: None,
            resets: 0,
        })
    }

    /// The hardware (for in-process inspection).
    pub fn hardware(&self) -> &H {
        &self.hardware
    }

    /// What the hardware reported at configuration.
    pub fn info(&self) -> &HardwareInfo {
        &self.info
    }

    /// The rule counters so far.
    pub fn hal_counters(&self) -> &HalCounters {
        &self.counters
    }

    /// The lifecycle state.
    pub fn lifecycle(&self) -> Lifecycle {
        self.lifecycle
    }

    /// The last hardware error, if any.
    pub fn last_error(&self) -> Option<&HardwareError> {
        self.last_error.as_ref()
    }

    /// Fault resets that brought the hardware back so far.
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// The command written at the last tick.
    pub fn command(&self) -> &ActuatorCommand {
        &self.command
    }

    fn fresh(tick: u64, header: &Header) -> bool {
        header.is_valid() && tick.saturating_sub(header.tick) <= COMMAND_TIMEOUT_TICKS
    }

    /// Builds this tick's command from the newest commands on the bus: fresh
    /// and finite commands pass (clipped to the limits; an arm torque command
    /// only if it has one torque per arm joint), any other actuator goes to
    /// its safe state. Returns `true` if a command was refused.
    fn command_from(&mut self, tick: u64, bus: &Bus) -> bool {
        let c = &mut self.counters;
        let cmd = &mut self.command;
        let mut refused = false;
        match bus.steering_cmd.filter(|s| Self::fresh(tick, &s.header)) {
            Some(s) if finite(&s.angle) => cmd.steering = s.angle,
            Some(_) => {
                cmd.hold_steering(&self.measured_steering);
                c.refused_non_finite += 1;
                refused = true;
            }
            None => {
                cmd.hold_steering(&self.measured_steering);
                c.stale_steering += 1;
            }
        }
        match bus.wheel_cmd.filter(|w| Self::fresh(tick, &w.header)) {
            Some(w) if w.mode == drive_mode::TORQUE && finite(&w.torque) => {
                cmd.wheel_mode = crate::WheelMode::Torque;
                cmd.wheel_torque = w.torque;
                cmd.wheel_speed = [0.0; N_WHEELS];
            }
            Some(w) if w.mode != drive_mode::TORQUE && finite(&w.speed) => {
                cmd.wheel_mode = crate::WheelMode::Velocity;
                cmd.wheel_speed = w.speed;
                cmd.wheel_torque = [0.0; N_WHEELS];
            }
            Some(_) => {
                cmd.stop_wheels();
                c.refused_non_finite += 1;
                refused = true;
            }
            None => {
                cmd.stop_wheels();
                c.stale_wheel += 1;
            }
        }
        match bus.arm_cmd.filter(|a| Self::fresh(tick, &a.header)) {
            // Releasing the brakes hands every joint to its motor torque, so
            // a torque command must cover every joint of the arm: one with
            // fewer would leave the others unbraked at zero torque (falling
            // under gravity), one with more was meant for another arm. It is
            // refused like a non-finite one: brakes, counted (in
            // `refused_non_finite`) and the samples flagged `FAULT`.
            Some(a) if a.mode == arm_mode::TORQUE => {
                let n = self.limits.arm_joints;
                if a.n_joints as usize == n && finite(&a.tau[..n]) {
                    cmd.hold_arm();
                    cmd.arm_hold = false;
                    cmd.arm_torque[..n].copy_from_slice(&a.tau[..n]);
                } else {
                    cmd.hold_arm();
                    c.refused_non_finite += 1;
                    refused = true;
                }
            }
            Some(_) => cmd.hold_arm(),
            None => {
                cmd.hold_arm();
                c.stale_arm += 1;
            }
        }
        c.clipped += self.limits.clip(cmd);
        refused
    }

    /// Latches the fault state: counts it, lets the hardware bring itself
    /// into its safe state and commands the safe state from now on.
    fn enter_fault(&mut self, error: HardwareError) {
        self.counters.hardware_faults += 1;
        self.lifecycle = Lifecycle::Fault;
        self.command = ActuatorCommand::safe(self.measured_steering);
        self.last_error = Some(match self.hardware.on_error(&error) {
            Ok(()) => error,
            Err(e) => e,
        });
    }

    /// Active → inactive (once), at the end of the run.
    fn deactivate(&mut self) {
        if self.lifecycle != Lifecycle::Active {
            return;
        }
        match self.hardware.deactivate() {
            Ok(()) => self.lifecycle = Lifecycle::Inactive,
            Err(e) => self.enter_fault(e),
        }
    }
}

impl<H: Hardware> Node for HalNode<H> {
    fn name(&self) -> &'static str {
        self.info.name
    }
    fn source(&self) -> SourceId {
        SourceId::Hal
    }
    fn side(&self) -> Side {
        Side::Hal
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::steering_cmd, Topic::wheel_cmd, Topic::arm_cmd])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[
            Topic::platform_state,
            Topic::arm_state,
            Topic::imu,
            Topic::vo,
            Topic::ground_truth,
        ])
    }
    fn period_ticks(&self) -> u64 {
        1
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let cycle = Cycle {
            tick: ctx.tick,
            period_s: TICK_S,
        };
        let mut header_flags = flags::VALID;
        if self.info.simulated {
            header_flags |= flags::SIMULATED;
        }
        if ctx.tick > 0 {
            match self.lifecycle {
                Lifecycle::Active => {
                    if self.command_from(ctx.tick, bus) {
                        header_flags |= flags::FAULT;
                    }
                    if let Err(e) = self.hardware.write(&cycle, &self.command) {
                        self.counters.write_errors += 1;
                        self.enter_fault(e);
                    }
                }
                Lifecycle::Fault => {
                    self.command = ActuatorCommand::safe(self.measured_steering);
                    if self.hardware.write(&cycle, &self.command).is_err() {
                        self.counters.write_errors += 1;
                    }
                }
                Lifecycle::Inactive => {}
            }
        }
        self.state.imu = None;
        self.state.vo = None;
        self.state.ground_truth = None;
        match self.hardware.read(&cycle, &mut self.state) {
            Ok(()) => {
                self.measured_steering = self.state.platform.steering_angle;
                if self.lifecycle == Lifecycle::Fault {
                    header_flags |= flags::FAULT | flags::SAFE_STATE;
                }
                contract::publish(
                    &self.state,
                    header_flags,
                    self.command.wheel_mode,
                    self.counters.clipped,
                    out,
                );
            }
            Err(e) => {
                self.counters.read_errors += 1;
                if self.lifecycle == Lifecycle::Active {
                    self.enter_fault(e);
                }
            }
        }
        if ctx.tick >= self.ticks {
            self.finished = true;
            self.deactivate();
        }
    }

    fn safe_outputs(&mut self, _ctx: &StepContext, _bus: &Bus, _out: &mut Outbox) {
        self.deactivate();
    }

    fn faults(&self) -> u64 {
        self.counters.faults()
    }

    fn counters(&self) -> etna_runtime::NamedCounters {
        self.counters.named()
    }

    fn finished(&self) -> bool {
        self.finished
    }

    /// Fault → active through [`Hardware::reset`]; the commands are the
    /// bus's again from the next tick, under the same rules.
    fn reset_faults(&mut self) -> Result<&'static str, String> {
        if self.lifecycle != Lifecycle::Fault {
            return Ok("not in fault: nothing to reset");
        }
        match self.hardware.reset() {
            Ok(()) => {
                self.lifecycle = Lifecycle::Active;
                self.resets += 1;
                Ok("faults reset, hardware active again")
            }
            Err(e) => {
                let why = e.to_string();
                self.last_error = Some(e);
                Err(why)
            }
        }
    }
}
