//! `[planner]` of a scenario: how the trajectory window is published.

use serde::Deserialize;

/// `[planner]`: publication rate and window spacing.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSection {
    /// Publication rate, Hz (divides 1000).
    pub rate_hz: u32,
    /// Spacing of the window points, s.
    pub window_dt_s: f64,
}

impl Default for PlannerSection {
    fn default() -> Self {
        Self {
            rate_hz: 10,
            window_dt_s: 0.02,
        }
    }
}
