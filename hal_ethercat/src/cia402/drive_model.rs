//! The drive side of the CiA402 state machine, for the SubDevice emulator:
//! the transitions a drive makes on the controlwords it receives, a fault
//! that can be injected, and the statusword it answers with.

use super::controlword::Command;
use super::state::{State, WARNING};

/// One drive's state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveModel {
    state: State,
    previous_controlword: u16,
    /// Cycles left in the current timed state (initialisation, fault
    /// reaction, quick-stop ramp).
    timer: u32,
    /// Error code of the last fault (0x603F), 0 after a reset.
    error_code: u16,
    /// Injected: the fault condition persists, a reset does not clear it.
    fault_latched: bool,
    init_cycles: u32,
    fault_reaction_cycles: u32,
}

impl DriveModel {
    /// A drive at power-up: Not ready to switch on for `init_cycles`, then
    /// Switch on disabled (transition 1); a fault reaction takes
    /// `fault_reaction_cycles`.
    pub fn new(init_cycles: u32, fault_reaction_cycles: u32) -> Self {
        Self {
            state: State::NotReadyToSwitchOn,
            previous_controlword: 0,
            timer: init_cycles,
            error_code: 0,
            fault_latched: false,
            init_cycles,
            fault_reaction_cycles,
        }
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The error code of the pending or last fault (0x603F), 0 if none.
    pub fn error_code(&self) -> u16 {
        self.error_code
    }

    /// Raises a fault with `error_code` (transition 13 from any state). With
    /// `persistent`, a fault reset does not clear it until
    /// [`DriveModel::clear_fault`] (the cause is still there).
    pub fn inject_fault(&mut self, error_code: u16, persistent: bool) {
        self.error_code = error_code;
        self.fault_latched = persistent;
        if !self.state.faulted() {
            self.state = State::FaultReactionActive;
            self.timer = self.fault_reaction_cycles;
        }
    }

    /// Removes a persistent fault's cause; a fault reset then recovers.
    pub fn clear_fault(&mut self) {
        self.fault_latched = false;
    }

    /// Power cycle: back to Not ready to switch on.
    pub fn power_up(&mut self) {
        *self = Self::new(self.init_cycles, self.fault_reaction_cycles);
    }

    /// One bus cycle: reads `controlword`, makes at most one transition,
    /// and returns the statusword.
    pub fn step(&mut self, controlword: u16) -> u16 {
        let command = Command::decode(controlword, self.previous_controlword);
        self.previous_controlword = controlword;
        use Command as C;
        use State as S;
        self.state = match (self.state, command) {
            (S::NotReadyToSwitchOn, _) => {
                if self.timer == 0 {
                    S::SwitchOnDisabled // 1
                } else {
                    self.timer -= 1;
                    S::NotReadyToSwitchOn
                }
            }
            (S::FaultReactionActive, _) => {
                if self.timer == 0 {
                    S::Fault // 14
                } else {
                    self.timer -= 1;
                    S::FaultReactionActive
                }
            }
            (S::Fault, C::FaultReset) if !self.fault_latched => {
                self.error_code = 0;
                S::SwitchOnDisabled // 15
            }
            (S::Fault, _) => S::Fault,
            (S::SwitchOnDisabled, C::Shutdown) => S::ReadyToSwitchOn, // 2
            (S::SwitchOnDisabled, _) => S::SwitchOnDisabled,
            (S::ReadyToSwitchOn, C::SwitchOn) => S::SwitchedOn, // 3
            (S::ReadyToSwitchOn, C::EnableOperation) => S::SwitchedOn, // 3, then 4
            (S::ReadyToSwitchOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled, // 7
            (S::ReadyToSwitchOn, _) => S::ReadyToSwitchOn,
            (S::SwitchedOn, C::EnableOperation) => S::OperationEnabled, // 4
            (S::SwitchedOn, C::Shutdown) => S::ReadyToSwitchOn,         // 6
            (S::SwitchedOn, C::DisableVoltage | C::QuickStop) => S::SwitchOnDisabled, // 10
            (S::SwitchedOn, _) => S::SwitchedOn,
            (S::OperationEnabled, C::SwitchOn) => S::SwitchedOn, // 5
            (S::OperationEnabled, C::Shutdown) => S::ReadyToSwitchOn, // 8
            (S::OperationEnabled, C::DisableVoltage) => S::SwitchOnDisabled, // 9
            (S::OperationEnabled, C::QuickStop) => S::QuickStopActive, // 11
            (S::OperationEnabled, _) => S::OperationEnabled,
            (S::QuickStopActive, C::DisableVoltage) => S::SwitchOnDisabled, // 12
            (S::QuickStopActive, C::EnableOperation) => S::OperationEnabled, // 16
            (S::QuickStopActive, _) => S::QuickStopActive,
        };
        let warning = if self.fault_latched && self.state == State::Fault {
            WARNING
        } else {
            0
        };
        self.state.statusword() | warning
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cia402::controlword::Command as C;

    fn drive_in(state: State) -> DriveModel {
        let mut d = DriveModel::new(0, 0);
        let path: &[C] = match state {
            State::NotReadyToSwitchOn => return DriveModel::new(5, 0),
            State::SwitchOnDisabled => &[C::DisableVoltage],
            State::ReadyToSwitchOn => &[C::DisableVoltage, C::Shutdown],
            State::SwitchedOn => &[C::DisableVoltage, C::Shutdown, C::SwitchOn],
            State::OperationEnabled => &[
                C::DisableVoltage,
                C::Shutdown,
                C::SwitchOn,
                C::EnableOperation,
            ],
            State::QuickStopActive => &[
                C::DisableVoltage,
                C::Shutdown,
                C::SwitchOn,
                C::EnableOperation,
                C::QuickStop,
            ],
            State::FaultReactionActive => {
                let mut d = DriveModel::new(0, 5);
                d.step(0);
                d.inject_fault(0x2310, false);
                return d;
            }
            State::Fault => {
                d.step(0);
                d.inject_fault(0x2310, false);
                d.step(0);
                return d;
            }
        };
        for c in path {
            d.step(c.controlword());
        }
        assert_eq!(d.state(), state);
        d
    }

    /// The transitions of the standard's state diagram, numbered as there.
    #[test]
    fn every_transition_of_the_state_diagram() {
        use State as S;
        let table: &[(S, C, S)] = &[
            (S::SwitchOnDisabled, C::Shutdown, S::ReadyToSwitchOn), // 2
            (S::ReadyToSwitchOn, C::SwitchOn, S::SwitchedOn),       // 3
            (S::SwitchedOn, C::EnableOperation, S::OperationEnabled), // 4
            (S::OperationEnabled, C::SwitchOn, S::SwitchedOn),      // 5
            (S::SwitchedOn, C::Shutdown, S::ReadyToSwitchOn),       // 6
            (S::ReadyToSwitchOn, C::DisableVoltage, S::SwitchOnDisabled), // 7
            (S::ReadyToSwitchOn, C::QuickStop, S::SwitchOnDisabled), // 7
            (S::OperationEnabled, C::Shutdown, S::ReadyToSwitchOn), // 8
            (S::OperationEnabled, C::DisableVoltage, S::SwitchOnDisabled), // 9
            (S::SwitchedOn, C::DisableVoltage, S::SwitchOnDisabled), // 10
            (S::SwitchedOn, C::QuickStop, S::SwitchOnDisabled),     // 10
            (S::OperationEnabled, C::QuickStop, S::QuickStopActive), // 11
            (S::QuickStopActive, C::DisableVoltage, S::SwitchOnDisabled), // 12
            (S::Fault, C::FaultReset, S::SwitchOnDisabled),         // 15
            (S::QuickStopActive, C::EnableOperation, S::OperationEnabled), // 16
            // No transition: a drive in Fault ignores enabling.
            (S::Fault, C::EnableOperation, S::Fault),
            (S::SwitchOnDisabled, C::EnableOperation, S::SwitchOnDisabled),
        ];
        for (from, command, to) in table {
            let mut d = drive_in(*from);
            let sw = d.step(command.controlword());
            assert_eq!(d.state(), *to, "{from:?} --{command:?}--> {:?}", d.state());
            assert_eq!(State::from_statusword(sw), Some(*to));
        }
    }

    #[test]
    fn initialisation_and_fault_reaction_are_timed_and_automatic() {
        let mut d = DriveModel::new(3, 2);
        for _ in 0..3 {
            d.step(C::EnableOperation.controlword());
            assert_eq!(d.state(), State::NotReadyToSwitchOn); // commands ignored
        }
        d.step(0);
        assert_eq!(d.state(), State::SwitchOnDisabled); // 1
        d.inject_fault(0x7500, false); // 13, from any state
        assert_eq!(d.state(), State::FaultReactionActive);
        assert_eq!(d.error_code(), 0x7500);
        d.step(C::FaultReset.controlword()); // ignored during the reaction
        d.step(0);
        d.step(0);
        assert_eq!(d.state(), State::Fault); // 14
        d.step(C::FaultReset.controlword());
        assert_eq!(d.state(), State::SwitchOnDisabled);
        assert_eq!(d.error_code(), 0);
    }

    #[test]
    fn a_persistent_fault_survives_resets_until_its_cause_is_gone() {
        let mut d = drive_in(State::OperationEnabled);
        d.inject_fault(0x8611, true);
        d.step(0);
        for _ in 0..3 {
            let sw = d.step(C::FaultReset.controlword());
            assert_eq!(State::from_statusword(sw), Some(State::Fault));
            assert_ne!(sw & WARNING, 0);
            d.step(0);
        }
        d.clear_fault();
        d.step(C::FaultReset.controlword());
        assert_eq!(d.state(), State::SwitchOnDisabled);
    }
}
