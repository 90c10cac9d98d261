//! The diagnostics publisher of a process (`etna/diag/<name>`): once per
//! second of wall time, the loop statistics, the faults and the node's named
//! counters. Node hosts, the HAL host and the recorder publish through it.

use crate::clock::monotonic_ns;
use crate::counters::NamedCounters;
use crate::ipc::{self, IpcNode, Pub};
use crate::loop_stats::LoopStats;
use crate::realtime_setup::RtGranted;
use etna_contracts::services::diag_service;
use etna_contracts::{Diag, SourceId};

/// Diagnostics are published once per second of wall time.
pub const DIAG_PERIOD_NS: u64 = 1_000_000_000;

/// Publishes one process' (or hosted node's) diagnostics.
pub struct DiagPublisher {
    name: &'static str,
    source: SourceId,
    rt: RtGranted,
    publisher: Pub<Diag>,
    seq: u64,
    last_ns: u64,
    foreign: u64,
    test_hook_drops: u64,
}

impl DiagPublisher {
    /// Opens `etna/diag/<name>` on `node`.
    pub fn new(
        node: &IpcNode,
        name: &'static str,
        source: SourceId,
        rt: RtGranted,
    ) -> Result<Self, String> {
        Ok(Self {
            name,
            source,
            rt,
            publisher: ipc::publisher::<Diag>(node, &diag_service(name))?,
            seq: 0,
            last_ns: monotonic_ns(),
            foreign: 0,
            test_hook_drops: 0,
        })
    }

    /// Sets the command samples dropped as foreign so far
    /// (`Diag::foreign_samples` of the following publications).
    pub fn set_foreign_samples(&mut self, total: u64) {
        self.foreign = total;
    }

    /// Sets the samples dropped by the test hook so far
    /// (`Diag::test_hook_drops`, [`crate::sample_drop`]).
    pub fn set_test_hook_drops(&mut self, total: u64) {
        self.test_hook_drops = total;
    }

    /// Publishes if a [`DIAG_PERIOD_NS`] passed since the last one, or if `force`.
    /// Returns whether it published.
    pub fn maybe_publish(
        &mut self,
        stats: &LoopStats,
        faults: u64,
        counters: &NamedCounters,
        tick: u64,
        force: bool,
    ) -> bool {
        let now = monotonic_ns();
        if !force && now.saturating_sub(self.last_ns) < DIAG_PERIOD_NS {
            return false;
        }
        self.last_ns = now;
        self.seq += 1;
        let mut d = stats.to_diag(self.name, &self.rt, faults, counters);
        d.foreign_samples = self.foreign;
        d.test_hook_drops = self.test_hook_drops;
        d.header.seq = self.seq;
        d.header.tick = tick;
        d.header.stamp_ns = now;
        d.header.source_id = self.source as u32;
        // A lost diagnostics sample is replaced by the next one.
        let _ = ipc::send(&self.publisher, d);
        true
    }
}
