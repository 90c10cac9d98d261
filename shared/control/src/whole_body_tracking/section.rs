//! `[arm.whole_body_tracking]` of a scenario: the whole-body tracking mode
//! of the RTC arm loop (§3.3). The end effector tracks the trajectory of
//! [`TaskTrajectoryConfig`] relative to its pose at the switch into the
//! mode; the steering follows from the kinematic stability condition.
//!
//! ```toml
//! [arm.whole_body_tracking]
//! pose_source = "ground_truth"  # or "estimator" (etna/obc/pose)
//! pose_timeout_s = 0.1
//! interface = "torque"          # or "velocity" (3.52)–(3.58)
//! posture_at_switch = true      # η_y,des = the null-space joints at the switch
//! inconsistent_speed = 0.5      # |ν_ref| while the steering is not consistent, m/s
//! trajectory_source = "rtc"     # or "obc": streamed by the planner
//! reference_timeout_s = 0.02    # a streamed sample older than this is a fault
//! null_space_release_s = 0.5    # dropped null-space coordinates fade out (0: at once)
//! [arm.whole_body_tracking.gains]       # WholeBodyTrackingConfig (Table 3.1)
//! [arm.whole_body_tracking.trajectory]  # TaskTrajectoryConfig
//! ```

use super::config::WholeBodyTrackingConfig;
use super::trajectory::{TaskTrajectory, TaskTrajectoryConfig};
use crate::parameter::{positive, InvalidParameter};
use crate::tracking_controller::PoseSource;
use serde::Deserialize;

/// Which platform interface the mode commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlatformInterface {
    /// The torque interface: the reduced wrench τ_ν of (3.74) at φ_ref,
    /// allocated with (3.12)–(3.14).
    #[default]
    Torque,
    /// The velocity interface: (β_ref, κ_ref, ν_ref) to the wheel velocity
    /// controllers; the arm takes the arm rows of (3.74) (Assumption 7).
    Velocity,
}

/// Where the end-effector trajectory is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectorySource {
    /// In the arm loop, from `[arm.whole_body_tracking.trajectory]`.
    #[default]
    Rtc,
    /// On the OBC: the planner samples the same trajectory and streams it on
    /// `etna/obc/arm_reference` (task offsets, `ee_reference::TASK_OFFSET`);
    /// the arm loop checks every sample at run time.
    Obc,
}

/// `[arm.whole_body_tracking]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WholeBodyTrackingSection {
    /// Platform pose feedback, propagated with the wheel odometry of every
    /// tick between fixes.
    pub pose_source: PoseSource,
    /// A pose fix older than this is stale: the mode is refused, or a
    /// running one falls back to hold, s.
    pub pose_timeout_s: f64,
    /// The platform interface.
    pub interface: PlatformInterface,
    /// `true`: η_y,des is the arm's configuration at the switch; `false`:
    /// `posture`.
    pub posture_at_switch: bool,
    /// η_des of the null-space joints (all six given), rad.
    pub posture: [f64; 6],
    /// |ν_ref| while the steering is not consistent, m/s (LRU2: 0.5).
    pub inconsistent_speed: f64,
    /// Where the end-effector trajectory comes from.
    pub trajectory_source: TrajectorySource,
    /// A streamed trajectory sample older than this is a fault (hold), s.
    pub reference_timeout_s: f64,
    /// When the steering locks (end of trajectory, or held at a
    /// standstill) the null-space coordinates other than the last are
    /// dropped (§3.3.3); their stiffness torque fades out over this time
    /// instead of at once, and back in when tracking resumes, s. 0: the
    /// thesis' immediate drop (a torque step of G q̃, 8 N m at joint 1 in
    /// Exp. 3.7).
    pub null_space_release_s: f64,
    /// Gains (Table 3.1).
    pub gains: WholeBodyTrackingConfig,
    /// The end-effector trajectory, relative to the pose at the switch.
    pub trajectory: TaskTrajectoryConfig,
}

impl Default for WholeBodyTrackingSection {
    fn default() -> Self {
        Self {
            pose_source: PoseSource::GroundTruth,
            pose_timeout_s: 0.1,
            interface: PlatformInterface::Torque,
            posture_at_switch: true,
            posture: [0.0; 6],
            inconsistent_speed: 0.5,
            trajectory_source: TrajectorySource::Rtc,
            reference_timeout_s: 0.02,
            null_space_release_s: 0.5,
            gains: WholeBodyTrackingConfig::default(),
            trajectory: TaskTrajectoryConfig::default(),
        }
    }
}

impl WholeBodyTrackingSection {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("pose_timeout_s", self.pose_timeout_s)?;
        positive("inconsistent_speed", self.inconsistent_speed)?;
        positive("reference_timeout_s", self.reference_timeout_s)?;
        if !(self.null_space_release_s.is_finite() && self.null_space_release_s >= 0.0) {
            return Err(InvalidParameter::new(
                "null_space_release_s",
                format!("must be finite and ≥ 0, got {}", self.null_space_release_s),
            ));
        }
        if let Some(x) = self.posture.iter().find(|x| !x.is_finite()) {
            return Err(InvalidParameter::new(
                "posture",
                format!("must be finite, got {x}"),
            ));
        }
        self.gains.validate()?;
        TaskTrajectory::new(&self.trajectory)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_scenario_section_and_names_a_bad_key() {
        let text = r#"
            interface = "velocity"
            [gains]
            stiffness_translation = [525.0, 525.0, 525.0]
            [trajectory]
            ramp_s = 5.0
            ramp = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0]
            amplitude = [0.4, 0.2, 0.0, 0.2, 0.0, 0.0]
            period_s = [25.0, 25.0, 25.0, 25.0, 25.0, 25.0]
        "#;
        let s: WholeBodyTrackingSection = toml::from_str(text).unwrap();
        assert_eq!(s.interface, PlatformInterface::Velocity);
        assert_eq!(s.gains.stiffness_translation, [525.0; 3]);
        s.validate().unwrap();
        let bad: WholeBodyTrackingSection =
            toml::from_str("[trajectory]\namplitude = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0]").unwrap();
        assert_eq!(bad.validate().unwrap_err().key, "amplitude");
        assert!(toml::from_str::<WholeBodyTrackingSection>("interfce = \"torque\"").is_err());
    }
}
