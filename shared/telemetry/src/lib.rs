//! MCAP recording with JSON schemas, latency/jitter reports and PNG plots.
