//! Reading recordings back, including recordings cut short by a crash.
//!
//! Messages are read by a linear scan of the data section: schema and channel
//! records are collected as they appear, chunks are decompressed one by one.
//! A file without summary or footer is read up to its first incomplete record;
//! everything in the chunks completed before it is returned.
//!
//! A recording may continue in segments: a recorder restarted after a crash
//! writes `<stem>.1.mcap`, `<stem>.2.mcap`, … beside the first file
//! ([`segment_path`]). Reading the first file reads its segments after it,
//! as one recording.

use mcap::read::{ChunkReader, LinearReader, Options};
use mcap::records::Record;
use mcap::McapError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a recording could not be read at all.
#[derive(Debug)]
pub struct ReadError {
    /// Recording file.
    pub path: PathBuf,
    /// What is wrong with it.
    pub reason: String,
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for ReadError {}

/// One message read back from a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    /// Channel id in the file.
    pub channel_id: u16,
    /// Channel topic.
    pub topic: String,
    /// Name of the channel's schema ("" if it has none).
    pub schema_name: String,
    /// Log time, ns.
    pub log_time_ns: u64,
    /// Publish time, ns.
    pub publish_time_ns: u64,
    /// Sequence number as written.
    pub sequence: u32,
    /// Message bytes (JSON for etna recordings).
    pub payload: Vec<u8>,
}

/// A channel of a recording with the number of messages found on it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelSummary {
    /// Channel id in the file.
    pub channel_id: u16,
    /// Channel topic.
    pub topic: String,
    /// Name of the channel's schema ("" if it has none).
    pub schema_name: String,
    /// Schema encoding (e.g. `jsonschema`).
    pub schema_encoding: String,
    /// Message encoding (e.g. `json`).
    pub message_encoding: String,
    /// Number of messages on the channel.
    pub message_count: u64,
}

/// Everything readable in a recording.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// Every message in file order.
    pub messages: Vec<RecordedMessage>,
    /// Channels in id order, with the number of messages read on each.
    pub channels: Vec<ChannelSummary>,
    /// `true` if the scan reached the end of the data section (the file was
    /// finished); `false` if it stopped at an incomplete or damaged record.
    pub complete: bool,
    /// Why the scan stopped early, when `complete` is false.
    pub stopped_at: Option<String>,
    /// Metadata records (name, entries) in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// The files read, in order: the first and its segments. `complete`
    /// above is the last one's.
    pub segments: Vec<SegmentSummary>,
}

/// One file of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentSummary {
    /// The file.
    pub path: PathBuf,
    /// Messages read from it.
    pub messages: usize,
    /// It was finished (footer); `false`: cut at its last complete chunk.
    pub complete: bool,
}

/// Segment `n` (≥ 1) of the recording whose first file is `first`:
/// `out/recording.mcap` → `out/recording.<n>.mcap`.
pub fn segment_path(first: &Path, n: u32) -> PathBuf {
    let stem = first
        .file_stem()
        .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
    first.with_file_name(format!("{stem}.{n}.mcap"))
}

impl Recording {
    /// Messages on `topic`, in file order.
    pub fn on_topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a RecordedMessage> {
        self.messages.iter().filter(move |m| m.topic == topic)
    }

    /// The entries of the first metadata record called `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, entries)| entries)
    }
}

#[derive(Debug, Clone)]
struct SchemaInfo {
    name: String,
    encoding: String,
}

#[derive(Debug, Clone)]
struct ChannelInfo {
    topic: String,
    schema_id: u16,
    message_encoding: String,
}

#[derive(Default)]
struct Scan<'t> {
    /// Keep only the payloads of these topics (all when `None`).
    topics: Option<&'t [&'t str]>,
    schemas: BTreeMap<u16, SchemaInfo>,
    channels: BTreeMap<u16, ChannelInfo>,
    counts: BTreeMap<u16, u64>,
    messages: Vec<RecordedMessage>,
    metadata: Vec<(String, BTreeMap<String, String>)>,
}

impl Scan<'_> {
    /// Handles one record outside or inside a chunk; `Err` stops the scan.
    fn record(&mut self, record: Record<'_>, keep_payloads: bool) -> Result<(), String> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(
                    header.id,
                    SchemaInfo {
                        name: header.name,
                        encoding: header.encoding,
                    },
                );
            }
            Record::Channel(channel) => {
                self.channels.insert(
                    channel.id,
                    ChannelInfo {
                        topic: channel.topic,
                        schema_id: channel.schema_id,
                        message_encoding: channel.message_encoding,
                    },
                );
            }
            Record::Message { header, data } => {
                let Some(channel) = self.channels.get(&header.channel_id) else {
                    return Err(format!(
                        "message (sequence {}) on channel {} before its channel record",
                        header.sequence, header.channel_id
                    ));
                };
                *self.counts.entry(header.channel_id).or_insert(0) += 1;
                let wanted = self
                    .topics
                    .is_none_or(|t| t.contains(&channel.topic.as_str()));
                if keep_payloads && wanted {
                    let schema_name = self
                        .schemas
                        .get(&channel.schema_id)
                        .map(|s| s.name.clone())
                        .unwrap_or_default();
                    self.messages.push(RecordedMessage {
                        channel_id: header.channel_id,
                        topic: channel.topic.clone(),
                        schema_name,
                        log_time_ns: header.log_time,
                        publish_time_ns: header.publish_time,
                        sequence: header.sequence,
                        payload: data.into_owned(),
                    });
                }
            }
            Record::Metadata(m) => self.metadata.push((m.name, m.metadata)),
            Record::Chunk { header, data } => {
                // Decode the whole chunk first: a chunk counts only if it is intact.
                let reader = ChunkReader::new(header, &data).map_err(|e| e.to_string())?;
                let records = reader
                    .collect::<Result<Vec<_>, McapError>>()
                    .map_err(|e| format!("damaged chunk: {e}"))?;
                for r in records {
                    self.record(r, keep_payloads)?;
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn channel_summaries(&self) -> Vec<ChannelSummary> {
        self.channels
            .iter()
            .map(|(&id, c)| {
                let schema = self.schemas.get(&c.schema_id);
                ChannelSummary {
                    channel_id: id,
                    topic: c.topic.clone(),
                    schema_name: schema.map(|s| s.name.clone()).unwrap_or_default(),
                    schema_encoding: schema.map(|s| s.encoding.clone()).unwrap_or_default(),
                    message_encoding: c.message_encoding.clone(),
                    message_count: self.counts.get(&id).copied().unwrap_or(0),
                }
            })
            .collect()
    }
}

fn read_file(path: &Path) -> Result<Vec<u8>, ReadError> {
    std::fs::read(path).map_err(|e| ReadError {
        path: path.to_path_buf(),
        reason: format!("cannot read: {e}"),
    })
}

/// Scans the data section; returns the scan, whether it reached the end, and
/// why it stopped otherwise.
fn scan<'t>(
    path: &Path,
    bytes: &[u8],
    keep_payloads: bool,
    topics: Option<&'t [&'t str]>,
) -> Result<(Scan<'t>, Option<String>), ReadError> {
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(ReadError {
            path: path.to_path_buf(),
            reason: "not an MCAP file (bad start magic)".into(),
        });
    }
    let reader =
        LinearReader::new_with_options(bytes, Options::IgnoreEndMagic.into()).map_err(|e| {
            ReadError {
                path: path.to_path_buf(),
                reason: e.to_string(),
            }
        })?;
    let mut state = Scan {
        topics,
        ..Scan::default()
    };
    for (index, record) in reader.enumerate() {
        let outcome = match record {
            Ok(Record::DataEnd(_)) => return Ok((state, None)),
            Ok(record) => state.record(record, keep_payloads),
            Err(e) => Err(e.to_string()),
        };
        if let Err(reason) = outcome {
            return Ok((state, Some(format!("record {index}: {reason}"))));
        }
    }
    Ok((state, Some("end of file before the data end record".into())))
}

/// Reads every message of a recording, finished or cut short.
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording, ReadError> {
    read(path.as_ref(), None)
}

/// Reads the messages on `topics` only (long recordings: the others are
/// decompressed but not kept); channels and metadata as [`read_recording`].
pub fn read_recording_topics(
    path: impl AsRef<Path>,
    topics: &[&str],
) -> Result<Recording, ReadError> {
    read(path.as_ref(), Some(topics))
}

fn read(path: &Path, topics: Option<&[&str]>) -> Result<Recording, ReadError> {
    let mut recording = read_one(path, topics)?;
    for n in 1.. {
        let next = segment_path(path, n);
        if !next.exists() {
            break;
        }
        let segment = read_one(&next, topics)?;
        recording.messages.extend(segment.messages);
        recording.metadata.extend(segment.metadata);
        recording.segments.extend(segment.segments);
        for c in segment.channels {
            // Channel ids are per file: channels are joined by topic.
            match recording.channels.iter_mut().find(|k| k.topic == c.topic) {
                Some(known) => known.message_count += c.message_count,
                None => recording.channels.push(c),
            }
        }
        recording.complete = segment.complete;
        recording.stopped_at = segment.stopped_at;
    }
    Ok(recording)
}

fn read_one(path: &Path, topics: Option<&[&str]>) -> Result<Recording, ReadError> {
    let bytes = read_file(path)?;
    let (state, stopped_at) = scan(path, &bytes, true, topics)?;
    let segment = SegmentSummary {
        path: path.to_path_buf(),
        messages: state.messages.len(),
        complete: stopped_at.is_none(),
    };
    Ok(Recording {
        channels: state.channel_summaries(),
        messages: state.messages,
        metadata: state.metadata,
        complete: segment.complete,
        stopped_at,
        segments: vec![segment],
    })
}

/// Channels of a recording with their message counts: from the summary's
/// statistics when the file was finished, by a linear scan otherwise.
pub fn list_channels(path: impl AsRef<Path>) -> Result<Vec<ChannelSummary>, ReadError> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    if let Ok(Some(summary)) = mcap::read::Summary::read(&bytes) {
        if let Some(stats) = &summary.stats {
            let mut channels: Vec<ChannelSummary> = summary
                .channels
                .values()
                .map(|c| ChannelSummary {
                    channel_id: c.id,
                    topic: c.topic.clone(),
                    schema_name: c
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    schema_encoding: c
                        .schema
                        .as_ref()
                        .map(|s| s.encoding.clone())
                        .unwrap_or_default(),
                    message_encoding: c.message_encoding.clone(),
                    message_count: stats
                        .channel_message_counts
                        .get(&c.id)
                        .copied()
                        .unwrap_or(0),
                })
                .collect();
            channels.sort_by_key(|c| c.channel_id);
            return Ok(channels);
        }
    }
    let (state, _) = scan(path, &bytes, false, None)?;
    Ok(state.channel_summaries())
}
