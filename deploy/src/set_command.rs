//! `etna-deploy set …`: run-time commands to a running graph, published
//! once on their topic (e.g. the tracking controller's mode on
//! `etna/obc/lbmpc_mode`).

use etna_contracts::{flags, lbmpc_mode, LbmpcModeCmd, Sample, SourceId};
use etna_runtime::ipc::{create_node, OutputPort};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// The tracking controller modes by name (`LbmpcStatus.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum LbmpcModeName {
    /// The NLC alone, Eq. (4.44).
    Nlc,
    /// NLC + linear MPC, Eq. (4.45).
    Mpc,
    /// LB-MPC, DNN predictions logged but not used (Drive 2).
    Open,
    /// LB-MPC with the DNN in the prediction model (Drive 3).
    Closed,
}

impl LbmpcModeName {
    /// The value of `LbmpcModeCmd.mode`.
    pub fn code(self) -> u32 {
        match self {
            Self::Nlc => lbmpc_mode::NLC,
            Self::Mpc => lbmpc_mode::MPC,
            Self::Open => lbmpc_mode::LBMPC_OPEN,
            Self::Closed => lbmpc_mode::LBMPC_CLOSED,
        }
    }
}

/// How long the publisher stays after sending, so that a subscriber at
/// the slowest OBC rate (10 Hz) has taken the sample before it goes away.
const LINGER: Duration = Duration::from_millis(500);

/// Publishes one mode command on `etna/obc/lbmpc_mode` (under the prefix of
/// `ETNA_IPC_PREFIX`, as the graph). Each command carries a sequence
/// number from the wall clock, so the node applies every new invocation once.
pub fn send_lbmpc_mode(mode: LbmpcModeName) -> Result<(), String> {
    let node = create_node("etna_deploy_set")?;
    let port = OutputPort::<LbmpcModeCmd>::new(&node, "etna/obc/lbmpc_mode")?;
    let mut cmd = LbmpcModeCmd::zeroed();
    cmd.header.flags = flags::VALID;
    cmd.header.source_id = SourceId::Deploy as u32;
    cmd.header.seq = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64);
    cmd.mode = mode.code();
    port.publish(&cmd)?;
    std::thread::sleep(LINGER);
    Ok(())
}
