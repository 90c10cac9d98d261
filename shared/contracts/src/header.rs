//! The header every sample starts with.

use crate::field::Field;
use iceoryx2::prelude::ZeroCopySend;

/// Bits of [`Header::flags`].
pub mod flags {
    /// The producer considers the content usable.
    pub const VALID: u32 = 1 << 0;
    /// Produced by a simulator (hal_sim or an in-process run).
    pub const SIMULATED: u32 = 1 << 1;
    /// The producer is in its safe state (zero torque, hold, damping).
    pub const SAFE_STATE: u32 = 1 << 2;
    /// An input was older than its timeout when this sample was computed.
    pub const STALE_INPUT: u32 = 1 << 3;
    /// The producer counted a fault in this cycle (bad input, solver failure).
    pub const FAULT: u32 = 1 << 4;
    /// Stamped on simulated lockstep time rather than CLOCK_MONOTONIC.
    pub const LOCKSTEP: u32 = 1 << 5;
    /// A reference is being held (e.g. steering near a kinematic singularity).
    pub const HOLDING: u32 = 1 << 6;
}

/// Common header: sequence, stamps, source, validity.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
pub struct Header {
    /// Per-publisher sequence number, starting at 1; gaps mean lost samples.
    pub seq: u64,
    /// Time the sample refers to, ns (CLOCK_MONOTONIC, or simulated time in lockstep).
    pub stamp_ns: u64,
    /// HAL tick (1 kHz) this sample was computed at or for.
    pub tick: u64,
    /// Stamp of the newest HAL state this sample was computed from, ns (0 if none);
    /// the HAL measures end-to-end latency from it.
    pub input_stamp_ns: u64,
    /// Producing process, see [`crate::ids::SourceId`].
    pub source_id: u32,
    /// Bit set of [`flags`].
    pub flags: u32,
}

impl Header {
    /// `true` if the `VALID` flag is set.
    pub fn is_valid(&self) -> bool {
        self.flags & flags::VALID != 0
    }

    /// The freshness rule every consumer applies to an input at `tick`:
    /// valid, and computed at most `timeout_ticks` ticks ago
    /// ([`is_fresh_tick`]).
    pub fn is_fresh_at(&self, tick: u64, timeout_ticks: u64) -> bool {
        self.is_valid() && is_fresh_tick(self.tick, tick, timeout_ticks)
    }
}

/// A sample of `sample_tick` is fresh at `tick` if it is at most
/// `timeout_ticks` old. A sample stamped ahead of `tick` (a producer of the
/// same tick in lockstep) counts as age 0.
pub fn is_fresh_tick(sample_tick: u64, tick: u64, timeout_ticks: u64) -> bool {
    tick.saturating_sub(sample_tick) <= timeout_ticks
}

impl Field for Header {
    fn zero() -> Self {
        Self::default()
    }
    fn schema(_unit: &str, doc: &str) -> serde_json::Value {
        serde_json::json!({
            "type": "object",
            "description": if doc.is_empty() { "Common sample header" } else { doc },
            "properties": {
                "seq": u64::schema("", "Per-publisher sequence number; gaps mean lost samples"),
                "stamp_ns": u64::schema("ns", "Time the sample refers to (monotonic or simulated)"),
                "tick": u64::schema("", "HAL tick (1 kHz) the sample belongs to"),
                "input_stamp_ns": u64::schema("ns", "Stamp of the HAL state it was computed from"),
                "source_id": u32::schema("", "Producing process id"),
                "flags": u32::schema("", "Bit set: 1 valid, 2 simulated, 4 safe state, 8 stale input, 16 fault, 32 lockstep, 64 holding"),
            },
            "required": ["seq", "stamp_ns", "tick", "input_stamp_ns", "source_id", "flags"],
        })
    }
    fn write_json(&self, out: &mut String) {
        use std::fmt::Write;
        let _ = write!(
            out,
            "{{\"seq\":{},\"stamp_ns\":{},\"tick\":{},\"input_stamp_ns\":{},\"source_id\":{},\"flags\":{}}}",
            self.seq, self.stamp_ns, self.tick, self.input_stamp_ns, self.source_id, self.flags
        );
    }
    fn read_json(v: &crate::json_read::JsonValue<'_>) -> Result<Self, String> {
        use crate::json_read::number;
        let field = |name: &str| {
            v.get(name)
                .ok_or_else(|| format!("header: missing `{name}`"))
        };
        let read = |name: &str| {
            field(name).and_then(|f| number::<u64>(f).map_err(|e| format!("header.{name}: {e}")))
        };
        let read32 = |name: &str| {
            field(name).and_then(|f| number::<u32>(f).map_err(|e| format!("header.{name}: {e}")))
        };
        Ok(Self {
            seq: read("seq")?,
            stamp_ns: read("stamp_ns")?,
            tick: read("tick")?,
            input_stamp_ns: read("input_stamp_ns")?,
            source_id: read32("source_id")?,
            flags: read32("flags")?,
        })
    }
}

#[cfg(test)]
mod freshness_tests {
    use super::*;

    #[test]
    fn fresh_means_valid_and_at_most_the_timeout_old() {
        let h = Header {
            tick: 100,
            flags: flags::VALID,
            ..Header::default()
        };
        assert!(h.is_fresh_at(100, 0));
        assert!(h.is_fresh_at(105, 5));
        assert!(!h.is_fresh_at(106, 5));
        // Ahead of the consumer's tick: age 0.
        assert!(h.is_fresh_at(99, 0));
        let invalid = Header { flags: 0, ..h };
        assert!(!invalid.is_fresh_at(100, 5));
        assert!(is_fresh_tick(7, 9, 2) && !is_fresh_tick(7, 10, 2));
    }
}
