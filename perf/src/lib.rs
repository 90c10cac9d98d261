//! etna-perf: the benchmarks of `perf/run` and what they share.
//!
//! Every benchmark is a binary `perf/src/bin/<name>_bench.rs` that accepts
//! `--json` (print one JSON object as the last line of stdout) and `--smoke`
//! (run once, briefly). `perf_report` runs each of them and assembles
//! `perf/out/report.md`, `report.json` and the PNGs ([`bench_line`]).

pub mod bench_line;
pub mod bench_mode;
pub mod call_times;
pub mod iox_files;
pub mod jitter_rounds;
pub mod latency;
pub mod percentile_plot;
pub mod proc_stats;
