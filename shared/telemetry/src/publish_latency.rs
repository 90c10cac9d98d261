//! Publish → record latency per channel of a recording whose log times are
//! receive times: MCAP log time (when the recorder took the message off the
//! bus) − publish time (the message's stamp, taken by its publisher), both
//! on CLOCK_MONOTONIC. On one machine that clock is shared; across
//! computers the difference is a latency only while their clocks are
//! synchronised (PTP), and a negative minimum says they are not.
//!
//! Percentiles are the project's nearest rank (`etna_runtime::percentile`):
//! the q-quantile of N values is the ⌈q·N⌉-th smallest, here exact (the
//! values are kept and sorted, not binned into a histogram).

use crate::mcap_reader::Recording;
use std::collections::{BTreeMap, HashMap};

/// Publish → record latency of one channel, ns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LatencySummary {
    /// Messages measured.
    pub count: u64,
    /// Smallest latency (negative: the publisher's clock is ahead of the
    /// recorder's).
    pub min_ns: i64,
    /// Median.
    pub p50_ns: i64,
    /// 99th percentile.
    pub p99_ns: i64,
    /// Largest latency.
    pub max_ns: i64,
}

/// The ⌈num/den · n⌉-th smallest of `sorted` (n ≥ 1), in integers so that
/// 0.99 · 100 is exactly rank 99.
fn nearest_rank(sorted: &[i64], num: usize, den: usize) -> i64 {
    let rank = (num * sorted.len()).div_ceil(den).max(1);
    sorted[rank - 1]
}

impl LatencySummary {
    /// The summary of `latencies_ns` (sorted in place); `None` if empty.
    pub fn of(latencies_ns: &mut [i64]) -> Option<Self> {
        latencies_ns.sort_unstable();
        let (&min_ns, &max_ns) = (latencies_ns.first()?, latencies_ns.last()?);
        Some(Self {
            count: latencies_ns.len() as u64,
            min_ns,
            p50_ns: nearest_rank(latencies_ns, 1, 2),
            p99_ns: nearest_rank(latencies_ns, 99, 100),
            max_ns,
        })
    }
}

/// log − publish time of every message of `recording` on a channel for
/// which `keep(topic)` holds, summarised per channel.
pub fn publish_to_log_latencies(
    recording: &Recording,
    keep: impl Fn(&str) -> bool,
) -> BTreeMap<String, LatencySummary> {
    let mut per_topic: HashMap<&str, Vec<i64>> = HashMap::new();
    for m in &recording.messages {
        if !keep(&m.topic) {
            continue;
        }
        // Both are CLOCK_MONOTONIC ns, far below i64::MAX (292 years).
        let latency = m.log_time_ns as i64 - m.publish_time_ns as i64;
        per_topic.entry(&m.topic).or_default().push(latency);
    }
    per_topic
        .into_iter()
        .filter_map(|(topic, mut v)| Some((topic.to_string(), LatencySummary::of(&mut v)?)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_reader::read_recording;
    use crate::mcap_writer::McapRecorder;

    #[test]
    fn percentiles_are_the_nearest_rank_of_the_exact_values() {
        // 10 values: p50 → 5th smallest, p99 → ⌈9.9⌉ = 10th.
        let mut v = vec![70, 10, 30, 20, 50, 40, 90, 60, 100, 80];
        let s = LatencySummary::of(&mut v).unwrap();
        assert_eq!(
            (s.count, s.min_ns, s.p50_ns, s.p99_ns, s.max_ns),
            (10, 10, 50, 100, 100)
        );
        // 200 values 1..=200: p50 → 100th (100), p99 → 198th (198).
        let mut v: Vec<i64> = (1..=200).rev().collect();
        let s = LatencySummary::of(&mut v).unwrap();
        assert_eq!((s.p50_ns, s.p99_ns, s.max_ns), (100, 198, 200));
        // One value is every percentile; a negative one is kept as it is.
        let s = LatencySummary::of(&mut [-5]).unwrap();
        assert_eq!((s.count, s.min_ns, s.p50_ns, s.p99_ns), (1, -5, -5, -5));
        assert_eq!(LatencySummary::of(&mut []), None);
    }

    #[test]
    fn latencies_are_log_minus_publish_time_per_kept_channel() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("latency.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let schema = r#"{"type":"object"}"#;
        let state = rec.add_channel("etna/hal/state", "s", schema).unwrap();
        let cmd = rec.add_channel("etna/obc/cmd", "c", schema).unwrap();
        let tf = rec.add_channel("/tf", "t", schema).unwrap();
        // state: latencies 400, 100, 300, 200 ns (published 1 ms apart);
        // cmd: 5 µs and 7 µs; /tf is left out by the filter.
        for (i, lat) in [400u64, 100, 300, 200].into_iter().enumerate() {
            let publish = 1_000_000_000 + i as u64 * 1_000_000;
            rec.write(state, publish + lat, publish, b"{}", i as u32)
                .unwrap();
            rec.write(tf, publish + 9_999, publish, b"{}", i as u32)
                .unwrap();
        }
        rec.write(cmd, 2_000_005_000, 2_000_000_000, b"{}", 0)
            .unwrap();
        rec.write(cmd, 2_001_007_000, 2_001_000_000, b"{}", 1)
            .unwrap();
        rec.finish().unwrap();
        let recording = read_recording(&path).unwrap();
        let l = publish_to_log_latencies(&recording, |t| t.starts_with("etna/"));
        assert_eq!(
            l.keys().map(String::as_str).collect::<Vec<_>>(),
            ["etna/hal/state", "etna/obc/cmd"]
        );
        // 4 values sorted 100 200 300 400: p50 → 2nd, p99 → ⌈3.96⌉ = 4th.
        assert_eq!(
            l["etna/hal/state"],
            LatencySummary {
                count: 4,
                min_ns: 100,
                p50_ns: 200,
                p99_ns: 400,
                max_ns: 400
            }
        );
        // 2 values: p50 → 1st, p99 → 2nd.
        let c = l["etna/obc/cmd"];
        assert_eq!(
            (c.count, c.p50_ns, c.p99_ns, c.max_ns),
            (2, 5_000, 7_000, 7_000)
        );
    }
}
