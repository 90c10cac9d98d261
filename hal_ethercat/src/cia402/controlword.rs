//! The device-control commands of the CiA402 controlword (0x6040) and how
//! a drive reads them.

/// Controlword bit 0: switch on.
pub const SWITCH_ON: u16 = 1 << 0;
/// Controlword bit 1: enable voltage.
pub const ENABLE_VOLTAGE: u16 = 1 << 1;
/// Controlword bit 2: quick stop (active low).
pub const QUICK_STOP: u16 = 1 << 2;
/// Controlword bit 3: enable operation.
pub const ENABLE_OPERATION: u16 = 1 << 3;
/// Controlword bit 7: fault reset (acts on the rising edge).
pub const FAULT_RESET: u16 = 1 << 7;

/// A device-control command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Command {
    /// To Ready to switch on (transitions 2, 6, 8).
    Shutdown,
    /// To Switched on (transition 3); also Disable operation (transition 5).
    SwitchOn,
    /// To Operation enabled (transitions 4, 16).
    EnableOperation,
    /// To Switch on disabled (transitions 7, 9, 10, 12).
    DisableVoltage,
    /// To Quick stop active from Operation enabled (transition 11), to
    /// Switch on disabled from Ready / Switched on (transitions 7, 10).
    QuickStop,
    /// Fault → Switch on disabled (transition 15), on the rising edge of bit 7.
    FaultReset,
}

impl Command {
    /// The controlword that sends this command (bits 0–3 and 7; the
    /// operation-mode bits 4–6, 8 are the caller's).
    pub fn controlword(self) -> u16 {
        match self {
            Command::Shutdown => QUICK_STOP | ENABLE_VOLTAGE,
            Command::SwitchOn => QUICK_STOP | ENABLE_VOLTAGE | SWITCH_ON,
            Command::EnableOperation => ENABLE_OPERATION | QUICK_STOP | ENABLE_VOLTAGE | SWITCH_ON,
            Command::DisableVoltage => 0,
            Command::QuickStop => ENABLE_VOLTAGE,
            Command::FaultReset => FAULT_RESET,
        }
    }

    /// The command a drive reads from `controlword`, given the one of the
    /// previous cycle (fault reset acts on the rising edge of bit 7), by
    /// the standard's decoding table. Fault reset wins over the others.
    pub fn decode(controlword: u16, previous: u16) -> Command {
        if controlword & FAULT_RESET != 0 && previous & FAULT_RESET == 0 {
            return Command::FaultReset;
        }
        let cw = controlword & 0x0F;
        if cw & ENABLE_VOLTAGE == 0 {
            Command::DisableVoltage
        } else if cw & QUICK_STOP == 0 {
            Command::QuickStop
        } else if cw & SWITCH_ON == 0 {
            Command::Shutdown
        } else if cw & ENABLE_OPERATION == 0 {
            Command::SwitchOn
        } else {
            Command::EnableOperation
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_command_decodes_from_its_controlword() {
        for c in [
            Command::Shutdown,
            Command::SwitchOn,
            Command::EnableOperation,
            Command::DisableVoltage,
            Command::QuickStop,
        ] {
            assert_eq!(Command::decode(c.controlword(), 0), c);
            // The operation-mode-specific bits 4–6 and halt (8) do not matter.
            assert_eq!(Command::decode(c.controlword() | 0x0170, 0), c);
        }
        assert_eq!(Command::decode(FAULT_RESET, 0), Command::FaultReset);
    }

    #[test]
    fn fault_reset_acts_on_the_rising_edge_only() {
        assert_eq!(Command::decode(FAULT_RESET, 0), Command::FaultReset);
        // Held high: no second reset; the rest of the word decodes.
        assert_eq!(
            Command::decode(FAULT_RESET, FAULT_RESET),
            Command::DisableVoltage
        );
    }
}
