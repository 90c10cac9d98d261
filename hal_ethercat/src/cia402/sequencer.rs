//! The MainDevice side of the CiA402 state machine: each bus cycle, from a
//! drive's statusword and the target the HAL wants, the controlword that
//! moves the drive one transition towards it.
//!
//! - `OperationEnabled`: Shutdown → Switch on → Enable operation; a quick
//!   stop is left through Switch on disabled (transition 12, which every
//!   drive has, rather than the optional 16).
//! - `QuickStop`: transition 11 from Operation enabled; elsewhere the
//!   drive is powered down.
//! - `Disabled`: Disable voltage.
//! - A fault is reported and left alone until a reset is requested; the
//!   reset sends bit 7 low, then high (the drive acts on the rising edge),
//!   and is repeated while the drive stays in Fault.

use super::controlword::Command;
use super::state::State;

/// What the HAL wants of a drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Follow setpoints.
    OperationEnabled,
    /// Brake along the quick-stop ramp and hold (the safe state of a
    /// moving axis).
    QuickStop,
    /// Power stage off.
    Disabled,
}

/// One cycle's decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SequencerOutput {
    /// The controlword to send (bits 0–3, 7).
    pub controlword: u16,
    /// The drive's state as its statusword reports it (`None`: a pattern
    /// outside the table, treated as a fault).
    pub state: Option<State>,
    /// The drive reports a fault (or an undecodable statusword).
    pub fault: bool,
    /// The drive follows setpoints this cycle.
    pub enabled: bool,
}

/// The sequencer of one drive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriveSequencer {
    reset_requested: bool,
    /// A fault reset was sent since the request: the request is done once
    /// the drive reports a state without fault (not before: the
    /// statusword lags the bus by a cycle).
    reset_sent: bool,
    /// The last controlword had bit 7 set (for the rising edge).
    reset_high: bool,
}

impl DriveSequencer {
    /// A sequencer with no reset pending.
    pub fn new() -> Self {
        Self::default()
    }

    /// Requests a fault reset; it is sent while the drive is in Fault and
    /// dropped once the drive has left it.
    pub fn request_fault_reset(&mut self) {
        self.reset_requested = true;
        self.reset_sent = false;
    }

    /// A fault reset is pending.
    pub fn reset_pending(&self) -> bool {
        self.reset_requested
    }

    /// The controlword of this cycle for a drive reporting `statusword`.
    pub fn step(&mut self, statusword: u16, target: Target) -> SequencerOutput {
        let state = State::from_statusword(statusword);
        let command = match state {
            None => Command::DisableVoltage,
            Some(State::Fault) if self.reset_requested => {
                // Rising edge: low, then high, then low again to retry.
                if self.reset_high {
                    Command::DisableVoltage
                } else {
                    Command::FaultReset
                }
            }
            Some(s) => {
                if !s.faulted() && self.reset_sent {
                    self.reset_requested = false;
                    self.reset_sent = false;
                }
                next_command(s, target)
            }
        };
        let controlword = command.controlword();
        self.reset_high = command == Command::FaultReset;
        self.reset_sent |= self.reset_high;
        SequencerOutput {
            controlword,
            state,
            fault: state.is_none_or(State::faulted),
            enabled: state == Some(State::OperationEnabled),
        }
    }
}

/// The command that moves a drive in `state` one transition towards `target`.
fn next_command(state: State, target: Target) -> Command {
    use State as S;
    match (target, state) {
        (_, S::NotReadyToSwitchOn | S::FaultReactionActive | S::Fault) => Command::DisableVoltage,
        (Target::Disabled, _) => Command::DisableVoltage,
        (Target::QuickStop, S::OperationEnabled | S::QuickStopActive) => Command::QuickStop,
        (Target::QuickStop, _) => Command::DisableVoltage,
        (Target::OperationEnabled, S::SwitchOnDisabled) => Command::Shutdown,
        (Target::OperationEnabled, S::ReadyToSwitchOn) => Command::SwitchOn,
        (Target::OperationEnabled, S::SwitchedOn | S::OperationEnabled) => Command::EnableOperation,
        (Target::OperationEnabled, S::QuickStopActive) => Command::DisableVoltage,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia402::drive_model::DriveModel;

    /// The sequencer and a drive on a bus with one cycle of delay each way
    /// (the controlword of cycle k reaches the drive in cycle k + 1, as the
    /// PDO exchange does).
    struct Bus {
        seq: DriveSequencer,
        drive: DriveModel,
        statusword: u16,
        controlword: u16,
    }

    impl Bus {
        fn new(drive: DriveModel) -> Self {
            Self {
                seq: DriveSequencer::new(),
                statusword: drive.state().statusword(),
                drive,
                controlword: 0,
            }
        }

        /// `cycles` bus cycles towards `target`: what the sequencer saw.
        fn run(&mut self, cycles: usize, target: Target) -> Vec<SequencerOutput> {
            (0..cycles)
                .map(|_| {
                    let out = self.seq.step(self.statusword, target);
                    self.statusword = self.drive.step(self.controlword);
                    self.controlword = out.controlword;
                    out
                })
                .collect()
        }

        fn enabled(&mut self) {
            self.run(12, Target::OperationEnabled);
            assert_eq!(self.drive.state(), State::OperationEnabled);
        }
    }

    #[test]
    fn a_drive_from_power_up_is_enabled_within_a_few_cycles() {
        let mut bus = Bus::new(DriveModel::new(3, 2));
        let out = bus.run(20, Target::OperationEnabled);
        let first = out.iter().position(|o| o.enabled).expect("enabled");
        // 3 initialisation cycles, 3 transitions, 2 cycles of bus delay each.
        assert!(first <= 3 + 3 * 2 + 2, "enabled after {first} cycles");
        assert!(out[first..].iter().all(|o| o.enabled && !o.fault));
    }

    #[test]
    fn a_fault_is_reported_held_and_recovered_only_on_request() {
        let mut bus = Bus::new(DriveModel::new(0, 3));
        bus.enabled();
        bus.drive.inject_fault(0x2310, false);
        let out = bus.run(30, Target::OperationEnabled);
        assert!(out[5..].iter().all(|o| o.fault && !o.enabled));
        assert_eq!(
            bus.drive.state(),
            State::Fault,
            "no reset without a request"
        );
        bus.seq.request_fault_reset();
        let out = bus.run(20, Target::OperationEnabled);
        assert!(out.last().unwrap().enabled, "{:?}", out.last());
        assert!(!bus.seq.reset_pending());
    }

    #[test]
    fn a_reset_is_retried_until_the_cause_is_gone() {
        let mut bus = Bus::new(DriveModel::new(0, 0));
        bus.enabled();
        bus.drive.inject_fault(0x8611, true);
        bus.seq.request_fault_reset();
        let out = bus.run(20, Target::OperationEnabled);
        assert!(out[3..].iter().all(|o| o.fault));
        assert!(bus.seq.reset_pending());
        bus.drive.clear_fault();
        let out = bus.run(20, Target::OperationEnabled);
        assert!(out.last().unwrap().enabled);
    }

    #[test]
    fn quick_stop_holds_and_the_drive_re_enables_through_switch_on_disabled() {
        let mut bus = Bus::new(DriveModel::new(0, 0));
        bus.enabled();
        bus.run(5, Target::QuickStop);
        assert_eq!(bus.drive.state(), State::QuickStopActive);
        let out = bus.run(20, Target::OperationEnabled);
        assert!(out.iter().any(|o| o.state == Some(State::SwitchOnDisabled)));
        assert!(out.last().unwrap().enabled);
        bus.run(5, Target::Disabled);
        assert_eq!(bus.drive.state(), State::SwitchOnDisabled);
    }

    /// From every state a drive can be in, with a reset requested where it
    /// is faulted, the sequencer reaches Operation enabled.
    #[test]
    fn operation_enabled_is_reached_from_every_state() {
        for start in State::ALL {
            let mut drive = DriveModel::new(2, 2);
            // Drive the model into `start` with raw commands.
            let mut guard = 0;
            while drive.state() != start && guard < 50 {
                guard += 1;
                let c = match (start, drive.state()) {
                    (State::FaultReactionActive | State::Fault, s) if !s.faulted() => {
                        drive.inject_fault(0x1000, false);
                        continue;
                    }
                    (State::QuickStopActive, State::OperationEnabled) => Command::QuickStop,
                    (_, State::SwitchOnDisabled) => Command::Shutdown,
                    (_, State::ReadyToSwitchOn) => Command::SwitchOn,
                    _ => Command::EnableOperation,
                };
                drive.step(c.controlword());
            }
            assert_eq!(drive.state(), start);
            let mut bus = Bus::new(drive);
            if start.faulted() {
                bus.seq.request_fault_reset();
            }
            let out = bus.run(40, Target::OperationEnabled);
            assert!(
                out.last().unwrap().enabled,
                "from {start:?}: {:?}",
                out.last()
            );
        }
    }

    #[test]
    fn an_undecodable_statusword_is_a_fault_and_powers_the_drive_down() {
        let mut seq = DriveSequencer::new();
        let out = seq.step(0x0004 | 0x0020, Target::OperationEnabled);
        assert_eq!(out.state, None);
        assert!(out.fault && !out.enabled);
        assert_eq!(out.controlword, Command::DisableVoltage.controlword());
    }
}
