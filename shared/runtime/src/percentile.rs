//! Percentiles, one convention for the whole project: HdrHistogram's
//! nearest rank. The q-quantile of N values is the smallest recorded value v
//! with at least ⌈q·N⌉ values ≤ v (the first value for q = 0), reported as
//! the highest value equivalent to v at 3 significant digits (exact below
//! 2048 units). The loops' diagnostics, the benchmarks and the cyclictest
//! floor are all read this way.

use hdrhistogram::Histogram;

/// Significant decimal digits every histogram keeps.
pub const SIGNIFICANT_DIGITS: u8 = 3;
/// Largest value of [`new_histogram`]: 100 s in ns.
const MAX_NS: u64 = 100_000_000_000;
/// [`quantiles_of`] records real values in these fractions of their unit.
const SUB_UNITS: f64 = 1000.0;

/// A histogram for durations of 1 ns … 100 s.
pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_NS, SIGNIFICANT_DIGITS).expect("valid histogram bounds")
}

/// The q-quantile of `h` (0 if it is empty).
pub fn quantile(h: &Histogram<u64>, q: f64) -> u64 {
    if h.is_empty() {
        0
    } else {
        h.value_at_quantile(q)
    }
}

/// p50, p99, p99.9 and max of `h` (zeros if it is empty).
pub fn summary(h: &Histogram<u64>) -> [u64; 4] {
    if h.is_empty() {
        return [0; 4];
    }
    [
        h.value_at_quantile(0.5),
        h.value_at_quantile(0.99),
        h.value_at_quantile(0.999),
        h.max(),
    ]
}

/// The `qs`-quantiles of non-negative real values (e.g. per-call times of
/// a benchmark in ns), same convention, resolved to 1/1000 of their unit;
/// `None` if there are no values or one is negative or not finite.
pub fn quantiles_of(values: &[f64], qs: &[f64]) -> Option<Vec<f64>> {
    let mut h = Histogram::<u64>::new(SIGNIFICANT_DIGITS).expect("valid histogram precision");
    for &v in values {
        if !(v.is_finite() && v >= 0.0) {
            return None;
        }
        h.record((v * SUB_UNITS).round() as u64).ok()?;
    }
    if h.is_empty() {
        return None;
    }
    Some(
        qs.iter()
            .map(|&q| h.value_at_quantile(q) as f64 / SUB_UNITS)
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_on_exact_small_values() {
        // 1000 values: 600 × 3, 390 × 5, 9 × 20, 1 × 40. Ranks ⌈q·N⌉:
        // p50 → 500th (3), p99 → 990th (5), p99.9 → 999th (20), max 40.
        let mut h = new_histogram();
        for (v, n) in [(3, 600), (5, 390), (20, 9), (40, 1)] {
            h.record_n(v, n).unwrap();
        }
        assert_eq!(summary(&h), [3, 5, 20, 40]);
        assert_eq!(quantile(&h, 0.0), 3);
        assert_eq!(quantile(&h, 0.6), 3);
        assert_eq!(quantile(&h, 0.601), 5);
        assert_eq!(summary(&new_histogram()), [0; 4]);
        assert_eq!(quantile(&new_histogram(), 0.5), 0);
    }

    #[test]
    fn large_values_are_within_the_significant_digits() {
        let mut h = new_histogram();
        for v in 1..=10_000u64 {
            h.record(v * 100).unwrap();
        }
        for (q, exact) in [(0.5, 500_000.0), (0.99, 990_000.0), (0.999, 999_000.0)] {
            let got = quantile(&h, q) as f64;
            assert!(got >= exact && got <= exact * 1.001, "{q}: {got}");
        }
    }

    #[test]
    fn real_values_follow_the_same_convention() {
        let values: Vec<f64> = (1..=100).map(|k| f64::from(k) * 0.5).collect();
        let q = quantiles_of(&values, &[0.5, 0.99, 1.0]).unwrap();
        // 50th of 100 → 25.0, 99th → 49.5, max 50.0 (to 0.1 %).
        for (got, want) in q.iter().zip([25.0, 49.5, 50.0]) {
            assert!(*got >= want && *got <= want * 1.001, "{q:?}");
        }
        assert_eq!(quantiles_of(&[], &[0.5]), None);
        assert_eq!(quantiles_of(&[1.0, f64::NAN], &[0.5]), None);
    }
}
