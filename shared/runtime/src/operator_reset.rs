//! The operator's fault reset of the HAL (`etna/hal/reset`, sent by
//! `etna-deploy set hal-reset`), taken in by the HAL host between two
//! ticks of a realtime run: a lockstep run takes no operator command, so
//! that it stays a function of its inputs.

use crate::ipc::{self, IpcNode, Sub};
use etna_contracts::services::HAL_RESET;
use etna_contracts::{HalResetCmd, Sample, SourceId};

/// The reset commands of the operator, each applied once.
pub struct ResetIntake {
    sub: Sub<HalResetCmd>,
    last_seq: Option<u64>,
    ignored: u64,
}

impl ResetIntake {
    /// Subscribes to [`HAL_RESET`] on `node`.
    pub fn new(node: &IpcNode) -> Result<Self, String> {
        Ok(Self {
            sub: ipc::subscriber::<HalResetCmd>(node, HAL_RESET)?,
            last_seq: None,
            ignored: 0,
        })
    }

    /// `true` if a reset command of the operator came since the last call
    /// with a sequence number newer than the last one applied. Invalid
    /// samples and samples of any other source are ignored and counted:
    /// only etna-deploy (`SourceId::Deploy`) may reset the hardware.
    pub fn take(&mut self) -> bool {
        let mut reset = false;
        while let Ok(Some(s)) = self.sub.receive() {
            let cmd: &HalResetCmd = s.payload();
            if cmd.validate().is_err() || cmd.header.source_id != SourceId::Deploy as u32 {
                self.ignored += 1;
                continue;
            }
            if self.last_seq.is_none_or(|last| cmd.header.seq > last) {
                self.last_seq = Some(cmd.header.seq);
                reset = true;
            }
        }
        reset
    }

    /// Reset samples ignored so far (invalid, or not the operator's).
    pub fn ignored(&self) -> u64 {
        self.ignored
    }
}
