//! `[arm.whole_body]` of a scenario: the whole-body impedance mode of the
//! RTC arm loop (§3.2). The end effector regulates a world-frame setpoint:
//! the pose it has when the mode is switched on, plus the offsets of
//! `[[arm.whole_body.setpoint]]` from their times on (Exp. 3.3 steps the
//! desired x). The steering is static at φ_i = 0 (§3.2.3), so the platform
//! is one more, torque-controlled joint along its body x.
//!
//! ```toml
//! [arm.whole_body]
//! pose_source = "ground_truth"  # or "estimator" (etna/obc/pose)
//! pose_timeout_s = 0.1
//! posture_at_switch = true      # null-space posture = joints at the switch
//! [arm.whole_body.impedance]    # WholeBodyImpedanceConfig (gains of §3.2.3)
//! [[arm.whole_body.setpoint]]
//! at_s = 2.0
//! offset = [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]  # Δ(x, y, z, ψ, θ, ϕ), m and rad
//! ```

use super::config::{WholeBodyImpedanceConfig, N_TASK};
use crate::parameter::{positive, InvalidParameter};
use crate::tracking_controller::PoseSource;
use serde::Deserialize;

/// Largest translation offset per axis of a setpoint step, m (about the
/// Jaco2's reach).
pub const MAX_OFFSET_M: f64 = 1.0;

/// One step of the end-effector setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SetpointOffset {
    /// From this time on, s since the run started.
    pub at_s: f64,
    /// x_des − x(switch): (x, y, z) in m (world frame), (yaw, pitch, roll) in rad.
    pub offset: [f64; N_TASK],
}

/// `[arm.whole_body]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WholeBodySection {
    /// Platform pose feedback: the tracking system or the on-board EKF,
    /// propagated with the wheel odometry of every tick between fixes.
    pub pose_source: PoseSource,
    /// A pose fix older than this is stale: the mode is refused, or a
    /// running one falls back to hold, s.
    pub pose_timeout_s: f64,
    /// `true`: the null-space posture η_des is the arm's configuration at
    /// the switch ("close to the initial configuration", §3.2.3);
    /// `false`: `impedance.posture`.
    pub posture_at_switch: bool,
    /// Gains, weights and limits.
    pub impedance: WholeBodyImpedanceConfig,
    /// Setpoint steps, by increasing `at_s`.
    pub setpoint: Vec<SetpointOffset>,
}

impl Default for WholeBodySection {
    fn default() -> Self {
        Self {
            pose_source: PoseSource::GroundTruth,
            pose_timeout_s: 0.1,
            posture_at_switch: true,
            impedance: WholeBodyImpedanceConfig::default(),
            setpoint: Vec::new(),
        }
    }
}

impl WholeBodySection {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("pose_timeout_s", self.pose_timeout_s)?;
        self.impedance.validate()?;
        let mut last = f64::NEG_INFINITY;
        for s in &self.setpoint {
            if !(s.at_s.is_finite() && s.at_s >= 0.0 && s.at_s > last) {
                return Err(InvalidParameter::new(
                    "at_s",
                    format!(
                        "whole_body.setpoint times must be ≥ 0 and increasing, got {} after {last}",
                        s.at_s
                    ),
                ));
            }
            last = s.at_s;
            if let Some(i) = s.offset.iter().position(|x| !x.is_finite()) {
                return Err(InvalidParameter::new(
                    "offset",
                    format!("entry {i} of the setpoint at {} s is not finite", s.at_s),
                ));
            }
            // A regulation step within the arm's reach, not a drive: the
            // impedance would pull with K times the whole distance at once.
            let (p, a) = s.offset.split_at(3);
            if p.iter().any(|x| x.abs() > MAX_OFFSET_M)
                || a.iter().any(|x| x.abs() > std::f64::consts::PI)
            {
                return Err(InvalidParameter::new(
                    "offset",
                    format!(
                        "the setpoint at {} s moves {:?}: at most {MAX_OFFSET_M} m per axis and π per angle",
                        s.at_s, s.offset
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The setpoint offset in force at `t`, s (zero before the first step).
    pub fn offset_at(&self, t: f64) -> [f64; N_TASK] {
        self.setpoint
            .iter()
            .rev()
            .find(|s| s.at_s <= t)
            .map_or([0.0; N_TASK], |s| s.offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_step_at_their_times_and_bad_times_name_the_key() {
        let t: toml::Table = toml::from_str(
            "[[setpoint]]\nat_s = 1.0\noffset = [0.1, 0, 0, 0, 0, 0]\n\
             [[setpoint]]\nat_s = 3.0\noffset = [0.0, 0.2, 0, 0, 0, 0]\n",
        )
        .unwrap();
        let s: WholeBodySection = t.try_into().unwrap();
        s.validate().unwrap();
        assert_eq!(s.offset_at(0.5), [0.0; 6]);
        assert_eq!(s.offset_at(1.0)[0], 0.1);
        assert_eq!(s.offset_at(5.0)[1], 0.2);
        let mut bad = s.clone();
        bad.setpoint[1].at_s = 0.5;
        assert_eq!(bad.validate().unwrap_err().key, "at_s");
        let mut bad = s.clone();
        bad.setpoint[0].offset[2] = f64::NAN;
        assert_eq!(bad.validate().unwrap_err().key, "offset");
        let mut far = s;
        far.setpoint[0].offset[0] = 1.5;
        assert_eq!(far.validate().unwrap_err().key, "offset");
    }
}
