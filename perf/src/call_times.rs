//! What the per-call compute benchmarks (`ekf_bench`, `gtc_bench`,
//! `wbc_bench`, `wbt_bench`) share: deterministic inputs and the summary of
//! per-call times.

/// Deterministic numbers in [lo, hi) (xorshift64*), so that every run
/// times the same inputs.
pub struct Rng(pub u64);

impl Rng {
    /// The next number in [lo, hi).
    pub fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (x as f64 / (1u64 << 53) as f64)
    }
}

/// Times `f` on every item in turn (wrapping around), `cycles` calls; ns
/// per call.
pub fn time_calls<T, F: FnMut(&T)>(items: &[T], cycles: usize, mut f: F) -> Vec<f64> {
    let mut out = Vec::with_capacity(cycles);
    for k in 0..cycles {
        let item = &items[k % items.len()];
        let start = std::time::Instant::now();
        f(item);
        out.push(start.elapsed().as_nanos() as f64);
    }
    out
}

/// Nearest-rank percentile `p` ∈ [0, 1] of ascending `sorted`: the
/// ⌈p·N⌉-th value (the first for p = 0), the project's one convention
/// (`etna_runtime::percentile`).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Median, p99 and maximum of per-call times, µs.
pub struct Stats {
    /// Median, µs.
    pub median_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Maximum, µs.
    pub max_us: f64,
}

/// [`Stats`] of per-call times in ns (at least one).
pub fn stats(mut ns: Vec<f64>) -> Stats {
    ns.sort_by(f64::total_cmp);
    Stats {
        median_us: percentile(&ns, 0.5) * 1e-3,
        p99_us: percentile(&ns, 0.99) * 1e-3,
        max_us: ns[ns.len() - 1] * 1e-3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_known_times() {
        let ns: Vec<f64> = (1..=100).rev().map(|k| k as f64 * 1000.0).collect();
        let s = stats(ns);
        // Nearest rank of 1..=100 µs: ⌈0.5 · 100⌉ = 50th, ⌈0.99 · 100⌉ = 99th.
        assert_eq!((s.median_us, s.p99_us, s.max_us), (50.0, 99.0, 100.0));
        // Of 1..=7: ⌈3.5⌉ = 4th, ⌈6.93⌉ = 7th; p = 0 is the first.
        let seven: Vec<f64> = (1..=7).map(f64::from).collect();
        assert_eq!(percentile(&seven, 0.5), 4.0);
        assert_eq!(percentile(&seven, 0.99), 7.0);
        assert_eq!(percentile(&seven, 0.0), 1.0);
        let mut r = Rng(7);
        assert!((0..1000)
            .map(|_| r.next(-2.0, 3.0))
            .all(|x| (-2.0..3.0).contains(&x)));
    }
}
