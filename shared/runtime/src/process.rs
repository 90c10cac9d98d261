//! What every etna process sets up once (signal handling, real-time
//! scheduling) and what each node it hosts owns: its iceoryx2 node, input
//! and output ports, publisher sequences, loop statistics and diagnostics.

use crate::bus::{Outbox, Sequences, Stamp, TopicSet};
use crate::cli::CommonArgs;
use crate::clock::ClockMode;
use crate::diagnostics::DiagPublisher;
use crate::ipc::{self, InputPorts, InputQueue, IpcListener, IpcNode, OutputPorts};
use crate::loop_stats::LoopStats;
use crate::node::Node;
use crate::realtime_setup::{self, RtGranted};
use crate::shutdown::ShutdownFlag;
use etna_contracts::SourceId;
use std::time::Duration;

/// Longest single blocking wait, so that signals are noticed promptly.
pub(crate) const WAIT_SLICE: Duration = Duration::from_millis(50);

/// How a process run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exit {
    /// Stopped by SIGINT/SIGTERM or because the node finished.
    Clean,
    /// Gave up (stall, lost HAL); the message says why.
    Failed(String),
}

/// Maps a run's end to the process exit code (0 clean, 1 failed), printing why.
pub fn exit_code(process: &str, exit: Exit) -> std::process::ExitCode {
    match exit {
        Exit::Clean => std::process::ExitCode::SUCCESS,
        Exit::Failed(reason) => {
            eprintln!("{process}: error: {reason}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// What a process sets up once, whatever number of nodes it hosts.
pub(crate) struct ProcessSetup {
    pub rt: RtGranted,
    pub shutdown: ShutdownFlag,
}

impl ProcessSetup {
    pub fn new(process: &str, args: &CommonArgs) -> Result<Self, String> {
        let shutdown =
            ShutdownFlag::install().map_err(|e| format!("cannot install signal handlers: {e}"))?;
        let rt = realtime_setup::apply(process, &args.rt_request());
        Ok(Self { rt, shutdown })
    }
}

/// One node's ports, statistics and diagnostics inside a process.
pub(crate) struct HostedPorts {
    pub name: &'static str,
    pub source: SourceId,
    pub node: IpcNode,
    pub inputs: InputPorts,
    pub outputs: OutputPorts,
    pub diag: DiagPublisher,
    pub stats: LoopStats,
    sequences: Sequences,
}

impl HostedPorts {
    /// Subscribes to the node's declared inputs plus `extra_inputs` with the
    /// queue its clock needs ([`InputQueue::for_clock`]: newest-only in
    /// realtime, the deep held-back queue in lockstep), and opens its outputs
    /// and diagnostics.
    pub fn new(
        node: &dyn Node,
        extra_inputs: TopicSet,
        rt: RtGranted,
        clock: ClockMode,
    ) -> Result<Self, String> {
        let iox = ipc::create_node(node.name())?;
        let mut input_topics = node.inputs();
        for t in extra_inputs.iter() {
            input_topics = input_topics.with(t);
        }
        let inputs = InputPorts::with_queue(&iox, input_topics, InputQueue::for_clock(clock))?;
        let outputs = OutputPorts::new(&iox, node.outputs())?;
        let diag = DiagPublisher::new(&iox, node.name(), node.source(), rt)?;
        Ok(Self {
            name: node.name(),
            source: node.source(),
            node: iox,
            inputs,
            outputs,
            diag,
            stats: LoopStats::default(),
            sequences: Sequences::default(),
        })
    }

    /// Stamps and publishes one step's outputs, then clears them.
    pub fn publish_step(&mut self, out: &mut Outbox, stamp: &Stamp) -> Result<(), String> {
        out.stamp(stamp, &mut self.sequences);
        let r = self.outputs.publish(out);
        out.clear();
        r
    }

    /// Diagnostics (see [`DiagPublisher::maybe_publish`]); a refused input
    /// is reported along with them.
    pub fn maybe_publish_diag(&mut self, node: &dyn Node, tick: u64, force: bool) {
        let faults = node.faults() + self.inputs.faults();
        self.diag.set_foreign_samples(self.inputs.foreign());
        self.diag
            .set_test_hook_drops(self.outputs.dropped_by_test_hook());
        if !self
            .diag
            .maybe_publish(&self.stats, faults, &node.counters(), tick, force)
        {
            return;
        }
        if let Some((topic, why)) = self.inputs.take_last_foreign() {
            eprintln!(
                "{}: dropped {} foreign samples on command services so far; last on {}: {why}",
                self.name,
                self.inputs.foreign(),
                topic.service_name()
            );
        }
        if let Some((topic, err)) = self.inputs.take_last_error() {
            eprintln!(
                "{}: refused input on {}: {err}",
                self.name,
                topic.service_name()
            );
        }
    }
}

/// Waits up to `timeout` for an event; `true` if one came.
pub(crate) fn wait_event(listener: &IpcListener, timeout: Duration) -> bool {
    listener
        .timed_wait(|_| {}, timeout)
        .map(|n| n > 0)
        .unwrap_or(false)
}
