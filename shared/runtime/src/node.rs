//! The node abstraction: a functional core with declared inputs, outputs and
//! rate. The same node runs inside its own process (see [`crate::node_host`],
//! [`crate::hal_host`]) or composed with others in one process
//! ([`crate::in_process`]); both deliver it only the inputs it declares.

use crate::bus::{Bus, Outbox, Topic, TopicSet};
use crate::clock::ClockMode;
use crate::counters::NamedCounters;
use crate::watchdog::Watchdog;
use etna_contracts::SourceId;

/// Which side of the RTC/OBC split a node lives on (§2.1.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// The hardware abstraction (clock master).
    Hal,
    /// Real-time computer: woken by the HAL's tick event, 1 kHz.
    Rtc,
    /// On-board computer: runs at its own rate.
    Obc,
}

/// Time information of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepContext {
    /// HAL tick of the step.
    pub tick: u64,
    /// Current time in ns on the graph's clock (simulated in lockstep).
    pub now_ns: u64,
    /// The clock the graph runs on.
    pub clock: ClockMode,
}

/// A functional core wrapped with its I/O declaration.
///
/// `step` must not do IO or allocate; it reads the bus and writes outputs.
pub trait Node: Send {
    /// Process name (graphs, diagnostics).
    fn name(&self) -> &'static str;
    /// Source id written into every output header.
    fn source(&self) -> SourceId;
    /// RTC, OBC or HAL.
    fn side(&self) -> Side;
    /// Topics the node reads. Only these (and `platform_state`, which
    /// carries the tick) reach its bus, in a process and in process alike.
    fn inputs(&self) -> TopicSet;
    /// Topics the node writes.
    fn outputs(&self) -> TopicSet;
    /// Step period in HAL ticks (1 = 1 kHz).
    fn period_ticks(&self) -> u64;
    /// Period in ticks at which it publishes `topic` (one of its outputs);
    /// the step period unless the node publishes that output less often.
    fn publish_period_ticks(&self, _topic: Topic) -> u64 {
        self.period_ticks()
    }
    /// The age bounds it applies to its inputs (checked against the
    /// producers' periods when a graph is loaded, [`crate::watchdog::check`]).
    fn watchdogs(&self) -> Vec<Watchdog> {
        Vec::new()
    }
    /// One step at `ctx.tick`.
    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox);
    /// Outputs to send once when the process stops (zero torque, hold).
    fn safe_outputs(&mut self, _ctx: &StepContext, _bus: &Bus, _out: &mut Outbox) {}
    /// Faults counted so far (bad or stale inputs, fallbacks).
    fn faults(&self) -> u64 {
        0
    }
    /// Node-specific counters for the diagnostics, by name (a node declares
    /// them as a struct with [`named_counters!`](crate::named_counters)).
    fn counters(&self) -> NamedCounters {
        NamedCounters::EMPTY
    }
    /// `true` once the node has finished its job (e.g. the HAL after its duration).
    fn finished(&self) -> bool {
        false
    }
    /// The operator's fault reset (`etna/hal/reset`, HAL nodes only): what
    /// was done, or why nothing could be. Called between steps, not in one.
    fn reset_faults(&mut self) -> Result<&'static str, String> {
        Err(format!("{} has no fault reset", self.name()))
    }
}
