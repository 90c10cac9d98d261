//! Slip compensation of a velocity-interface platform controller (§4.1.4,
//! Fig. 4.7): the controller's body-velocity command is adjusted with the
//! enhanced slip estimate v̂_slip (slip-aware wheel odometry against the
//! pose estimator's velocity) and the total slip |s| of Eq. (4.32), both
//! from `etna/obc/slip`.
//!
//! - `compensate`: v_cmd ← v_cmd + v̂_slip, so that the body, which moves
//!   with v = v̄ − v_slip (Eq. 4.1), realises the command — better tracking
//!   at the price of more slip and energy. Each component's correction is
//!   limited to `max_correction`.
//! - `traction` (the variant used in ROBEX, [Mey17]): while |s| exceeds
//!   `traction_target`, the command is scaled by traction_target / |s|
//!   (not below `min_traction_scale`), so that the wheels slip less.
//!
//! The thesis gives the concept, not the laws; these are the simplest laws
//! with the stated objectives.

use crate::parameter::InvalidParameter;
use serde::Deserialize;

/// `[controller] slip_compensation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SlipCompensationMode {
    /// The command goes out unchanged.
    #[default]
    Off,
    /// Add v̂_slip to the command (tracking).
    Compensate,
    /// Reduce the command while |s| is above its target (traction).
    Traction,
}

/// `[controller.slip]`: limits of the slip compensation.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlipCompensationConfig {
    /// Largest correction per component in `compensate` (m/s, m/s, rad/s).
    pub max_correction: [f64; 3],
    /// Total slip |s| (Eq. 4.32) above which `traction` reduces the command.
    pub traction_target: f64,
    /// Smallest scale `traction` applies.
    pub min_traction_scale: f64,
    /// A slip estimate older than this is not used, s.
    pub timeout_s: f64,
}

impl Default for SlipCompensationConfig {
    fn default() -> Self {
        Self {
            max_correction: [0.1, 0.1, 0.1],
            traction_target: 0.1,
            min_traction_scale: 0.3,
            timeout_s: 0.2,
        }
    }
}

impl SlipCompensationConfig {
    /// Refuses limits that are negative, non-finite or out of range.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        if !self
            .max_correction
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0)
        {
            return Err(InvalidParameter::new(
                "max_correction",
                format!("must be finite and ≥ 0, got {:?}", self.max_correction),
            ));
        }
        if !(self.traction_target.is_finite() && self.traction_target > 0.0) {
            return Err(InvalidParameter::new(
                "traction_target",
                format!("must be > 0, got {}", self.traction_target),
            ));
        }
        if !(self.min_traction_scale > 0.0 && self.min_traction_scale <= 1.0) {
            return Err(InvalidParameter::new(
                "min_traction_scale",
                format!("must be in (0, 1], got {}", self.min_traction_scale),
            ));
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            return Err(InvalidParameter::new(
                "timeout_s",
                format!("must be > 0 s, got {}", self.timeout_s),
            ));
        }
        Ok(())
    }
}

/// What the compensation needs of a slip estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipInput {
    /// Enhanced slip estimate v̂_slip (v_x, v_y, ω), body frame.
    pub v_slip: [f64; 3],
    /// Total slip |s|, Eq. (4.32).
    pub total_slip: f64,
}

/// The compensated body-velocity command (v_x, v_y, ω). Without a (finite)
/// slip estimate, or with `Off`, the command is returned unchanged.
pub fn compensate(
    mode: SlipCompensationMode,
    config: &SlipCompensationConfig,
    command: [f64; 3],
    slip: Option<&SlipInput>,
) -> [f64; 3] {
    let Some(s) =
        slip.filter(|s| s.v_slip.iter().all(|v| v.is_finite()) && s.total_slip.is_finite())
    else {
        return command;
    };
    match mode {
        SlipCompensationMode::Off => command,
        SlipCompensationMode::Compensate => std::array::from_fn(|k| {
            let limit = config.max_correction[k];
            command[k] + s.v_slip[k].clamp(-limit, limit)
        }),
        SlipCompensationMode::Traction => {
            let scale = if s.total_slip > config.traction_target {
                (config.traction_target / s.total_slip).max(config.min_traction_scale)
            } else {
                1.0
            };
            command.map(|v| v * scale)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SLIP: SlipInput = SlipInput {
        v_slip: [0.03, -0.2, 0.01],
        total_slip: 0.4,
    };

    #[test]
    fn off_or_without_an_estimate_leaves_the_command() {
        let c = SlipCompensationConfig::default();
        let cmd = [0.3, 0.0, 0.1];
        assert_eq!(
            compensate(SlipCompensationMode::Off, &c, cmd, Some(&SLIP)),
            cmd
        );
        assert_eq!(
            compensate(SlipCompensationMode::Compensate, &c, cmd, None),
            cmd
        );
        let nan = SlipInput {
            v_slip: [f64::NAN, 0.0, 0.0],
            total_slip: 0.1,
        };
        assert_eq!(
            compensate(SlipCompensationMode::Traction, &c, cmd, Some(&nan)),
            cmd
        );
    }

    #[test]
    fn compensate_adds_the_limited_slip_velocity() {
        let c = SlipCompensationConfig::default();
        let out = compensate(
            SlipCompensationMode::Compensate,
            &c,
            [0.3, 0.0, 0.1],
            Some(&SLIP),
        );
        let expected = [0.3 + 0.03, -0.1, 0.1 + 0.01];
        for (o, e) in out.iter().zip(expected) {
            assert!((o - e).abs() < 1e-15, "{out:?} vs {expected:?}");
        }
    }

    #[test]
    fn traction_scales_the_command_down_while_the_slip_is_high() {
        let c = SlipCompensationConfig::default();
        let out = compensate(
            SlipCompensationMode::Traction,
            &c,
            [0.3, 0.0, 0.1],
            Some(&SLIP),
        );
        // |s| = 0.4 > 0.1: scale 0.25, limited to 0.3.
        assert_eq!(out, [0.3 * 0.3, 0.0, 0.1 * 0.3]);
        let low = SlipInput {
            total_slip: 0.05,
            ..SLIP
        };
        let out = compensate(
            SlipCompensationMode::Traction,
            &c,
            [0.3, 0.0, 0.1],
            Some(&low),
        );
        assert_eq!(out, [0.3, 0.0, 0.1]);
        let mid = SlipInput {
            total_slip: 0.2,
            ..SLIP
        };
        let out = compensate(
            SlipCompensationMode::Traction,
            &c,
            [0.3, 0.0, 0.1],
            Some(&mid),
        );
        assert!((out[0] - 0.15).abs() < 1e-15);
    }
}
