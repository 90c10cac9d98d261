//! `[wheels]` of a scenario: the wheel torque interface.

use serde::Deserialize;

/// `[wheels]`: the wheel interface.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelSection {
    /// A velocity command older than this stops the wheels, s.
    pub command_timeout_s: f64,
}

impl Default for WheelSection {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.1,
        }
    }
}
