//! The recording sink: one MCAP channel per service with its JSON schema,
//! Foxglove views of the poses (so the 3D panel shows the rover), and loss
//! accounting from sequence gaps. Used by the recorder process and by the
//! in-process runner, so both write the same file layout.
//!
//! A message's MCAP publish time is always its sample's `header.stamp_ns`;
//! its log time is what [`LogTime`] says, and a recording whose log times
//! are receive times says so in its [`LOG_TIME_METADATA`] record.

use etna_contracts::{Diag, GroundTruth, Header, Pose, Sample};
use etna_runtime::clock::monotonic_ns;
use etna_runtime::{SampleVisitor, Topic};
use etna_telemetry::foxglove::{self, Pose3, Timestamp};
use etna_telemetry::mcap_writer::{ChannelId, McapRecorder, RecorderError};
use etna_telemetry::Recording;
use std::any::Any;
use std::collections::BTreeMap;
use std::path::Path;

/// Foxglove channel with the rover transform world → base_link.
pub const TF_TOPIC: &str = "/tf";
/// Foxglove pose channel of the ground truth.
pub const GROUND_TRUTH_POSE_TOPIC: &str = "/rover/ground_truth_pose";
/// Foxglove pose channel of the estimator.
pub const ESTIMATED_POSE_TOPIC: &str = "/rover/estimated_pose";
/// World frame id.
pub const WORLD_FRAME: &str = "world";
/// Rover body frame id.
pub const BODY_FRAME: &str = "base_link";

/// Metadata record of a recording whose log times are receive times
/// ([`LogTime::Receive`]); a recording without it has log time = stamp.
pub const LOG_TIME_METADATA: &str = "etna.log_time";

/// What the MCAP log time of a recorded message is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogTime {
    /// The sample's own stamp, as its publish time: for lockstep and
    /// in-process recordings, whose stamps are simulated time and whose
    /// files must be the same in every run.
    Stamp,
    /// CLOCK_MONOTONIC when the recorder took the sample off the bus, MCAP's
    /// own meaning of log time: for realtime recordings, where stamps are
    /// the publishers' CLOCK_MONOTONIC, so that log − publish time is each
    /// sample's publish → record latency. Across hosts that needs their
    /// clocks synchronised (PTP); the two-host tests' namespaces share one.
    Receive,
}

impl LogTime {
    /// The entries of the [`LOG_TIME_METADATA`] record of a
    /// [`LogTime::Receive`] recording.
    pub fn metadata() -> BTreeMap<String, String> {
        BTreeMap::from([
            ("log_time".to_string(), "receive".to_string()),
            ("clock".to_string(), "CLOCK_MONOTONIC".to_string()),
            ("publish_time".to_string(), "header.stamp_ns".to_string()),
        ])
    }

    /// What `recording`'s log times are, by its [`LOG_TIME_METADATA`] record.
    pub fn of(recording: &Recording) -> Self {
        match recording.metadata(LOG_TIME_METADATA) {
            Some(m) if m.get("log_time").map(String::as_str) == Some("receive") => Self::Receive,
            _ => Self::Stamp,
        }
    }
}

/// Messages and losses of one channel.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ChannelStats {
    /// Messages recorded.
    pub messages: u64,
    /// Samples missing according to sequence gaps.
    pub lost: u64,
    /// Samples that failed validation (recorded anyway, flagged in the log).
    pub invalid: u64,
}

/// Writes samples to an MCAP file.
pub struct RecordingSink {
    mcap: McapRecorder,
    topics: Vec<Option<ChannelId>>,
    diag: BTreeMap<String, ChannelId>,
    tf: ChannelId,
    gt_pose: ChannelId,
    est_pose: ChannelId,
    last_seq: BTreeMap<(String, u32), u64>,
    stats: BTreeMap<String, ChannelStats>,
    scratch: String,
    write_errors: u64,
    last_error: Option<RecorderError>,
    log_time: LogTime,
}

impl RecordingSink {
    /// Creates the file and a channel for every bus topic; log time = stamp.
    pub fn create(path: &Path) -> Result<Self, RecorderError> {
        Self::create_with(path, LogTime::Stamp)
    }

    /// Creates the file and a channel for every bus topic, with log times
    /// as `log_time` says (a [`LogTime::Receive`] file starts with its
    /// [`LOG_TIME_METADATA`] record; a [`LogTime::Stamp`] one is as
    /// [`RecordingSink::create`] writes it).
    pub fn create_with(path: &Path, log_time: LogTime) -> Result<Self, RecorderError> {
        if let Some(dir) = path.parent() {
            let _ = std::fs::create_dir_all(dir);
        }
        let mut mcap = McapRecorder::create(path)?;
        let mut topics = vec![None; Topic::ALL.len()];
        for t in Topic::ALL {
            let schema = t.json_schema().to_string();
            topics[*t as usize] =
                Some(mcap.add_channel(t.service_name(), t.type_name(), &schema)?);
        }
        let tf = mcap.add_channel(
            TF_TOPIC,
            foxglove::FRAME_TRANSFORM,
            &foxglove::frame_transform_schema(),
        )?;
        let gt_pose = mcap.add_channel(
            GROUND_TRUTH_POSE_TOPIC,
            foxglove::POSE_IN_FRAME,
            &foxglove::pose_in_frame_schema(),
        )?;
        let est_pose = mcap.add_channel(
            ESTIMATED_POSE_TOPIC,
            foxglove::POSE_IN_FRAME,
            &foxglove::pose_in_frame_schema(),
        )?;
        if log_time == LogTime::Receive {
            mcap.write_metadata(LOG_TIME_METADATA, &LogTime::metadata())?;
        }
        Ok(Self {
            mcap,
            topics,
            diag: BTreeMap::new(),
            tf,
            gt_pose,
            est_pose,
            last_seq: BTreeMap::new(),
            stats: BTreeMap::new(),
            scratch: String::with_capacity(4096),
            write_errors: 0,
            last_error: None,
            log_time,
        })
    }

    /// The log time of a sample stamped `stamp_ns` received now.
    fn log_time_ns(&self, stamp_ns: u64) -> u64 {
        match self.log_time {
            LogTime::Stamp => stamp_ns,
            LogTime::Receive => monotonic_ns(),
        }
    }

    fn account(&mut self, channel: &str, header: &Header, valid: bool) {
        let stats = self.stats.entry(channel.to_string()).or_default();
        stats.messages += 1;
        if !valid {
            stats.invalid += 1;
        }
        let key = (channel.to_string(), header.source_id);
        if let Some(last) = self.last_seq.insert(key, header.seq) {
            if header.seq > last + 1 {
                stats.lost += header.seq - last - 1;
            }
        }
    }

    /// Records one bus sample given as JSON.
    pub fn record_json(
        &mut self,
        topic: Topic,
        header: &Header,
        json: &str,
        valid: bool,
    ) -> Result<(), RecorderError> {
        let log_ns = self.log_time_ns(header.stamp_ns);
        self.write_sample(topic, header, json, valid, log_ns)
    }

    fn write_sample(
        &mut self,
        topic: Topic,
        header: &Header,
        json: &str,
        valid: bool,
        log_ns: u64,
    ) -> Result<(), RecorderError> {
        let Some(channel) = self.topics[topic as usize] else {
            return Ok(());
        };
        self.account(topic.service_name(), header, valid);
        self.mcap.write(
            channel,
            log_ns,
            header.stamp_ns,
            json.as_bytes(),
            header.seq as u32,
        )
    }

    /// Records a typed bus sample.
    pub fn record<T: Sample>(&mut self, topic: Topic, sample: &T) -> Result<(), RecorderError> {
        let log_ns = self.log_time_ns(sample.header().stamp_ns);
        self.write_typed(topic, sample, log_ns)
    }

    fn write_typed<T: Sample>(
        &mut self,
        topic: Topic,
        sample: &T,
        log_ns: u64,
    ) -> Result<(), RecorderError> {
        let mut json = std::mem::take(&mut self.scratch);
        json.clear();
        sample.write_json(&mut json);
        let r = self.write_sample(
            topic,
            sample.header(),
            &json,
            sample.validate().is_ok(),
            log_ns,
        );
        self.scratch = json;
        r
    }

    /// Records the Foxglove views of a ground-truth sample.
    pub fn record_ground_truth_views(&mut self, gt: &GroundTruth) -> Result<(), RecorderError> {
        let log_ns = self.log_time_ns(gt.header.stamp_ns);
        self.write_ground_truth_views(gt, log_ns)
    }

    /// The views carry the log time of the sample they show, so that a
    /// player shows them with it.
    fn write_ground_truth_views(
        &mut self,
        gt: &GroundTruth,
        log_ns: u64,
    ) -> Result<(), RecorderError> {
        let stamp = Timestamp::from_ns(gt.header.stamp_ns);
        let pose = Pose3 {
            position: gt.position,
            orientation: gt.orientation_xyzw,
        };
        let seq = gt.header.seq as u32;
        let tf = foxglove::frame_transform_json(stamp, WORLD_FRAME, BODY_FRAME, pose);
        self.mcap
            .write(self.tf, log_ns, gt.header.stamp_ns, tf.as_bytes(), seq)?;
        let p = foxglove::pose_in_frame_json(stamp, WORLD_FRAME, pose);
        self.mcap
            .write(self.gt_pose, log_ns, gt.header.stamp_ns, p.as_bytes(), seq)
    }

    /// Records the Foxglove view of an estimated pose.
    pub fn record_pose_view(&mut self, pose: &Pose) -> Result<(), RecorderError> {
        let log_ns = self.log_time_ns(pose.header.stamp_ns);
        self.write_pose_view(pose, log_ns)
    }

    fn write_pose_view(&mut self, pose: &Pose, log_ns: u64) -> Result<(), RecorderError> {
        let stamp = Timestamp::from_ns(pose.header.stamp_ns);
        let p = Pose3::planar(pose.pose[0], pose.pose[1], 0.0, pose.pose[2]);
        let json = foxglove::pose_in_frame_json(stamp, WORLD_FRAME, p);
        self.mcap.write(
            self.est_pose,
            log_ns,
            pose.header.stamp_ns,
            json.as_bytes(),
            pose.header.seq as u32,
        )
    }

    /// Records a diagnostics sample of `process` (channel `etna/diag/<process>`).
    pub fn record_diag(&mut self, process: &str, diag: &Diag) -> Result<(), RecorderError> {
        let name = etna_contracts::services::diag_service(process);
        let channel = match self.diag.get(&name) {
            Some(c) => *c,
            None => {
                let schema = Diag::json_schema().to_string();
                let c = self.mcap.add_channel(&name, Diag::TYPE_NAME, &schema)?;
                self.diag.insert(name.clone(), c);
                c
            }
        };
        let log_ns = self.log_time_ns(diag.header.stamp_ns);
        self.account(&name, &diag.header, diag.validate().is_ok());
        let json = diag.to_json();
        // Diagnostics are stamped on CLOCK_MONOTONIC in every mode.
        self.mcap.write(
            channel,
            log_ns,
            diag.header.stamp_ns,
            json.as_bytes(),
            diag.header.seq as u32,
        )
    }

    /// Writes a metadata record (e.g. the scenario of the run, for replays).
    pub fn write_metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        self.mcap.write_metadata(name, entries)
    }

    /// Closes the current chunk if it spans `now_ns` − start ≥ 1 s (crash safety).
    pub fn poll(&mut self, now_ns: u64) -> Result<(), RecorderError> {
        self.mcap.poll(now_ns)
    }

    /// Per-channel statistics.
    pub fn stats(&self) -> &BTreeMap<String, ChannelStats> {
        &self.stats
    }

    /// Total samples lost over all channels.
    pub fn total_lost(&self) -> u64 {
        self.stats.values().map(|s| s.lost).sum()
    }

    /// Total samples that failed validation over all channels.
    pub fn total_invalid(&self) -> u64 {
        self.stats.values().map(|s| s.invalid).sum()
    }

    /// The recorder's fault count (`Diag.faults`): every way the recording
    /// falls short of what the bus should have carried — samples it could
    /// not write (disk full, file-size limit), samples missing by sequence
    /// gaps, and invalid samples it received. Published as faults so that
    /// report.md's faults column shows a failing recording, not 0.
    pub fn faults(&self) -> u64 {
        self.write_errors + self.total_lost() + self.total_invalid()
    }

    /// Writes the summary and footer.
    pub fn finish(self) -> Result<BTreeMap<String, ChannelStats>, RecorderError> {
        let stats = self.stats;
        self.mcap.finish()?;
        Ok(stats)
    }
}

impl RecordingSink {
    /// Samples whose write failed so far.
    pub fn write_errors(&self) -> u64 {
        self.write_errors
    }

    /// Write failures so far and the first one since the last call.
    pub fn take_write_error(&mut self) -> (u64, Option<RecorderError>) {
        (self.write_errors, self.last_error.take())
    }

    /// Records a bus sample and its Foxglove views, all at the log time
    /// taken as it arrives (before its JSON is written).
    fn record_any<T: Sample>(&mut self, topic: Topic, sample: &T) -> Result<(), RecorderError> {
        let log_ns = self.log_time_ns(sample.header().stamp_ns);
        self.write_typed(topic, sample, log_ns)?;
        let any = sample as &dyn Any;
        if let Some(gt) = any.downcast_ref::<GroundTruth>() {
            self.write_ground_truth_views(gt, log_ns)?;
        } else if let Some(pose) = any.downcast_ref::<Pose>() {
            self.write_pose_view(pose, log_ns)?;
        }
        Ok(())
    }
}

impl SampleVisitor for RecordingSink {
    fn visit<T: Sample>(&mut self, topic: Topic, sample: &T) {
        if let Err(e) = self.record_any(topic, sample) {
            self.write_errors += 1;
            // The first failure since the last take is the cause; later
            // ones (the writer refuses to go on after a failed write) are not.
            self.last_error.get_or_insert(e);
        }
    }
}
