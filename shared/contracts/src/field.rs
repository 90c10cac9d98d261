//! Field kinds a sample may contain, with their JSON encoding, JSON schema and
//! finiteness check. The recorder writes every channel as `json` with a
//! `jsonschema`, so every field kind must describe itself.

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
    /// `false` if any floating-point element is NaN or infinite.
    fn all_finite(&self) -> bool {
        true
    }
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
    fn all_finite(&self) -> bool {
        self.is_finite()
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
    fn all_finite(&self) -> bool {
        self.is_finite()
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
    fn all_finite(&self) -> bool {
        self.iter().all(Field::all_finite)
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
}
