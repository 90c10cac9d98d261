//! MCAP recording of JSON messages with JSON-schema channels.
//!
//! Chunks are closed often so that a recording cut short by a crash (no
//! summary, no footer) still holds every message older than about one chunk
//! period in completed, compressed chunks: a chunk is closed before a message
//! whose log time is at least [`RecorderOptions::chunk_period_ns`] past the
//! chunk's first message, when its uncompressed size exceeds
//! [`RecorderOptions::chunk_bytes`], or when [`McapRecorder::poll`] finds it
//! due. Closing a chunk also flushes the file.

use mcap::records::MessageHeader;
use mcap::write::{WriteOptions, Writer};
use mcap::Compression;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Identifier of a channel inside one recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(pub u16);

/// Message encoding of every channel written by [`McapRecorder`].
pub const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every schema written by [`McapRecorder`].
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// MCAP profile written in the file header (none: plain JSON channels).
const PROFILE: &str = "";

/// Why recording failed, with the file concerned.
#[derive(Debug)]
pub struct RecorderError {
    /// Recording file.
    pub path: PathBuf,
    /// What went wrong.
    pub reason: String,
}

impl std::fmt::Display for RecorderError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for RecorderError {}

/// Chunking and compression of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecorderOptions {
    /// A chunk is closed once it spans this much log time, ns.
    pub chunk_period_ns: u64,
    /// A chunk is closed once its uncompressed size exceeds this, bytes.
    pub chunk_bytes: u64,
    /// zstd level (0 = zstd's default, 3).
    pub zstd_level: u32,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            chunk_period_ns: 1_000_000_000,
            // The period closes a chunk of the default graph (≈ 3 MB of
            // JSON a second) before the size does: one chunk a second.
            // The writer keeps a chunk index entry per chunk until the
            // summary, so 256 KiB chunks grew the recorder by ≈ 0.8 MB a
            // minute in the 10-minute soak (docs/reliability.md).
            chunk_bytes: 8 * 1024 * 1024,
            zstd_level: 0,
        }
    }
}

/// An MCAP error with its cause: the crate's I/O error says only "I/O
/// error from writing", the operating system's reason ("No space left on
/// device") is its source.
fn mcap_error_text(e: &mcap::McapError) -> String {
    match std::error::Error::source(e) {
        Some(cause) => format!("{e}: {cause}"),
        None => e.to_string(),
    }
}

/// Writes one MCAP file: zstd-compressed chunks of JSON messages.
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    options: RecorderOptions,
    /// Log time of the first message of the open chunk, if one is open.
    chunk_start_ns: Option<u64>,
    messages_written: u64,
}

impl McapRecorder {
    /// Creates (truncates) `path` with default options.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RecorderError> {
        Self::create_with_options(path, RecorderOptions::default())
    }

    /// Creates (truncates) `path`.
    pub fn create_with_options(
        path: impl AsRef<Path>,
        options: RecorderOptions,
    ) -> Result<Self, RecorderError> {
        let path = path.as_ref().to_path_buf();
        let fail = |reason: String| RecorderError {
            path: path.clone(),
            reason,
        };
        if options.chunk_period_ns == 0 || options.chunk_bytes == 0 {
            return Err(fail(format!(
                "chunk_period_ns ({}) and chunk_bytes ({}) must be positive",
                options.chunk_period_ns, options.chunk_bytes
            )));
        }
        let file = File::create(&path).map_err(|e| fail(format!("cannot create: {e}")))?;
        let writer = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_level(options.zstd_level)
            // Compress in the calling thread: no zstd worker threads competing
            // with the real-time processes for the cores.
            .compression_threads(0)
            .chunk_size(Some(options.chunk_bytes))
            .profile(PROFILE)
            .library(concat!("etna-telemetry ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| fail(format!("cannot start MCAP: {e}")))?;
        Ok(Self {
            path,
            writer: Some(writer),
            options,
            chunk_start_ns: None,
            messages_written: 0,
        })
    }

    /// The recording file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn messages_written(&self) -> u64 {
        self.messages_written
    }

    fn error(&self, reason: String) -> RecorderError {
        RecorderError {
            path: self.path.clone(),
            reason,
        }
    }

    fn writer(&mut self) -> Result<&mut Writer<BufWriter<File>>, RecorderError> {
        match self.writer {
            Some(ref mut w) => Ok(w),
            None => Err(RecorderError {
                path: self.path.clone(),
                reason: "recording already finished".into(),
            }),
        }
    }

    /// Adds a JSON channel on `topic` whose messages follow the JSON schema
    /// `schema_jsonschema_text`, named `schema_name` (e.g. `foxglove.PoseInFrame`).
    /// Adding the same topic and schema twice returns the same id.
    pub fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_jsonschema_text: &str,
    ) -> Result<ChannelId, RecorderError> {
        if let Err(e) = serde_json::from_str::<serde_json::Value>(schema_jsonschema_text) {
            return Err(self.error(format!(
                "schema {schema_name} of topic {topic} is not JSON: {e}"
            )));
        }
        let w = self.writer()?;
        let schema = w
            .add_schema(
                schema_name,
                SCHEMA_ENCODING,
                schema_jsonschema_text.as_bytes(),
            )
            .map_err(|e| mcap_error_text(&e));
        let channel = schema.and_then(|schema_id| {
            w.add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
                .map_err(|e| mcap_error_text(&e))
        });
        channel
            .map(ChannelId)
            .map_err(|e| self.error(format!("cannot add channel {topic}: {e}")))
    }

    /// Writes one message. `payload_json` is the JSON encoding of the message.
    pub fn write(
        &mut self,
        channel: ChannelId,
        log_time_ns: u64,
        publish_time_ns: u64,
        payload_json: &[u8],
        sequence: u32,
    ) -> Result<(), RecorderError> {
        if let Some(start) = self.chunk_start_ns {
            if log_time_ns.saturating_sub(start) >= self.options.chunk_period_ns {
                self.close_chunk()?;
            }
        }
        let header = MessageHeader {
            channel_id: channel.0,
            sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        let result = self
            .writer()?
            .write_to_known_channel(&header, payload_json)
            .map_err(|e| mcap_error_text(&e));
        result.map_err(|e| self.error(format!("cannot write on channel {}: {e}", channel.0)))?;
        self.chunk_start_ns.get_or_insert(log_time_ns);
        self.messages_written += 1;
        Ok(())
    }

    /// Writes a metadata record `name` (string pairs; Foxglove lists them in
    /// its metadata panel). It closes the open chunk.
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        let metadata = mcap::records::Metadata {
            name: name.to_string(),
            metadata: entries.clone(),
        };
        let result = self
            .writer()?
            .write_metadata(&metadata)
            .map_err(|e| mcap_error_text(&e));
        result.map_err(|e| self.error(format!("cannot write metadata {name}: {e}")))?;
        self.chunk_start_ns = None;
        Ok(())
    }

    /// Closes the open chunk if it spans at least the chunk period at log time
    /// `now_ns`; call it periodically when messages may stop arriving.
    pub fn poll(&mut self, now_ns: u64) -> Result<(), RecorderError> {
        match self.chunk_start_ns {
            Some(start) if now_ns.saturating_sub(start) >= self.options.chunk_period_ns => {
                self.close_chunk()
            }
            _ => Ok(()),
        }
    }

    /// Closes the open chunk (if any) and flushes the file.
    pub fn close_chunk(&mut self) -> Result<(), RecorderError> {
        let result = self.writer()?.flush().map_err(|e| mcap_error_text(&e));
        result.map_err(|e| self.error(format!("cannot close chunk: {e}")))?;
        self.chunk_start_ns = None;
        Ok(())
    }

    /// Writes the last chunk, the summary (schemas, channels, statistics,
    /// indexes) and the footer, and syncs the file.
    pub fn finish(mut self) -> Result<(), RecorderError> {
        self.finish_in_place()
    }

    fn finish_in_place(&mut self) -> Result<(), RecorderError> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer
            .finish()
            .map_err(|e| self.error(format!("cannot write summary: {e}")))?;
        let buffered = writer.into_inner();
        let file = buffered
            .into_inner()
            .map_err(|e| self.error(format!("cannot flush: {}", e.error())))?;
        file.sync_all()
            .map_err(|e| self.error(format!("cannot sync: {e}")))
    }
}

impl Drop for McapRecorder {
    /// A recorder dropped without [`McapRecorder::finish`] still completes its
    /// file; errors are lost, so call `finish` to see them.
    fn drop(&mut self) {
        let _ = self.finish_in_place();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foxglove;
    use crate::mcap_reader::{list_channels, read_recording, RecordedMessage};

    const CUSTOM_SCHEMA: &str =
        r#"{"title":"etna.Test","type":"object","properties":{"k":{"type":"integer"}}}"#;

    struct Expected {
        topic: &'static str,
        schema: &'static str,
        log_time_ns: u64,
        publish_time_ns: u64,
        sequence: u32,
        payload: Vec<u8>,
    }

    fn matches(got: &RecordedMessage, want: &Expected) -> bool {
        got.topic == want.topic
            && got.schema_name == want.schema
            && got.log_time_ns == want.log_time_ns
            && got.publish_time_ns == want.publish_time_ns
            && got.sequence == want.sequence
            && got.payload == want.payload
    }

    /// Writes `n` messages per channel on three channels, 10 ms apart in log
    /// time, round-robin; returns what was written in order.
    fn write_three_channels(rec: &mut McapRecorder, n: u32) -> Vec<Expected> {
        let pose = rec
            .add_channel(
                "/rover/pose",
                foxglove::POSE_IN_FRAME,
                &foxglove::pose_in_frame_schema(),
            )
            .unwrap();
        let tf = rec
            .add_channel(
                "/tf",
                foxglove::FRAME_TRANSFORM,
                &foxglove::frame_transform_schema(),
            )
            .unwrap();
        let custom = rec
            .add_channel("etna/test", "etna.Test", CUSTOM_SCHEMA)
            .unwrap();
        let mut written = Vec::new();
        for i in 0..n {
            for (k, (channel, topic, schema)) in [
                (pose, "/rover/pose", foxglove::POSE_IN_FRAME),
                (tf, "/tf", foxglove::FRAME_TRANSFORM),
                (custom, "etna/test", "etna.Test"),
            ]
            .into_iter()
            .enumerate()
            {
                let log_time_ns = 5_000_000_000 + u64::from(i) * 10_000_000 + k as u64 * 1_000;
                let stamp = foxglove::Timestamp::from_ns(log_time_ns);
                let pose3 =
                    foxglove::Pose3::planar(0.01 * f64::from(i), -0.5, 0.3, 0.001 * f64::from(i));
                let payload = match k {
                    0 => foxglove::pose_in_frame_json(stamp, "world", pose3),
                    1 => foxglove::frame_transform_json(stamp, "world", "base_link", pose3),
                    _ => format!("{{\"k\":{i}}}"),
                }
                .into_bytes();
                let sequence = 7 * i + k as u32;
                let publish_time_ns = log_time_ns - 250;
                rec.write(channel, log_time_ns, publish_time_ns, &payload, sequence)
                    .unwrap();
                written.push(Expected {
                    topic,
                    schema,
                    log_time_ns,
                    publish_time_ns,
                    sequence,
                    payload,
                });
            }
        }
        written
    }

    #[test]
    fn round_trip_keeps_every_message_of_every_channel() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let written = write_three_channels(&mut rec, 150);
        assert_eq!(rec.messages_written(), 450);
        rec.finish().unwrap();

        let recording = read_recording(&path).unwrap();
        assert!(recording.complete, "{:?}", recording.stopped_at);
        assert_eq!(recording.messages.len(), written.len());
        for (got, want) in recording.messages.iter().zip(&written) {
            assert!(matches(got, want), "{got:?}");
        }
        assert_eq!(recording.on_topic("/tf").count(), 150);

        // Finished file: the listing comes from the summary statistics.
        let channels = list_channels(&path).unwrap();
        let listed: Vec<(&str, &str, &str, &str, u64)> = channels
            .iter()
            .map(|c| {
                (
                    c.topic.as_str(),
                    c.schema_name.as_str(),
                    c.schema_encoding.as_str(),
                    c.message_encoding.as_str(),
                    c.message_count,
                )
            })
            .collect();
        assert_eq!(
            listed,
            vec![
                (
                    "/rover/pose",
                    "foxglove.PoseInFrame",
                    "jsonschema",
                    "json",
                    150
                ),
                ("/tf", "foxglove.FrameTransform", "jsonschema", "json", 150),
                ("etna/test", "etna.Test", "jsonschema", "json", 150),
            ]
        );
        assert_eq!(channels, recording.channels);
    }

    #[test]
    fn chunks_are_zstd_and_close_every_chunk_period() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let options = RecorderOptions {
            chunk_period_ns: 200_000_000,
            ..RecorderOptions::default()
        };
        let mut rec = McapRecorder::create_with_options(&path, options).unwrap();
        // 150 rounds 10 ms apart: 1.49 s of log time.
        write_three_channels(&mut rec, 150);
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        // A new chunk starts at the first message ≥ 200 ms after the chunk's first.
        assert_eq!(summary.chunk_indexes.len(), 8);
        for c in &summary.chunk_indexes {
            assert_eq!(c.compression, "zstd");
            assert!(c.message_end_time - c.message_start_time < 200_000_000);
            assert!(c.compressed_size < c.uncompressed_size);
        }
    }

    #[test]
    fn byte_limit_closes_chunks_too() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let options = RecorderOptions {
            chunk_bytes: 4096,
            ..RecorderOptions::default()
        };
        let mut rec = McapRecorder::create_with_options(&path, options).unwrap();
        let written = write_three_channels(&mut rec, 90);
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        let total: u64 = written.iter().map(|m| m.payload.len() as u64).sum();
        assert!(summary.chunk_indexes.len() as u64 >= total / 4096);
        for c in &summary.chunk_indexes {
            // Closed at the first message past the limit: at most one record over it.
            assert!(c.uncompressed_size < 4096 + 1024, "{}", c.uncompressed_size);
        }
    }

    #[test]
    fn truncated_mid_chunk_keeps_every_completed_chunk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.mcap");
        let options = RecorderOptions {
            chunk_period_ns: 100_000_000,
            ..RecorderOptions::default()
        };
        let mut rec = McapRecorder::create_with_options(&path, options).unwrap();
        let written = write_three_channels(&mut rec, 100);
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() >= 8);

        let cut_chunk = &summary.chunk_indexes[5];
        let cut_at = cut_chunk.chunk_start_offset + cut_chunk.chunk_length / 2;
        std::fs::write(&path, &bytes[..cut_at as usize]).unwrap();

        let recording = read_recording(&path).unwrap();
        assert!(!recording.complete);
        assert!(recording.stopped_at.is_some());
        let expected: Vec<&Expected> = written
            .iter()
            .filter(|m| m.log_time_ns < cut_chunk.message_start_time)
            .collect();
        assert!(expected.len() > 100);
        assert_eq!(recording.messages.len(), expected.len());
        for (got, want) in recording.messages.iter().zip(expected) {
            assert!(matches(got, want), "{got:?}");
        }
        // No summary left: the listing falls back to the scan.
        let channels = list_channels(&path).unwrap();
        assert_eq!(channels.len(), 3);
        for c in &channels {
            let n = recording.on_topic(&c.topic).count() as u64;
            assert_eq!(c.message_count, n, "{}", c.topic);
        }
    }

    #[test]
    fn crash_without_footer_loses_at_most_the_open_chunk() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("crash.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let channel = rec
            .add_channel("etna/test", "etna.Test", CUSTOM_SCHEMA)
            .unwrap();
        // 1 kHz for 2.5 s of log time, then the process "dies": no finish, no drop.
        let n = 2500u32;
        for i in 0..n {
            let payload = format!("{{\"k\":{i}}}");
            let t = u64::from(i) * 1_000_000;
            rec.write(channel, t, t, payload.as_bytes(), i).unwrap();
        }
        std::mem::forget(rec);

        let recording = read_recording(&path).unwrap();
        assert!(!recording.complete);
        // Chunks closed before the messages at 1.0 s and 2.0 s.
        assert_eq!(recording.messages.len(), 2000);
        for (i, m) in recording.messages.iter().enumerate() {
            assert_eq!(m.sequence as usize, i);
            assert_eq!(m.payload, format!("{{\"k\":{i}}}").into_bytes());
        }
        let now_ns = u64::from(n - 1) * 1_000_000;
        let last_recovered = recording.messages.last().unwrap().log_time_ns;
        assert!(now_ns - last_recovered <= 1_000_000_000 + 1_000_000);
    }

    #[test]
    fn poll_closes_a_due_chunk_when_messages_stop() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("idle.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let channel = rec
            .add_channel("etna/test", "etna.Test", CUSTOM_SCHEMA)
            .unwrap();
        for i in 0..10u32 {
            let t = u64::from(i) * 1_000_000;
            rec.write(channel, t, t, b"{\"k\":0}", i).unwrap();
        }
        rec.poll(500_000_000).unwrap(); // not due yet
                                        // The file may not even hold its magic yet (buffered): nothing readable.
        let before = read_recording(&path).map_or(0, |r| r.messages.len());
        assert_eq!(before, 0);
        rec.poll(1_000_000_000).unwrap();
        assert_eq!(read_recording(&path).unwrap().messages.len(), 10);
        std::mem::forget(rec);
    }

    #[test]
    fn a_recording_cut_by_a_crash_and_its_segment_read_as_one() {
        let dir = tempfile::tempdir().unwrap();
        let first = dir.path().join("recording.mcap");
        // The first recorder dies: a closed chunk of 10 messages, then 5
        // messages in an open chunk that never reaches the file.
        let mut rec = McapRecorder::create(&first).unwrap();
        let a = rec
            .add_channel("etna/a", "etna.Test", CUSTOM_SCHEMA)
            .unwrap();
        for i in 0..10u32 {
            let t = u64::from(i) * 1_000_000;
            rec.write(a, t, t, b"{\"k\":0}", i).unwrap();
        }
        rec.poll(2_000_000_000).unwrap();
        for i in 10..15u32 {
            let t = 2_000_000_000 + u64::from(i);
            rec.write(a, t, t, b"{\"k\":0}", i).unwrap();
        }
        std::mem::forget(rec);
        // The restarted recorder writes segment 1, with one more channel.
        let second = crate::mcap_reader::segment_path(&first, 1);
        assert_eq!(second, dir.path().join("recording.1.mcap"));
        let mut rec = McapRecorder::create(&second).unwrap();
        let b = rec
            .add_channel("etna/b", "etna.Test", CUSTOM_SCHEMA)
            .unwrap();
        let a2 = rec
            .add_channel("etna/a", "etna.Test", CUSTOM_SCHEMA)
            .unwrap();
        for i in 0..4u32 {
            let t = 3_000_000_000 + u64::from(i);
            rec.write(b, t, t, b"{\"k\":1}", i).unwrap();
            rec.write(a2, t, t, b"{\"k\":1}", 20 + i).unwrap();
        }
        rec.finish().unwrap();

        let r = read_recording(&first).unwrap();
        assert_eq!(r.messages.len(), 10 + 8);
        let counts: Vec<(&str, u64)> = r
            .channels
            .iter()
            .map(|c| (c.topic.as_str(), c.message_count))
            .collect();
        assert_eq!(counts, [("etna/a", 14), ("etna/b", 4)]);
        let segments: Vec<(usize, bool)> = r
            .segments
            .iter()
            .map(|s| (s.messages, s.complete))
            .collect();
        assert_eq!(segments, [(10, false), (8, true)]);
        assert!(r.complete, "the last segment was finished");
        // The segment alone reads as itself.
        assert_eq!(read_recording(&second).unwrap().messages.len(), 8);
    }

    #[test]
    fn metadata_is_read_back_beside_the_messages() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("meta.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        let entries: BTreeMap<String, String> = [
            ("file".to_string(), "/a/b.toml".to_string()),
            ("text".to_string(), "[scenario]\nname = \"x\"\n".to_string()),
        ]
        .into();
        rec.write_metadata("etna.scenario", &entries).unwrap();
        write_three_channels(&mut rec, 3);
        rec.finish().unwrap();
        let recording = read_recording(&path).unwrap();
        assert_eq!(recording.messages.len(), 9);
        assert_eq!(recording.metadata("etna.scenario"), Some(&entries));
        assert_eq!(recording.metadata("other"), None);
        let only_tf = crate::mcap_reader::read_recording_topics(&path, &["/tf"]).unwrap();
        assert_eq!(only_tf.messages.len(), 3);
        assert!(only_tf.messages.iter().all(|m| m.topic == "/tf"));
        assert_eq!(only_tf.channels.len(), 3);
        assert_eq!(only_tf.metadata, recording.metadata);
    }

    #[test]
    fn bad_schema_and_bad_path_are_reported_with_names() {
        let dir = tempfile::tempdir().unwrap();
        let mut rec = McapRecorder::create(dir.path().join("a.mcap")).unwrap();
        let err = rec
            .add_channel("etna/x", "etna.X", "{not json")
            .unwrap_err();
        assert!(err.to_string().contains("etna.X"), "{err}");
        assert!(err.to_string().contains("etna/x"), "{err}");
        let missing = dir.path().join("no/such/dir/b.mcap");
        let err = McapRecorder::create(&missing).err().unwrap();
        assert!(err.to_string().contains("no/such/dir/b.mcap"), "{err}");
        let err = read_recording(dir.path().join("none.mcap")).unwrap_err();
        assert!(err.to_string().contains("none.mcap"), "{err}");
    }
}
