//! `[arm]` of a scenario: the arm controllers of the RTC arm loop (joint
//! hold, GTC of §3.4), how it switches between them, and the desired motion
//! and mode schedule the OBC planner publishes. Both processes parse the
//! same section, so they agree on it.
//!
//! ```toml
//! [arm]
//! initial_mode = "hold"
//! switch_blend_s = 0.2          # bumpless: torque blended over this time
//! reference_timeout_s = 0.02
//! observer_gain = 25.0          # 1/s, Exp. 3.11
//! [arm.hold]                    # JointPdConfig
//! [arm.gtc]                     # GtcConfig; absent: no GTC mode
//! [arm.whole_body]              # WholeBodySection; absent: no whole-body mode
//! [arm.whole_body_tracking]     # WholeBodyTrackingSection; absent: no tracking mode
//! [arm.reference]
//! kind = "sinusoid"             # "none" | "setpoint" | "sinusoid"
//! [[arm.mode_schedule]]
//! at_s = 0.5
//! mode = "gtc"
//! ```

use crate::arm_pd::JointPdConfig;
use crate::arm_reference::ArmReferenceConfig;
use crate::gtc::GtcConfig;
use crate::parameter::{positive, InvalidParameter};
use crate::whole_body::WholeBodySection;
use crate::whole_body_tracking::WholeBodyTrackingSection;
use serde::Deserialize;

/// An arm controller mode, as the scenario and the CLI name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmModeName {
    /// Joint PD with gravity compensation around the pose at the switch.
    #[default]
    Hold,
    /// Joint-space tracking control, Eq. (3.95).
    Gtc,
    /// Whole-body Cartesian impedance, §3.2.
    WholeBody,
    /// Whole-body tracking with implicit steering, §3.3.
    WholeBodyTracking,
}

/// One scheduled mode request of the planner.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmModeSwitch {
    /// When the planner sends the request, s since the run started.
    pub at_s: f64,
    /// The requested mode.
    pub mode: ArmModeName,
}

/// `[arm]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSection {
    /// Mode at start. Only `"hold"`: the other modes need a reference, which
    /// cannot be fresh before the first tick; request them by `mode_schedule`.
    pub initial_mode: ArmModeName,
    /// The arm model the controllers use: `"lru2"` (the built-in Jaco2).
    pub model: String,
    /// Joint hold gains.
    pub hold: JointPdConfig,
    /// Hold with the model's gravity torque g(η) (2.25) as feed-forward.
    pub gravity_compensation: bool,
    /// GTC gains; absent: the GTC mode is unavailable (requests are refused).
    pub gtc: Option<GtcConfig>,
    /// Whole-body impedance (§3.2); absent: the mode is unavailable.
    pub whole_body: Option<WholeBodySection>,
    /// Whole-body tracking (§3.3); absent: the mode is unavailable.
    pub whole_body_tracking: Option<WholeBodyTrackingSection>,
    /// Gain of the momentum observer, 1/s (Exp. 3.11: 25). The observer
    /// runs when `gtc` is given.
    pub observer_gain: f64,
    /// Duration of a bumpless switch: the commanded torque moves from the
    /// old law's to the new law's with a C¹ blend over this time, s.
    pub switch_blend_s: f64,
    /// A reference older than this is stale: a switch to a mode that needs
    /// it is refused, and a running GTC falls back to hold, s.
    pub reference_timeout_s: f64,
    /// Desired motion published by the planner.
    pub reference: ArmReferenceConfig,
    /// Mode requests published by the planner.
    pub mode_schedule: Vec<ArmModeSwitch>,
}

impl Default for ArmSection {
    fn default() -> Self {
        Self {
            initial_mode: ArmModeName::Hold,
            model: "lru2".into(),
            hold: JointPdConfig::default(),
            gravity_compensation: true,
            gtc: None,
            whole_body: None,
            whole_body_tracking: None,
            observer_gain: crate::gtc::EXP_3_11_OBSERVER_GAIN,
            switch_blend_s: 0.2,
            reference_timeout_s: 0.02,
            reference: ArmReferenceConfig::None,
            mode_schedule: Vec::new(),
        }
    }
}

impl ArmSection {
    /// Checks every value for an arm of `n` joints; the error names the key.
    pub fn validate(&self, n: usize) -> Result<(), InvalidParameter> {
        if self.initial_mode != ArmModeName::Hold {
            return Err(InvalidParameter::new(
                "initial_mode",
                "only \"hold\" can be the initial mode (the others need a fresh reference): \
                 request them with [[arm.mode_schedule]]",
            ));
        }
        if self.model != "lru2" {
            return Err(InvalidParameter::new(
                "model",
                format!("{:?} is not a known arm model (\"lru2\")", self.model),
            ));
        }
        self.hold.validate()?;
        if let Some(g) = &self.gtc {
            g.validate(n)?;
        }
        if let Some(w) = &self.whole_body {
            w.validate()?;
        }
        if let Some(w) = &self.whole_body_tracking {
            w.validate()?;
        }
        positive("observer_gain", self.observer_gain)?;
        if !(self.switch_blend_s.is_finite() && self.switch_blend_s >= 0.0) {
            return Err(InvalidParameter::new(
                "switch_blend_s",
                format!("must be ≥ 0, got {}", self.switch_blend_s),
            ));
        }
        positive("reference_timeout_s", self.reference_timeout_s)?;
        self.reference.validate(n)?;
        let mut last = f64::NEG_INFINITY;
        for s in &self.mode_schedule {
            if !(s.at_s.is_finite() && s.at_s >= 0.0 && s.at_s > last) {
                return Err(InvalidParameter::new(
                    "at_s",
                    format!(
                        "mode_schedule times must be ≥ 0 and increasing, got {} after {last}",
                        s.at_s
                    ),
                ));
            }
            last = s.at_s;
            if s.mode == ArmModeName::WholeBody && self.whole_body.is_none() {
                return Err(InvalidParameter::new(
                    "mode",
                    format!(
                        "mode_schedule asks for \"whole_body\" at {} s but [arm.whole_body] is absent",
                        s.at_s
                    ),
                ));
            }
            if s.mode == ArmModeName::Gtc && !self.reference.is_some() {
                return Err(InvalidParameter::new(
                    "mode",
                    format!(
                        "mode_schedule asks for \"gtc\" at {} s but [arm.reference] is none",
                        s.at_s
                    ),
                ));
            }
        }
        Ok(())
    }

    /// True if the planner publishes arm samples (a reference or mode requests).
    pub fn planner_publishes(&self) -> bool {
        self.reference.is_some() || !self.mode_schedule.is_empty() || self.streams_task_trajectory()
    }

    /// The planner streams the whole-body tracking mode's end-effector
    /// trajectory (`trajectory_source = "obc"`).
    pub fn streams_task_trajectory(&self) -> bool {
        self.whole_body_tracking.as_ref().is_some_and(|w| {
            w.trajectory_source == crate::whole_body_tracking::TrajectorySource::Obc
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> ArmSection {
        let t: toml::Table = toml::from_str(text).unwrap();
        t["arm"].clone().try_into().unwrap()
    }

    #[test]
    fn defaults_hold_with_gravity_and_no_gtc() {
        let s = ArmSection::default();
        s.validate(6).unwrap();
        assert!(s.gravity_compensation && s.gtc.is_none() && !s.planner_publishes());
    }

    #[test]
    fn a_schedule_parses_and_bad_orders_name_their_key() {
        let s = parse(
            "[arm]\n[arm.gtc]\nlaw = \"slc\"\n[arm.reference]\nkind = \"setpoint\"\n\
             [[arm.mode_schedule]]\nat_s = 0.5\nmode = \"gtc\"\n\
             [[arm.mode_schedule]]\nat_s = 2.0\nmode = \"hold\"\n",
        );
        s.validate(6).unwrap();
        assert_eq!(s.mode_schedule[0].mode, ArmModeName::Gtc);
        let s = parse(
            "[arm]\n[arm.reference]\nkind = \"setpoint\"\n\
             [[arm.mode_schedule]]\nat_s = 2.0\nmode = \"gtc\"\n\
             [[arm.mode_schedule]]\nat_s = 1.0\nmode = \"hold\"\n",
        );
        assert_eq!(s.validate(6).unwrap_err().key, "at_s");
        let s = parse("[arm]\n[[arm.mode_schedule]]\nat_s = 1.0\nmode = \"gtc\"\n");
        assert_eq!(s.validate(6).unwrap_err().key, "mode");
        let s = parse("[arm]\ninitial_mode = \"gtc\"\n");
        assert_eq!(s.validate(6).unwrap_err().key, "initial_mode");
    }
}
