//! Per-loop timing statistics: wake-up lateness, compute time, overruns and
//! (HAL) end-to-end latency, summarised into an [`etna_contracts::Diag`].

use crate::counters::NamedCounters;
use crate::percentile;
use crate::realtime_setup::RtGranted;
use etna_contracts::samples::diag::{hist_bin, HIST_BINS};
use etna_contracts::{flags, Diag, FixedName, Sample};
use hdrhistogram::Histogram;

/// One distribution: an exact HdrHistogram plus the coarse logarithmic bins
/// the diagnostics sample carries.
#[derive(Debug, Clone)]
pub struct Distribution {
    hist: Histogram<u64>,
    bins: [u64; HIST_BINS],
}

impl Default for Distribution {
    fn default() -> Self {
        Self {
            // Allocated once here.
            hist: percentile::new_histogram(),
            bins: [0; HIST_BINS],
        }
    }
}

impl Distribution {
    /// Records one duration in ns.
    pub fn record(&mut self, ns: u64) {
        let _ = self.hist.record(ns.max(1));
        self.bins[hist_bin(ns as f64)] += 1;
    }

    /// Number of recorded values.
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// p50, p99, p99.9 and max in ns (zeros if empty; [`percentile`]).
    pub fn summary(&self) -> [u64; 4] {
        percentile::summary(&self.hist)
    }

    /// The logarithmic bins.
    pub fn bins(&self) -> &[u64; HIST_BINS] {
        &self.bins
    }
}

/// Statistics of one cyclic loop.
#[derive(Debug, Clone, Default)]
pub struct LoopStats {
    /// Cycles executed.
    pub cycles: u64,
    /// Cycles whose compute ended after the deadline.
    pub overruns: u64,
    /// Wake-up lateness (actual wake − planned release).
    pub lateness: Distribution,
    /// Compute time per cycle.
    pub compute: Distribution,
    /// End-to-end latency (HAL: state stamp → all RTC commands back).
    pub e2e: Distribution,
}

impl LoopStats {
    /// Records one cycle.
    pub fn record_cycle(&mut self, lateness_ns: Option<u64>, compute_ns: u64, deadline_ns: u64) {
        self.cycles += 1;
        if let Some(l) = lateness_ns {
            self.lateness.record(l);
        }
        self.compute.record(compute_ns);
        if lateness_ns.unwrap_or(0) + compute_ns > deadline_ns {
            self.overruns += 1;
        }
    }

    /// The diagnostics sample for `process`.
    pub fn to_diag(
        &self,
        process: &str,
        rt: &RtGranted,
        faults: u64,
        counters: &NamedCounters,
    ) -> Diag {
        let mut d = Diag::zeroed();
        d.header.flags = flags::VALID;
        d.process = FixedName::new(process);
        d.cycles = self.cycles;
        d.overruns = self.overruns;
        d.faults = faults;
        d.lateness_ns = self.lateness.summary();
        d.compute_ns = self.compute.summary();
        d.e2e_ns = self.e2e.summary();
        d.e2e_count = self.e2e.count();
        d.sched_policy = u32::from(rt.fifo_priority.is_some());
        d.priority = rt.fifo_priority.map(i32::from).unwrap_or(0);
        d.cpu = rt.cpu.map(|c| c as i32).unwrap_or(-1);
        d.mlocked = u32::from(rt.mlocked);
        counters.write_into(&mut d);
        d.lateness_hist = *self.lateness.bins();
        d.compute_hist = *self.compute.bins();
        d.e2e_hist = *self.e2e.bins();
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_and_overruns_follow_the_recorded_values() {
        let mut s = LoopStats::default();
        for i in 1..=1000u64 {
            s.record_cycle(Some(i * 900), 10_000, 1_000_000);
        }
        s.record_cycle(Some(2_000_000), 10_000, 1_000_000);
        let d = s.to_diag("x", &RtGranted::default(), 3, &NamedCounters::EMPTY);
        assert_eq!(d.cycles, 1001);
        assert_eq!(d.overruns, 1);
        // p50 of 0.9..900 µs is ~450 µs (HdrHistogram, 3 significant digits).
        assert!(
            (d.lateness_ns[0] as f64 - 450_000.0).abs() < 2_500.0,
            "{:?}",
            d.lateness_ns
        );
        assert!(d.lateness_ns[3] >= 2_000_000);
        assert_eq!(d.lateness_hist.iter().sum::<u64>(), 1001);
        assert_eq!(d.faults, 3);
        assert_eq!(d.process.as_str(), "x");
    }
}
