//! The states of the CiA402 drive state machine and the statusword
//! (0x6041) bit patterns that identify them.

/// Statusword bit 0: ready to switch on.
pub const READY_TO_SWITCH_ON: u16 = 1 << 0;
/// Statusword bit 1: switched on.
pub const SWITCHED_ON: u16 = 1 << 1;
/// Statusword bit 2: operation enabled.
pub const OPERATION_ENABLED: u16 = 1 << 2;
/// Statusword bit 3: fault.
pub const FAULT: u16 = 1 << 3;
/// Statusword bit 4: voltage enabled.
pub const VOLTAGE_ENABLED: u16 = 1 << 4;
/// Statusword bit 5: quick stop (active low: 0 while a quick stop runs).
pub const QUICK_STOP: u16 = 1 << 5;
/// Statusword bit 6: switch on disabled.
pub const SWITCH_ON_DISABLED: u16 = 1 << 6;
/// Statusword bit 7: warning.
pub const WARNING: u16 = 1 << 7;

/// A state of the drive state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    /// Initialising after power-up; no command is accepted.
    NotReadyToSwitchOn,
    /// Initialised, high voltage may be off; the drive waits for Shutdown.
    SwitchOnDisabled,
    /// Ready; the power stage is off.
    ReadyToSwitchOn,
    /// The power stage is on, no torque.
    SwitchedOn,
    /// The drive follows its setpoints.
    OperationEnabled,
    /// The drive brakes along its quick-stop ramp, then holds.
    QuickStopActive,
    /// A fault was detected; the drive runs its fault reaction.
    FaultReactionActive,
    /// The power stage is off after a fault; waits for Fault Reset.
    Fault,
}

impl State {
    /// Every state, in the order of the standard's state diagram.
    pub const ALL: [State; 8] = [
        State::NotReadyToSwitchOn,
        State::SwitchOnDisabled,
        State::ReadyToSwitchOn,
        State::SwitchedOn,
        State::OperationEnabled,
        State::QuickStopActive,
        State::FaultReactionActive,
        State::Fault,
    ];

    /// The state a statusword reports, from its bits 0–3, 5 and 6 (the
    /// standard's decoding table); `None` for a pattern that is none of
    /// them. The other bits (voltage, warning, manufacturer, target
    /// reached, …) are ignored.
    pub fn from_statusword(statusword: u16) -> Option<State> {
        let four = statusword & 0x4F;
        let five = statusword & 0x6F;
        match (four, five) {
            (0x00, _) => Some(State::NotReadyToSwitchOn),
            (0x40, _) => Some(State::SwitchOnDisabled),
            (_, 0x21) => Some(State::ReadyToSwitchOn),
            (_, 0x23) => Some(State::SwitchedOn),
            (_, 0x27) => Some(State::OperationEnabled),
            (_, 0x07) => Some(State::QuickStopActive),
            (0x0F, _) => Some(State::FaultReactionActive),
            (0x08, _) => Some(State::Fault),
            _ => None,
        }
    }

    /// The statusword bits 0–6 a drive in this state reports (voltage
    /// enabled set wherever the power stage may be live).
    pub fn statusword(self) -> u16 {
        match self {
            State::NotReadyToSwitchOn => 0,
            State::SwitchOnDisabled => SWITCH_ON_DISABLED,
            State::ReadyToSwitchOn => QUICK_STOP | READY_TO_SWITCH_ON,
            State::SwitchedOn => QUICK_STOP | VOLTAGE_ENABLED | SWITCHED_ON | READY_TO_SWITCH_ON,
            State::OperationEnabled => {
                QUICK_STOP | VOLTAGE_ENABLED | OPERATION_ENABLED | SWITCHED_ON | READY_TO_SWITCH_ON
            }
            State::QuickStopActive => {
                VOLTAGE_ENABLED | OPERATION_ENABLED | SWITCHED_ON | READY_TO_SWITCH_ON
            }
            State::FaultReactionActive => {
                VOLTAGE_ENABLED | FAULT | OPERATION_ENABLED | SWITCHED_ON | READY_TO_SWITCH_ON
            }
            State::Fault => FAULT,
        }
    }

    /// The drive applies torque to its axis (follows setpoints or brakes).
    pub fn powered(self) -> bool {
        matches!(
            self,
            State::OperationEnabled | State::QuickStopActive | State::FaultReactionActive
        )
    }

    /// A fault is pending (reaction running or waiting for reset).
    pub fn faulted(self) -> bool {
        matches!(self, State::FaultReactionActive | State::Fault)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_decodes_from_its_statusword_whatever_the_other_bits() {
        for s in State::ALL {
            let sw = s.statusword();
            assert_eq!(State::from_statusword(sw), Some(s), "{s:?}: {sw:#06x}");
            // Warning, remote, target reached, manufacturer bits 8–15; the
            // voltage bit is not part of the decoding either.
            for extra in [WARNING, 1 << 9, 1 << 10, 0xFF00, VOLTAGE_ENABLED] {
                let masked = if s == State::SwitchOnDisabled || s == State::NotReadyToSwitchOn {
                    // Bit 5 is "don't care" in these two states too.
                    sw | extra | QUICK_STOP
                } else {
                    sw | extra
                };
                assert_eq!(
                    State::from_statusword(masked),
                    Some(s),
                    "{s:?} + {extra:#06x}"
                );
            }
        }
    }

    #[test]
    fn patterns_outside_the_table_are_no_state() {
        // Operation enabled without switched on, and fault with switch on
        // disabled: not in the table.
        assert_eq!(State::from_statusword(OPERATION_ENABLED | QUICK_STOP), None);
        assert_eq!(State::from_statusword(FAULT | SWITCH_ON_DISABLED), None);
    }
}
