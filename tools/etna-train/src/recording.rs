//! The `etna/obc/lbmpc` channel of a recorded drive: one [`LbmpcRecord`] per
//! MPC cycle, read by the JSON field names of the `LbmpcStatus` sample.

use etna_learning::{CycleRecord, HORIZON};
use etna_telemetry::read_recording;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Topic of the LB-MPC status, one message per MPC cycle.
pub const LBMPC_TOPIC: &str = "etna/obc/lbmpc";

/// `mode` of a cycle in which only the NLC ran (no MPC prediction).
pub const MODE_NLC: u32 = 0;
/// `flags` bit: the QP was infeasible, the NLC alone acted this cycle.
pub const FLAG_QP_INFEASIBLE: u32 = 1;

/// One MPC cycle as recorded (the fields the training uses).
#[derive(Debug, Clone, PartialEq)]
pub struct LbmpcRecord {
    /// Time of the cycle, s (header stamp, else the log time).
    pub t: f64,
    /// 0 nlc, 1 mpc, 2 lbmpc_open, 3 lbmpc_closed.
    pub mode: u32,
    /// Bit set: 0 QP infeasible, 1 NN late/absent, 2 stale feedback.
    pub flags: u32,
    /// What the network sees of the cycle: error, predictions, u_nlc, v_des, telemetry.
    pub cycle: CycleRecord,
}

impl LbmpcRecord {
    /// `true` if the MPC produced this cycle's prediction (not NLC mode, QP feasible).
    pub fn has_mpc_prediction(&self) -> bool {
        self.mode != MODE_NLC && self.flags & FLAG_QP_INFEASIBLE == 0
    }
}

/// Why a recording cannot be used for training.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingError {
    /// Recording file.
    pub path: PathBuf,
    /// What is wrong, and where.
    pub reason: String,
}

impl std::fmt::Display for RecordingError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for RecordingError {}

/// Reads every `etna/obc/lbmpc` message of `path` in file order. Refuses a
/// file without the channel, a message that is not the expected JSON, and a
/// NaN row (the recorder writes NaN and ±∞ as `null`), naming the record
/// (its index on the channel) and its time.
pub fn read_lbmpc_records(path: impl AsRef<Path>) -> Result<Vec<LbmpcRecord>, RecordingError> {
    let path = path.as_ref();
    let fail = |reason: String| RecordingError {
        path: path.to_path_buf(),
        reason,
    };
    let recording = read_recording(path).map_err(|e| fail(e.reason))?;
    if !recording.channels.iter().any(|c| c.topic == LBMPC_TOPIC) {
        let topics: Vec<&str> = recording
            .channels
            .iter()
            .map(|c| c.topic.as_str())
            .collect();
        return Err(fail(format!(
            "no {LBMPC_TOPIC} channel (channels: {}); record a drive with the lbmpc process in MPC or LB-MPC mode",
            if topics.is_empty() {
                "none".to_string()
            } else {
                topics.join(", ")
            }
        )));
    }
    recording
        .on_topic(LBMPC_TOPIC)
        .enumerate()
        .map(|(index, message)| {
            let t_log = message.log_time_ns as f64 * 1e-9;
            parse_record(&message.payload, t_log).map_err(|reason| {
                fail(format!(
                    "{LBMPC_TOPIC} record {index} (t = {t_log:.3} s): {reason}"
                ))
            })
        })
        .collect()
}

fn parse_record(payload: &[u8], t_log: f64) -> Result<LbmpcRecord, String> {
    let value: Value = serde_json::from_slice(payload).map_err(|e| format!("not JSON: {e}"))?;
    let t = value
        .get("header")
        .and_then(|h| h.get("stamp_ns"))
        .and_then(Value::as_u64)
        .map_or(t_log, |ns| ns as f64 * 1e-9);
    Ok(LbmpcRecord {
        t,
        mode: unsigned(&value, "mode")?,
        flags: unsigned(&value, "flags")?,
        cycle: CycleRecord {
            error: floats::<3>(&value, "error")?,
            predicted: floats::<{ 3 * HORIZON }>(&value, "predicted")?,
            u_nlc: floats::<2>(&value, "u_nlc")?,
            v_des: floats::<{ 2 * HORIZON }>(&value, "v_des")?,
            telemetry: floats::<4>(&value, "telemetry")?,
        },
    })
}

fn unsigned(value: &Value, field: &str) -> Result<u32, String> {
    let v = value
        .get(field)
        .ok_or_else(|| format!("field `{field}` missing"))?;
    v.as_u64()
        .and_then(|x| u32::try_from(x).ok())
        .ok_or_else(|| format!("field `{field}` is {v}, not an unsigned 32-bit integer"))
}

fn floats<const N: usize>(value: &Value, field: &str) -> Result<[f64; N], String> {
    let v = value
        .get(field)
        .ok_or_else(|| format!("field `{field}` missing"))?;
    let items = v
        .as_array()
        .filter(|a| a.len() == N)
        .ok_or_else(|| format!("field `{field}` is not an array of {N} numbers"))?;
    let mut out = [0.0; N];
    for (i, (slot, item)) in out.iter_mut().zip(items).enumerate() {
        *slot = match item {
            Value::Null => {
                return Err(format!(
                    "NaN row: `{field}`[{i}] is null (NaN or infinite when recorded)"
                ))
            }
            other => other
                .as_f64()
                .ok_or_else(|| format!("`{field}`[{i}] is {other}, not a number"))?,
        };
    }
    Ok(out)
}
