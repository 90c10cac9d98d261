//! Latency distributions: percentiles from an HdrHistogram (the project's
//! one convention, [`etna_runtime::percentile`]) and the logarithmic bars the
//! report plots.

pub use etna_runtime::percentile::new_histogram;
use etna_runtime::percentile::quantile;
use hdrhistogram::Histogram;
use serde::{Deserialize, Serialize};

/// Percentiles of one distribution, ns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct LatencySummary {
    /// Values recorded.
    pub count: u64,
    /// Smallest value.
    pub min_ns: f64,
    /// Median.
    pub p50_ns: f64,
    /// 90th percentile.
    pub p90_ns: f64,
    /// 99th percentile.
    pub p99_ns: f64,
    /// 99.9th percentile.
    pub p999_ns: f64,
    /// Largest value.
    pub max_ns: f64,
}

impl LatencySummary {
    /// The summary of `h` (all zeros if it is empty).
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        let q = |x: f64| quantile(h, x) as f64;
        Self {
            count: h.len(),
            min_ns: h.min() as f64,
            p50_ns: q(0.5),
            p90_ns: q(0.9),
            p99_ns: q(0.99),
            p999_ns: q(0.999),
            max_ns: h.max() as f64,
        }
    }

    /// (name, value ns) of the reported percentiles, in order.
    pub fn percentiles(&self) -> [(&'static str, f64); 5] {
        [
            ("p50", self.p50_ns),
            ("p90", self.p90_ns),
            ("p99", self.p99_ns),
            ("p99.9", self.p999_ns),
            ("max", self.max_ns),
        ]
    }
}

/// `a / b`, or `None` when `b` is not positive.
pub fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0 && a.is_finite()).then(|| a / b)
}

/// Bars of `h` on a logarithmic axis in µs, `per_decade` bars per decade
/// from 0.1 µs; each bar is `[lower, upper, count]`, empty bars omitted.
pub fn log_bars_us(h: &Histogram<u64>, per_decade: u32) -> Vec<[f64; 3]> {
    let mut bars: Vec<[f64; 3]> = Vec::new();
    let edge = |k: u32| 0.1 * 10f64.powf(f64::from(k) / f64::from(per_decade));
    for v in h.iter_recorded() {
        let us = v.value_iterated_to() as f64 / 1000.0;
        let k = if us <= 0.1 {
            0
        } else {
            ((us / 0.1).log10() * f64::from(per_decade)).floor() as u32
        };
        let (lo, hi) = (edge(k), edge(k + 1));
        match bars.last_mut() {
            Some(b) if b[0] == lo => b[2] += v.count_at_value() as f64,
            _ => bars.push([lo, hi, v.count_at_value() as f64]),
        }
    }
    bars
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_a_uniform_ramp() {
        let mut h = new_histogram();
        for v in 1..=10_000u64 {
            h.record(v * 100).unwrap();
        }
        let s = LatencySummary::of(&h);
        assert_eq!(s.count, 10_000);
        // 3 significant digits: within 0.1 % of the exact order statistic.
        for (got, exact) in [
            (s.p50_ns, 500_000.0),
            (s.p90_ns, 900_000.0),
            (s.p99_ns, 990_000.0),
            (s.p999_ns, 999_000.0),
            (s.max_ns, 1_000_000.0),
        ] {
            assert!((got - exact).abs() <= exact * 1e-3, "{got} vs {exact}");
        }
        assert!((s.min_ns - 100.0).abs() < 1.0);
    }

    #[test]
    fn empty_histogram_gives_zeros_and_no_ratio() {
        let s = LatencySummary::of(&new_histogram());
        assert_eq!(s, LatencySummary::default());
        assert_eq!(ratio(1.0, s.p50_ns), None);
        assert_eq!(ratio(3.0, 2.0), Some(1.5));
    }

    #[test]
    fn log_bars_count_every_value_in_the_right_decade() {
        let mut h = new_histogram();
        for _ in 0..7 {
            h.record(2_500).unwrap(); // 2.5 µs
        }
        for _ in 0..3 {
            h.record(40_000).unwrap(); // 40 µs
        }
        let bars = log_bars_us(&h, 10);
        let total: f64 = bars.iter().map(|b| b[2]).sum();
        assert_eq!(total, 10.0);
        for b in &bars {
            assert!(b[0] < b[1]);
        }
        let at = |us: f64| {
            bars.iter()
                .find(|b| b[0] <= us && us < b[1])
                .map(|b| b[2])
                .unwrap_or(0.0)
        };
        assert_eq!(at(2.5), 7.0);
        assert_eq!(at(40.0), 3.0);
    }
}
