//! Field kinds a sample may contain, with their JSON encoding, JSON schema and
//! finiteness check. The recorder writes every channel as `json` with a
//! `jsonschema`, so every field kind must describe itself.

use crate::json_read::{number, JsonValue};
use iceoryx2::prelude::ZeroCopySend;
use std::fmt::Write;

/// One kind of field inside a `#[repr(C)]` sample.
pub trait Field: Copy {
    /// An all-zero value (samples are zero-initialised, never partially filled).
    fn zero() -> Self;
    /// JSON schema of the field, with its unit and description.
    fn schema(unit: &str, doc: &str) -> serde_json::Value;
    /// Appends the JSON encoding of the value.
    fn write_json(&self, out: &mut String);
    /// Reads the value back from its JSON encoding, bit for bit (a
    /// non-finite float, recorded as `null`, reads back as NaN).
    fn read_json(v: &JsonValue<'_>) -> Result<Self, String>;
    /// `false` if any floating-point element is NaN or infinite.
    fn all_finite(&self) -> bool {
        true
    }
    /// `false` if any floating-point element of `values` is NaN or infinite
    /// (arrays check their elements through it, in one pass).
    fn all_finite_slice(values: &[Self]) -> bool {
        values.iter().all(Field::all_finite)
    }
}

/// `true` if every value is finite, without a branch per value so that the
/// compiler can use SIMD: x − x is +0 for every finite x and NaN for NaN and
/// ±∞, and a NaN survives every sum. A receiver checks every float of every
/// sample (4 KiB samples have 507), which an early-exit loop made a measurable
/// part of an IPC hop.
macro_rules! all_finite_lanes {
    ($values:expr, $t:ty, $lanes:literal) => {{
        let mut sums: [$t; $lanes] = [0.0; $lanes];
        let mut chunks = $values.chunks_exact($lanes);
        for chunk in &mut chunks {
            for (sum, x) in sums.iter_mut().zip(chunk) {
                *sum += x - x;
            }
        }
        let tail: $t = chunks.remainder().iter().map(|x| x - x).sum();
        sums.iter().sum::<$t>() + tail == 0.0
    }};
}

fn describe(mut schema: serde_json::Value, unit: &str, doc: &str) -> serde_json::Value {
    let mut text = doc.trim().to_string();
    if !unit.is_empty() {
        if !text.is_empty() {
            text.push(' ');
        }
        let _ = write!(text, "[{unit}]");
    }
    if !text.is_empty() {
        schema["description"] = serde_json::Value::String(text);
    }
    schema
}

fn write_float(value: f64, out: &mut String) {
    if value.is_finite() {
        // `{:?}` prints the shortest representation that round-trips exactly.
        let _ = write!(out, "{value:?}");
    } else {
        // JSON has no NaN; invalid samples are still recorded, as null.
        out.push_str("null");
    }
}

fn read_float(v: &JsonValue<'_>) -> Result<f64, String> {
    match v {
        JsonValue::Null => Ok(f64::NAN),
        v => number(v),
    }
}

impl Field for f64 {
    fn zero() -> Self {
        0.0
    }
    fn schema(unit: &str, doc: &str) -> serde_json::Value {
        describe(serde_json::json!({"type": "number"}), unit, doc)
    }
    fn write_json(&self, out: &mut String) {
        write_float(*self, out);
    }
    fn read_json(v: &JsonValue<'_>) -> Result<Self, String> {
        read_float(v)
    }
    fn all_finite(&self) -> bool {
        self.is_finite()
    }
    fn all_finite_slice(values: &[Self]) -> bool {
        all_finite_lanes!(values, f64, 8)
    }
}

impl Field for f32 {
    fn zero() -> Self {
        0.0
    }
    fn schema(unit: &str, doc: &str) -> serde_json::Value {
        describe(serde_json::json!({"type": "number"}), unit, doc)
    }
    fn write_json(&self, out: &mut String) {
        write_float(f64::from(*self), out);
    }
    fn read_json(v: &JsonValue<'_>) -> Result<Self, String> {
        // Written as the f64 of the f32, which converts back exactly.
        read_float(v).map(|x| x as f32)
    }
    fn all_finite(&self) -> bool {
        self.is_finite()
    }
    fn all_finite_slice(values: &[Self]) -> bool {
        all_finite_lanes!(values, f32, 16)
    }
}

macro_rules! integer_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            fn zero() -> Self {
                0
            }
            fn schema(unit: &str, doc: &str) -> serde_json::Value {
                describe(serde_json::json!({"type": "integer"}), unit, doc)
            }
            fn write_json(&self, out: &mut String) {
                let _ = write!(out, "{self}");
            }
            fn read_json(v: &JsonValue<'_>) -> Result<Self, String> {
                number(v)
            }
        }
    )*};
}
integer_field!(u8, u32, u64, i32, i64);

impl<T: Field, const N: usize> Field for [T; N] {
    fn zero() -> Self {
        [T::zero(); N]
    }
    fn schema(unit: &str, doc: &str) -> serde_json::Value {
        describe(
            serde_json::json!({
                "type": "array",
                "items": T::schema("", ""),
                "minItems": N,
                "maxItems": N,
            }),
            unit,
            doc,
        )
    }
    fn write_json(&self, out: &mut String) {
        out.push('[');
        for (i, v) in self.iter().enumerate() {
            if i > 0 {
                out.push(',');
            }
            v.write_json(out);
        }
        out.push(']');
    }
    fn read_json(v: &JsonValue<'_>) -> Result<Self, String> {
        let JsonValue::Array(items) = v else {
            return Err(format!("expected an array of {N}, found {}", v.kind()));
        };
        if items.len() != N {
            return Err(format!("expected {N} elements, found {}", items.len()));
        }
        let mut out = [T::zero(); N];
        for (i, (slot, item)) in out.iter_mut().zip(items).enumerate() {
            *slot = T::read_json(item).map_err(|e| format!("[{i}]: {e}"))?;
        }
        Ok(out)
    }
    fn all_finite(&self) -> bool {
        T::all_finite_slice(self)
    }
    fn all_finite_slice(values: &[Self]) -> bool {
        T::all_finite_slice(values.as_flattened())
    }
}

/// A fixed-capacity, NUL-padded UTF-8 name (process names in diagnostics).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
pub struct FixedName {
    bytes: [u8; 32],
}

impl FixedName {
    /// Capacity in bytes.
    pub const CAPACITY: usize = 32;

    /// Stores `name`, truncated at a character boundary to the capacity.
    pub fn new(name: &str) -> Self {
        let mut bytes = [0u8; 32];
        let mut end = name.len().min(Self::CAPACITY);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        bytes[..end].copy_from_slice(&name.as_bytes()[..end]);
        Self { bytes }
    }

    /// The stored name.
    pub fn as_str(&self) -> &str {
        let len = self
            .bytes
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(Self::CAPACITY);
        std::str::from_utf8(&self.bytes[..len]).unwrap_or("")
    }
}

impl Field for FixedName {
    fn zero() -> Self {
        Self { bytes: [0; 32] }
    }
    fn schema(unit: &str, doc: &str) -> serde_json::Value {
        describe(
            serde_json::json!({"type": "string", "maxLength": Self::CAPACITY}),
            unit,
            doc,
        )
    }
    fn write_json(&self, out: &mut String) {
        out.push_str(&serde_json::Value::String(self.as_str().to_string()).to_string());
    }
    fn read_json(v: &JsonValue<'_>) -> Result<Self, String> {
        match v {
            JsonValue::String(s) if s.len() <= Self::CAPACITY => Ok(Self::new(s)),
            JsonValue::String(s) => Err(format!(
                "name of {} bytes, at most {}",
                s.len(),
                Self::CAPACITY
            )),
            other => Err(format!("expected a string, found {}", other.kind())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_non_finite_value_is_found_wherever_it_lies() {
        let finite = [
            0.0,
            -0.0,
            1.5,
            -2.0,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
        ];
        for len in (0..40).chain([507]) {
            let values: Vec<f64> = (0..len).map(|i| finite[i % finite.len()]).collect();
            assert!(f64::all_finite_slice(&values), "length {len}");
            for at in 0..len {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut v = values.clone();
                    v[at] = bad;
                    assert!(!f64::all_finite_slice(&v), "{bad} at {at} of {len}");
                }
            }
        }
    }

    #[test]
    fn f32_and_nested_arrays_are_checked_element_by_element() {
        let mut a = [1.0f32; 37];
        assert!(a.all_finite());
        a[36] = f32::NAN;
        assert!(!a.all_finite());
        let mut points = [[0.25f64; 3]; 64];
        assert!(points.all_finite());
        points[63][2] = f64::INFINITY;
        assert!(!points.all_finite());
        assert!([7u32; 5].all_finite());
    }
}
