//! The EtherCAT State Machine of a SubDevice's application layer
//! (ETG.1000.6 §6.4.1, "ESM"): INIT, PRE-OP, SAFE-OP, OP (and BOOT, which
//! the drives do not support), requested through AL control (0x0120),
//! reported in AL status (0x0130) with the error indicator (bit 4) and AL
//! status code (0x0134) when a request is refused.

/// An ESM state (the values of AL status bits 0–3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlState {
    /// 1: INIT.
    Init,
    /// 2: PRE-OPERATIONAL, mailbox running.
    PreOp,
    /// 4: SAFE-OPERATIONAL, inputs valid, outputs in their safe state.
    SafeOp,
    /// 8: OPERATIONAL.
    Op,
}

impl AlState {
    /// The 4-bit code.
    pub fn code(self) -> u8 {
        match self {
            AlState::Init => 1,
            AlState::PreOp => 2,
            AlState::SafeOp => 4,
            AlState::Op => 8,
        }
    }
}

/// AL status codes (ETG.1000.6 Table 11) the emulator answers with.
pub mod status_code {
    /// No error.
    pub const NONE: u16 = 0x0000;
    /// Invalid requested state change.
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    /// Unknown requested state.
    pub const UNKNOWN_STATE: u16 = 0x0012;
    /// Bootstrap not supported.
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    /// Invalid mailbox configuration (PRE-OP).
    pub const INVALID_MAILBOX_CONFIG: u16 = 0x0016;
    /// Invalid output configuration.
    pub const INVALID_OUTPUT_CONFIG: u16 = 0x001D;
    /// Invalid input configuration.
    pub const INVALID_INPUT_CONFIG: u16 = 0x001E;
    /// Sync manager watchdog: the process data stopped coming.
    pub const SM_WATCHDOG: u16 = 0x001B;
}

/// What a state change needs from the configuration the MainDevice wrote:
/// the mailbox SyncManagers for PRE-OP, the process-data SyncManagers
/// (and their sizes) for SAFE-OP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Readiness {
    /// SM0 / SM1 are set up as the SII says.
    pub mailbox_ok: bool,
    /// SM2 carries the outputs with the mapped size.
    pub outputs_ok: bool,
    /// SM3 carries the inputs with the mapped size.
    pub inputs_ok: bool,
}

/// The ESM of one SubDevice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Esm {
    state: AlState,
    error: bool,
    code: u16,
}

impl Default for Esm {
    fn default() -> Self {
        Self::new()
    }
}

impl Esm {
    /// At power-up: INIT, no error.
    pub fn new() -> Self {
        Self {
            state: AlState::Init,
            error: false,
            code: status_code::NONE,
        }
    }

    /// The current state.
    pub fn state(&self) -> AlState {
        self.state
    }

    /// AL status (0x0130): state, bit 4 error indicator.
    pub fn status(&self) -> u16 {
        u16::from(self.state.code()) | if self.error { 0x10 } else { 0 }
    }

    /// AL status code (0x0134).
    pub fn code(&self) -> u16 {
        self.code
    }

    /// A write of AL control `control` (bits 0–3 the requested state, bit
    /// 4 error acknowledge). A request a SubDevice may not follow leaves
    /// the state, sets the error indicator and the code (ETG.1000.6
    /// §6.4.1.4, Table 9 transitions).
    pub fn request(&mut self, control: u16, ready: Readiness) {
        if control & 0x10 != 0 {
            self.error = false;
            self.code = status_code::NONE;
        }
        let target = match control & 0x0F {
            1 => AlState::Init,
            2 => AlState::PreOp,
            4 => AlState::SafeOp,
            8 => AlState::Op,
            3 => return self.refuse(status_code::BOOTSTRAP_NOT_SUPPORTED),
            _ => return self.refuse(status_code::UNKNOWN_STATE),
        };
        if self.error && target != AlState::Init && target != self.state {
            // With the error indicator set, only a lower state (or INIT)
            // is followed until the error is acknowledged.
            if target.code() > self.state.code() {
                return;
            }
        }
        use AlState as S;
        let next = match (self.state, target) {
            (a, b) if a == b => Ok(a),
            (_, S::Init) => Ok(S::Init),
            (S::Init, S::PreOp) => {
                if ready.mailbox_ok {
                    Ok(S::PreOp)
                } else {
                    Err(status_code::INVALID_MAILBOX_CONFIG)
                }
            }
            (S::PreOp, S::SafeOp) => {
                if !ready.outputs_ok {
                    Err(status_code::INVALID_OUTPUT_CONFIG)
                } else if !ready.inputs_ok {
                    Err(status_code::INVALID_INPUT_CONFIG)
                } else {
                    Ok(S::SafeOp)
                }
            }
            (S::SafeOp, S::Op) => Ok(S::Op),
            (S::SafeOp | S::Op, S::PreOp) | (S::Op, S::SafeOp) => Ok(target),
            _ => Err(status_code::INVALID_STATE_CHANGE),
        };
        match next {
            Ok(s) => self.state = s,
            Err(code) => self.refuse(code),
        }
    }

    /// Drops to SAFE-OP with an error (a local error, e.g. the process
    /// data watchdog, ETG.1000.6 §6.4.1.5).
    pub fn local_error(&mut self, code: u16) {
        if self.state == AlState::Op {
            self.state = AlState::SafeOp;
        }
        self.refuse(code);
    }

    fn refuse(&mut self, code: u16) {
        self.error = true;
        self.code = code;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const READY: Readiness = Readiness {
        mailbox_ok: true,
        outputs_ok: true,
        inputs_ok: true,
    };

    #[test]
    fn the_ordinary_bring_up_and_back() {
        let mut e = Esm::new();
        assert_eq!(e.status(), 0x01);
        for (req, st) in [
            (2, AlState::PreOp),
            (4, AlState::SafeOp),
            (8, AlState::Op),
            (4, AlState::SafeOp),
            (2, AlState::PreOp),
            (1, AlState::Init),
        ] {
            e.request(req, READY);
            assert_eq!(e.state(), st);
            assert_eq!(e.code(), 0);
        }
    }

    #[test]
    fn skipping_a_state_is_refused_with_0x0011_until_acknowledged() {
        let mut e = Esm::new();
        e.request(8, READY);
        assert_eq!(e.state(), AlState::Init);
        assert_eq!(e.status(), 0x11);
        assert_eq!(e.code(), status_code::INVALID_STATE_CHANGE);
        e.request(2, READY); // no acknowledge: the error stays, no step up
        assert_eq!(e.status(), 0x11);
        e.request(0x12, READY); // acknowledge and PRE-OP
        assert_eq!(e.status(), 0x02);
        assert_eq!(e.code(), 0);
        e.request(8, READY);
        assert_eq!(
            (e.state(), e.code()),
            (AlState::PreOp, status_code::INVALID_STATE_CHANGE)
        );
    }

    #[test]
    fn missing_configuration_is_refused_with_its_code() {
        let mut e = Esm::new();
        e.request(
            2,
            Readiness {
                mailbox_ok: false,
                ..READY
            },
        );
        assert_eq!(
            (e.state(), e.code()),
            (AlState::Init, status_code::INVALID_MAILBOX_CONFIG)
        );
        e.request(0x12, READY);
        e.request(
            4,
            Readiness {
                outputs_ok: false,
                ..READY
            },
        );
        assert_eq!(e.code(), status_code::INVALID_OUTPUT_CONFIG);
        e.request(
            0x14,
            Readiness {
                inputs_ok: false,
                ..READY
            },
        );
        assert_eq!(e.code(), status_code::INVALID_INPUT_CONFIG);
        e.request(0x14, READY);
        assert_eq!(e.status(), 0x04);
        e.request(3, READY);
        assert_eq!(e.code(), status_code::BOOTSTRAP_NOT_SUPPORTED);
        e.request(0x17, READY);
        assert_eq!(e.code(), status_code::UNKNOWN_STATE);
        e.request(0x11, READY);
        assert_eq!(e.status(), 0x01);
    }
}
