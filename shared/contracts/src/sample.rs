//! The `Sample` trait and the `sample!` macro that declares sample types.

use crate::header::Header;

/// Why a sample was refused at a process boundary.
#[derive(Debug, Clone, PartialEq)]
pub struct SampleError {
    /// Type name of the sample.
    pub type_name: &'static str,
    /// Offending field (dotted path).
    pub field: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

impl std::fmt::Display for SampleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}: {}", self.type_name, self.field, self.reason)
    }
}

impl std::error::Error for SampleError {}

/// Type-specific range checks beyond finiteness (limits, enums, counts).
pub trait RangeCheck {
    /// Returns the first out-of-range field.
    fn check_ranges(&self) -> Result<(), SampleError> {
        Ok(())
    }
}

/// A fixed-size sample that crosses a process boundary.
pub trait Sample: Copy + Send + Sync + std::fmt::Debug + 'static + RangeCheck {
    /// Schema name written to the recording (e.g. `etna.PlatformState`).
    const TYPE_NAME: &'static str;
    /// An all-zero sample.
    fn zeroed() -> Self;
    /// The common header.
    fn header(&self) -> &Header;
    /// The common header, mutable.
    fn header_mut(&mut self) -> &mut Header;
    /// JSON schema (draft 2020-12) of the JSON encoding, with units per field.
    fn json_schema() -> serde_json::Value;
    /// Appends the JSON encoding of the sample to `out`.
    fn write_json(&self, out: &mut String);
    /// Reads a sample back from its JSON encoding ([`Sample::write_json`])
    /// bit for bit; the field that does not fit is named. Not validated: a
    /// recorded invalid sample reads back as it was (non-finite floats as NaN).
    fn read_json(value: &crate::json_read::JsonValue<'_>) -> Result<Self, SampleError>;
    /// Name of the first field holding NaN or ±Inf, if any.
    fn first_non_finite(&self) -> Option<&'static str>;

    /// Validates a sample received from another process: every float finite,
    /// then the type's range checks.
    fn validate(&self) -> Result<(), SampleError> {
        if let Some(field) = self.first_non_finite() {
            return Err(SampleError {
                type_name: Self::TYPE_NAME,
                field,
                reason: "NaN or infinite value".into(),
            });
        }
        self.check_ranges()
    }

    /// [`Sample::read_json`] of a JSON text.
    fn from_json(text: &str) -> Result<Self, SampleError> {
        let value = crate::json_read::JsonValue::parse(text).map_err(|reason| SampleError {
            type_name: Self::TYPE_NAME,
            field: "",
            reason: format!("not JSON: {reason}"),
        })?;
        Self::read_json(&value)
    }

    /// The JSON encoding as a new string.
    fn to_json(&self) -> String {
        let mut s = String::with_capacity(256);
        self.write_json(&mut s);
        s
    }
}

/// Declares a `#[repr(C)]` zero-copy sample type with a header, units and docs.
///
/// ```ignore
/// sample! {
///     /// Doc of the type.
///     pub struct VelocityCmd = "etna.VelocityCmd", size 64 {
///         /// Body velocity (v_x, v_y, ω), Eq. (2.2).
///         velocity: [f64; 3] => "m/s, m/s, rad/s",
///     }
/// }
/// ```
#[macro_export]
macro_rules! sample {
    (
        $(#[doc = $tdoc:literal])*
        pub struct $name:ident = $type_name:literal, size $size:literal {
            $( $(#[doc = $doc:literal])* $field:ident : $ty:ty => $unit:literal ),* $(,)?
        }
    ) => {
        $(#[doc = $tdoc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[type_name($type_name)]
        pub struct $name {
            /// Common header.
            pub header: $crate::header::Header,
            $( $(#[doc = $doc])* pub $field: $ty, )*
        }

        const _: () = assert!(
            ::core::mem::size_of::<$name>() == $size,
            concat!("size of ", stringify!($name), " changed: update the contract version")
        );

        impl Default for $name {
            fn default() -> Self {
                <Self as $crate::sample::Sample>::zeroed()
            }
        }

        impl $crate::sample::Sample for $name {
            const TYPE_NAME: &'static str = $type_name;

            fn zeroed() -> Self {
                Self {
                    header: $crate::header::Header::default(),
                    $( $field: <$ty as $crate::field::Field>::zero(), )*
                }
            }
            fn header(&self) -> &$crate::header::Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut $crate::header::Header {
                &mut self.header
            }
            fn json_schema() -> serde_json::Value {
                let mut properties = serde_json::Map::new();
                properties.insert(
                    "header".to_string(),
                    <$crate::header::Header as $crate::field::Field>::schema("", ""),
                );
                $(
                    properties.insert(
                        stringify!($field).to_string(),
                        <$ty as $crate::field::Field>::schema(
                            $unit,
                            concat!($($doc),*),
                        ),
                    );
                )*
                serde_json::json!({
                    "$schema": "https://json-schema.org/draft/2020-12/schema",
                    "title": $type_name,
                    "description": concat!($($tdoc),*).trim(),
                    "type": "object",
                    "properties": properties,
                    "required": ["header" $(, stringify!($field))*],
                })
            }
            fn write_json(&self, out: &mut String) {
                out.push_str("{\"header\":");
                <$crate::header::Header as $crate::field::Field>::write_json(&self.header, out);
                $(
                    out.push_str(concat!(",\"", stringify!($field), "\":"));
                    <$ty as $crate::field::Field>::write_json(&self.$field, out);
                )*
                out.push('}');
            }
            fn read_json(
                value: &$crate::json_read::JsonValue<'_>,
            ) -> ::std::result::Result<Self, $crate::sample::SampleError> {
                fn read<T: $crate::field::Field>(
                    value: &$crate::json_read::JsonValue<'_>,
                    field: &'static str,
                ) -> ::std::result::Result<T, $crate::sample::SampleError> {
                    let fail = |reason: String| $crate::sample::SampleError {
                        type_name: $type_name,
                        field,
                        reason,
                    };
                    let v = value
                        .get(field)
                        .ok_or_else(|| fail("missing".to_string()))?;
                    T::read_json(v).map_err(fail)
                }
                if !matches!(value, $crate::json_read::JsonValue::Object(_)) {
                    return Err($crate::sample::SampleError {
                        type_name: $type_name,
                        field: "",
                        reason: format!("expected an object, found {}", value.kind()),
                    });
                }
                Ok(Self {
                    header: read(value, "header")?,
                    $( $field: read(value, stringify!($field))?, )*
                })
            }
            fn first_non_finite(&self) -> Option<&'static str> {
                $(
                    if !<$ty as $crate::field::Field>::all_finite(&self.$field) {
                        return Some(stringify!($field));
                    }
                )*
                None
            }
        }
    };
}
