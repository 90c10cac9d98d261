//! The options every benchmark of `perf/run` takes, so that `perf_report`
//! can drive each the same way.

/// `--json`, `--smoke`, `--quick` (flattened into each benchmark's clap options).
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct BenchMode {
    /// Print the result as one JSON line (for perf_report).
    #[arg(long)]
    pub json: bool,
    /// Run briefly, only to check that numbers come out.
    #[arg(long)]
    pub smoke: bool,
    /// Shorter runs than the full baseline (lengths in the benchmark's help).
    #[arg(long)]
    pub quick: bool,
}

impl BenchMode {
    /// `full`, `quick` or `smoke`, by the mode (smoke wins over quick).
    pub fn pick<T>(&self, full: T, quick: T, smoke: T) -> T {
        if self.smoke {
            smoke
        } else if self.quick {
            quick
        } else {
            full
        }
    }
}
