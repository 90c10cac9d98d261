//! Diagnostics (`etna/diag/<process>`) and the lockstep handshake (`etna/sync/ack`).

use crate::field::FixedName;
use crate::sample;
use crate::sample::RangeCheck;
use iceoryx2::prelude::ZeroCopySend;

/// Number of logarithmic histogram bins in [`Diag`].
pub const HIST_BINS: usize = 48;
/// Lower edge of bin 1, ns; bin 0 holds everything below it.
pub const HIST_MIN_NS: f64 = 1_000.0;
/// Upper edge of the last finite bin, ns; the last bin holds everything above.
pub const HIST_MAX_NS: f64 = 100_000_000.0;

/// Bin index of a duration in the logarithmic histograms of [`Diag`].
pub fn hist_bin(ns: f64) -> usize {
    if ns < HIST_MIN_NS {
        return 0;
    }
    let decades = (HIST_MAX_NS / HIST_MIN_NS).log10();
    let x = (ns / HIST_MIN_NS).log10() / decades * (HIST_BINS - 2) as f64;
    (1 + x.floor() as usize).min(HIST_BINS - 1)
}

/// Lower edge in ns of histogram bin `i` (0 for the first bin).
pub fn hist_bin_lower_ns(i: usize) -> f64 {
    if i == 0 {
        return 0.0;
    }
    let decades = (HIST_MAX_NS / HIST_MIN_NS).log10();
    HIST_MIN_NS * 10f64.powf((i - 1) as f64 / (HIST_BINS - 2) as f64 * decades)
}

sample! {
    /// Timing summary of one cyclic process since its start, published every second.
    pub struct Diag = "etna.Diag", size 1704 {
        /// Process name.
        process: FixedName => "",
        /// Cycles executed.
        cycles: u64 => "",
        /// Cycles whose compute ended after the deadline.
        overruns: u64 => "",
        /// Faults counted (bad inputs, stale inputs, solver fallbacks).
        faults: u64 => "",
        /// Command samples dropped because another publisher than the
        /// service's producer sent them (`services::command_producers`).
        foreign_samples: u64 => "",
        /// Samples this process' publishers dropped under the test hook
        /// `ETNA_TEST_DROP` (`etna_runtime::sample_drop`); 0 in operation.
        test_hook_drops: u64 => "",
        /// Wake-up lateness p50, p99, p99.9, max.
        lateness_ns: [u64; 4] => "ns",
        /// Compute time p50, p99, p99.9, max.
        compute_ns: [u64; 4] => "ns",
        /// HAL only: state stamp → command arrival p50, p99, p99.9, max.
        e2e_ns: [u64; 4] => "ns",
        /// Number of end-to-end latency samples.
        e2e_count: u64 => "",
        /// Scheduling policy granted (0 SCHED_OTHER, 1 SCHED_FIFO).
        sched_policy: u32 => "",
        /// Real-time priority granted.
        priority: i32 => "",
        /// CPU pinned to, −1 if none.
        cpu: i32 => "",
        /// 1 if mlockall succeeded.
        mlocked: u32 => "",
        /// Names of the process-specific counters (empty: slot unused).
        counter_names: [FixedName; 8] => "",
        /// Values of the process-specific counters, beside their names.
        counters: [u64; 8] => "",
        /// Wake-up lateness histogram (logarithmic bins, see `hist_bin`).
        lateness_hist: [u64; HIST_BINS] => "",
        /// Compute time histogram.
        compute_hist: [u64; HIST_BINS] => "",
        /// End-to-end latency histogram (HAL only).
        e2e_hist: [u64; HIST_BINS] => "",
    }
}

sample! {
    /// Lockstep handshake: a participant has published everything due at `tick`.
    pub struct LockstepAck = "etna.LockstepAck", size 56 {
        /// Participant (its source id).
        participant: u32 => "",
        /// Step period of the participant in ticks (the HAL waits for it on due ticks).
        period_ticks: u32 => "",
        /// The tick completed, or `HELLO` when the participant announces itself.
        completed_tick: u64 => "",
    }
}

/// [`LockstepAck::completed_tick`] of the announcement sent before tick 0.
pub const HELLO: u64 = u64::MAX;

impl RangeCheck for Diag {}
impl RangeCheck for LockstepAck {}
