//! Semantic validation errors of controller configurations.

use std::fmt;
use std::path::Path;

/// A configuration value that parses but is not admissible.
///
/// `key` is the TOML key, so a service can place the error in its file with
/// [`InvalidParameter::into_config_error`].
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidParameter {
    /// The offending key (last segment of the TOML path).
    pub key: &'static str,
    /// Why it is refused.
    pub reason: String,
}

impl InvalidParameter {
    /// A refusal of `key` for `reason`.
    pub fn new(key: &'static str, reason: impl Into<String>) -> Self {
        Self {
            key,
            reason: reason.into(),
        }
    }

    /// The same error placed at the line of `key` in the TOML `text` of `file`.
    pub fn into_config_error(self, file: &Path, text: &str) -> etna_config::ConfigError {
        etna_config::ConfigError::at_key(
            file,
            text,
            self.key,
            format!("`{}`: {}", self.key, self.reason),
        )
    }
}

impl fmt::Display for InvalidParameter {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}`: {}", self.key, self.reason)
    }
}

impl std::error::Error for InvalidParameter {}

/// Refuses `value` unless it is finite and > 0.
pub(crate) fn positive(key: &'static str, value: f64) -> Result<(), InvalidParameter> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(InvalidParameter::new(
            key,
            format!("must be finite and > 0, got {value}"),
        ))
    }
}

/// Refuses `value` unless it is finite and ≥ 0.
pub(crate) fn non_negative(key: &'static str, value: f64) -> Result<(), InvalidParameter> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(InvalidParameter::new(
            key,
            format!("must be finite and ≥ 0, got {value}"),
        ))
    }
}

pub use etna_model::angle::wrap_angle;
