//! What a calibration needs from a recorded drive (MCAP, JSON channels as
//! the etna recorder writes them, from the simulator or the rover):
//!
//! - `etna/hal/platform_state` (1 kHz): measured steering angles, wheel
//!   speeds and bogie angles → the wheel-odometry twist v̄ (Eq. 2.9) and ρ̄;
//! - `etna/hal/imu` (100 Hz): roll and pitch → the gravity components F;
//! - `etna/hal/ground_truth` (optional): the true path, for the plots and
//!   for the simulated endpoint measurements of `campaign`.
//!
//! Only these channels are decoded (a drive's recording holds every topic).

use mcap::read::{ChunkReader, LinearReader, Options};
use mcap::records::Record;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Topic of the platform state.
pub const PLATFORM_STATE: &str = "etna/hal/platform_state";
/// Topic of the IMU.
pub const IMU: &str = "etna/hal/imu";
/// Topic of the ground truth.
pub const GROUND_TRUTH: &str = "etna/hal/ground_truth";

/// One platform-state sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSample {
    /// Recording time (tick × 1 ms), s.
    pub t: f64,
    /// Measured steering angles φ_i, rad.
    pub steering_angle: [f64; 4],
    /// Wheel speeds ω_w,i, rad/s.
    pub wheel_speed: [f64; 4],
    /// Bogie angles ρ_1, ρ_2, rad.
    pub bogie_angle: [f64; 2],
}

/// One attitude sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSample {
    /// Recording time, s.
    pub t: f64,
    /// Roll, rad.
    pub roll: f64,
    /// Pitch, rad.
    pub pitch: f64,
}

/// One ground-truth sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseSample {
    /// Recording time, s.
    pub t: f64,
    /// (x, y, θ), m, m, rad.
    pub pose: [f64; 3],
}

/// The channels of a drive, each in time order.
#[derive(Debug, Clone, Default)]
pub struct DriveRecording {
    /// The file.
    pub path: PathBuf,
    /// Platform states.
    pub wheels: Vec<WheelSample>,
    /// IMU attitudes.
    pub attitude: Vec<AttitudeSample>,
    /// Ground truth (empty if the recording has none).
    pub ground_truth: Vec<PoseSample>,
}

#[derive(Deserialize)]
struct HeaderJson {
    tick: u64,
}

#[derive(Deserialize)]
struct PlatformStateJson {
    header: HeaderJson,
    steering_angle: [f64; 4],
    wheel_speed: [f64; 4],
    bogie_angle: [f64; 2],
}

#[derive(Deserialize)]
struct OrientationJson {
    header: HeaderJson,
    orientation_rpy: [f64; 3],
}

#[derive(Deserialize)]
struct GroundTruthJson {
    header: HeaderJson,
    position: [f64; 3],
    orientation_rpy: [f64; 3],
}

/// Why a recording cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub reason: String,
}

impl std::fmt::Display for RecordingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for RecordingError {}

fn tick_time(tick: u64) -> f64 {
    tick as f64 * etna_contracts::TICK_S
}

impl DriveRecording {
    /// Reads the channels of a drive; a missing channel is named.
    pub fn read(path: &Path) -> Result<Self, RecordingError> {
        let fail = |reason: String| RecordingError {
            path: path.to_path_buf(),
            reason,
        };
        let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read: {e}")))?;
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(fail("not an MCAP file (bad start magic)".into()));
        }
        let reader = LinearReader::new_with_options(&bytes, Options::IgnoreEndMagic.into())
            .map_err(|e| fail(e.to_string()))?;
        let mut out = Self {
            path: path.to_path_buf(),
            ..Self::default()
        };
        let mut topics: BTreeMap<u16, String> = BTreeMap::new();
        for record in reader {
            match record.map_err(|e| fail(format!("damaged record: {e}")))? {
                Record::DataEnd(_) => break,
                Record::Chunk { header, data } => {
                    let chunk = ChunkReader::new(header, &data)
                        .map_err(|e| fail(format!("damaged chunk: {e}")))?;
                    for inner in chunk {
                        let inner = inner.map_err(|e| fail(format!("damaged chunk: {e}")))?;
                        out.take(&mut topics, inner).map_err(fail)?;
                    }
                }
                other => out.take(&mut topics, other).map_err(fail)?,
            }
        }
        let mut missing = Vec::new();
        if out.wheels.is_empty() {
            missing.push(format!(
                "`{PLATFORM_STATE}` (steering_angle, wheel_speed, bogie_angle: the wheel odometry)"
            ));
        }
        if out.attitude.is_empty() {
            missing.push(format!(
                "`{IMU}` (orientation_rpy: roll and pitch for the slip forces)"
            ));
        }
        if !missing.is_empty() {
            return Err(fail(format!(
                "the recording has no messages on {}",
                missing.join(" and ")
            )));
        }
        out.wheels.sort_by(|a, b| a.t.total_cmp(&b.t));
        out.attitude.sort_by(|a, b| a.t.total_cmp(&b.t));
        out.ground_truth.sort_by(|a, b| a.t.total_cmp(&b.t));
        Ok(out)
    }

    fn take(
        &mut self,
        topics: &mut BTreeMap<u16, String>,
        record: Record<'_>,
    ) -> Result<(), String> {
        match record {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic.clone());
            }
            Record::Message { header, data } => {
                let Some(topic) = topics.get(&header.channel_id) else {
                    return Ok(());
                };
                let bad = |e: serde_json::Error| {
                    format!(
                        "message {} on `{topic}` lacks a field: {e}",
                        header.sequence
                    )
                };
                match topic.as_str() {
                    PLATFORM_STATE => {
                        let m: PlatformStateJson = serde_json::from_slice(&data).map_err(bad)?;
                        self.wheels.push(WheelSample {
                            t: tick_time(m.header.tick),
                            steering_angle: m.steering_angle,
                            wheel_speed: m.wheel_speed,
                            bogie_angle: m.bogie_angle,
                        });
                    }
                    IMU => {
                        let m: OrientationJson = serde_json::from_slice(&data).map_err(bad)?;
                        self.attitude.push(AttitudeSample {
                            t: tick_time(m.header.tick),
                            roll: m.orientation_rpy[0],
                            pitch: m.orientation_rpy[1],
                        });
                    }
                    GROUND_TRUTH => {
                        let m: GroundTruthJson = serde_json::from_slice(&data).map_err(bad)?;
                        self.ground_truth.push(PoseSample {
                            t: tick_time(m.header.tick),
                            pose: [m.position[0], m.position[1], m.orientation_rpy[2]],
                        });
                    }
                    _ => {}
                }
            }
            _ => {}
        }
        Ok(())
    }
}
