//! `etna-deploy set …`: run-time commands to a running graph, published
//! once on their topic (e.g. the tracking controller's mode on
//! `etna/obc/lbmpc_mode`).

use etna_contracts::services::HAL_RESET;
use etna_contracts::{
    arm_control_mode, flags, lbmpc_mode, ArmModeCmd, HalResetCmd, Header, LbmpcModeCmd, Sample,
    SourceId,
};
use etna_runtime::ipc::{self, create_node, IpcNode, OutputPort, ZeroCopySend};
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

/// The iceoryx2 node `etna deploy set` publishes from, under the prefix of
/// `ETNA_IPC_PREFIX`, as the graph's processes.
pub fn operator_node() -> Result<IpcNode, String> {
    create_node("etna_deploy_set")
}

/// Publishes `cmd` once on `service` and stays [`LINGER`]; returns the
/// number of subscribers it reached. The services keep no history, so a
/// command nobody subscribed to is lost: that is an error naming the
/// service and the prefix, not a silent success.
fn publish_once<T: Sample + ZeroCopySend>(
    node: &IpcNode,
    service: &str,
    cmd: &T,
) -> Result<usize, String> {
    let port = OutputPort::<T>::new(node, service)?;
    let recipients = port.publish(cmd)?;
    if recipients == 0 {
        return Err(ipc::no_subscriber(node, service));
    }
    std::thread::sleep(LINGER);
    Ok(recipients)
}

/// Publishes one mode command on `etna/obc/lbmpc_mode` from `node`; returns
/// how many subscribers it reached (an error if none). Each command carries
/// a sequence number from the wall clock, so the node applies every new
/// invocation once.
pub fn send_lbmpc_mode(node: &IpcNode, mode: LbmpcModeName) -> Result<usize, String> {
    let mut cmd = LbmpcModeCmd::zeroed();
    operator_header(&mut cmd.header);
    cmd.mode = mode.code();
    publish_once(node, "etna/obc/lbmpc_mode", &cmd)
}

/// Publishes one fault reset on `etna/hal/reset` from `node`; returns how
/// many subscribers it reached (an error if none). The HAL applies each new
/// sequence number once, between two ticks.
pub fn send_hal_reset(node: &IpcNode) -> Result<usize, String> {
    let mut cmd = HalResetCmd::zeroed();
    operator_header(&mut cmd.header);
    publish_once(node, HAL_RESET, &cmd)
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

/// Publishes one arm mode request on `etna/obc/arm_mode` from `node`;
/// returns how many subscribers it reached (an error if none). The arm loop
/// answers it once on `etna/rtc/arm_status` (applied, or refused with the
/// reason); the request id comes from the wall clock, so every invocation
/// is a new request.
pub fn send_arm_mode(node: &IpcNode, mode: ArmModeName) -> Result<usize, String> {
    let mut cmd = ArmModeCmd::zeroed();
    operator_header(&mut cmd.header);
    cmd.request_id = (cmd.header.seq as u32) | 1;
    cmd.mode = mode.code();
    publish_once(node, "etna/obc/arm_mode", &cmd)
}
