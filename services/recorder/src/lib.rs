//! etna recorder library: the MCAP sink shared by the recorder process and
//! the in-process runner.

pub mod sink;

pub use sink::{ChannelStats, LogTime, RecordingSink, LOG_TIME_METADATA};
