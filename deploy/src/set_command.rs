//! `etna-deploy set …`: run-time commands to a running graph, published
//! once on their topic (e.g. the tracking controller's mode on
//! `etna/obc/lbmpc_mode`).

use etna_contracts::services::HAL_RESET;
use etna_contracts::{
    arm_control_mode, flags, lbmpc_mode, ArmModeCmd, HalResetCmd, Header, LbmpcModeCmd, Sample,
    SourceId,
};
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

/// A valid header of the operator (`SourceId::Deploy`) whose sequence
/// number is the wall clock in ns, so that every invocation is new to the
/// consumer, which applies each sequence number once.
fn operator_header(h: &mut Header) {
    h.flags = flags::VALID;
    h.source_id = SourceId::Deploy as u32;
    h.seq = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64);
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
    operator_header(&mut cmd.header);
    cmd.mode = mode.code();
    port.publish(&cmd)?;
    std::thread::sleep(LINGER);
    Ok(())
}

/// Publishes one fault reset on `etna/hal/reset` (under the prefix of
/// `ETNA_IPC_PREFIX`); the HAL applies each new sequence number once,
/// between two ticks.
pub fn send_hal_reset() -> Result<(), String> {
    let node = create_node("etna_deploy_set")?;
    let port = OutputPort::<HalResetCmd>::new(&node, HAL_RESET)?;
    let mut cmd = HalResetCmd::zeroed();
    operator_header(&mut cmd.header);
    port.publish(&cmd)?;
    std::thread::sleep(LINGER);
    Ok(())
}

/// The arm controller modes by name (`ArmStatus.mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ArmModeName {
    /// Joint hold: PD + gravity compensation at the pose of the switch.
    Hold,
    /// Joint-space tracking of `etna/obc/arm_reference`, Eq. (3.95).
    Gtc,
    /// Whole-body Cartesian impedance, §3.2.
    WholeBody,
    /// Whole-body tracking with implicit steering, §3.3.
    WholeBodyTracking,
}

impl ArmModeName {
    /// The value of `ArmModeCmd.mode`.
    pub fn code(self) -> u32 {
        match self {
            Self::Hold => arm_control_mode::HOLD,
            Self::Gtc => arm_control_mode::GTC,
            Self::WholeBody => arm_control_mode::WHOLE_BODY,
            Self::WholeBodyTracking => arm_control_mode::WHOLE_BODY_TRACKING,
        }
    }
}

/// Publishes one arm mode request on `etna/obc/arm_mode`. The arm loop
/// answers it once on `etna/rtc/arm_status` (applied, or refused with the
/// reason); the request id comes from the wall clock, so every invocation
/// is a new request.
pub fn send_arm_mode(mode: ArmModeName) -> Result<(), String> {
    let node = create_node("etna_deploy_set")?;
    let port = OutputPort::<ArmModeCmd>::new(&node, "etna/obc/arm_mode")?;
    let mut cmd = ArmModeCmd::zeroed();
    operator_header(&mut cmd.header);
    cmd.request_id = (cmd.header.seq as u32) | 1;
    cmd.mode = mode.code();
    port.publish(&cmd)?;
    std::thread::sleep(LINGER);
    Ok(())
}
