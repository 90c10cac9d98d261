//! MCAP recording with JSON schemas, latency/jitter reports and PNG plots.
//!
//! - [`mcap_writer::McapRecorder`] writes zstd-chunked MCAP files of JSON
//!   messages that survive a crash up to the last closed chunk;
//! - [`mcap_reader`] reads them back, finished or truncated;
//! - [`foxglove`] holds the Foxglove well-known schemas and encoders so
//!   that the 3D panel of Foxglove/Lichtblick shows the rover;
//! - [`report`] writes the latency/jitter report (Markdown + PNG histograms);
//! - [`publish_latency`] measures publish → record latency per channel of a
//!   recording whose log times are receive times;
//! - [`plots`] draws path and time-series PNGs.
//!
//! No IPC here: processes hand their samples to these functions.

pub mod font;
pub mod foxglove;
pub mod mcap_reader;
pub mod mcap_writer;
pub mod plots;
pub mod publish_latency;
pub mod report;

pub use mcap_reader::{
    list_channels, read_recording, segment_path, ChannelSummary, RecordedMessage, Recording,
    SegmentSummary,
};
pub use mcap_writer::{ChannelId, McapRecorder, RecorderOptions};
pub use publish_latency::{publish_to_log_latencies, LatencySummary};
