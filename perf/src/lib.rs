//! Shared helpers of the etna benchmarks.
