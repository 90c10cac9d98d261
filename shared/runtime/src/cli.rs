//! Command-line options every etna process accepts.

use crate::clock::ClockMode;
use crate::realtime_setup::RtRequest;
use std::path::PathBuf;

/// Options common to every etna process (flatten into the process' own clap struct).
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// Clock of the graph: realtime or lockstep.
    #[arg(long, default_value = "realtime")]
    pub clock: ClockMode,
    /// Scenario file configuring every node (the default figure-eight scenario otherwise).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// CPU to pin to.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (1–99).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    pub priority: Option<u8>,
    /// Do not lock memory with mlockall.
    #[arg(long)]
    pub no_mlock: bool,
    /// Seconds without a HAL tick (lockstep) or without progress before the process gives up.
    #[arg(long, default_value_t = 30.0)]
    pub stall_timeout_s: f64,
}

impl CommonArgs {
    /// The real-time request these options describe.
    pub fn rt_request(&self) -> RtRequest {
        RtRequest {
            priority: self.priority,
            cpu: self.cpu,
            mlock: !self.no_mlock,
        }
    }
}
