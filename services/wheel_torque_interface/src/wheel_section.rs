//! `[wheels]` of a scenario: the wheel torque interface, with its
//! `[wheels.allocation]` table (the allocation QP of §3.1.1).

use etna_control::allocation::{AllocationConfig, DriveMode, ModeSwitching};
use etna_control::drive_friction::DriveFrictionConfig;
use serde::Deserialize;

/// `[wheels]`: the wheel interface.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default, try_from = "WheelSectionFile")]
pub struct WheelSection {
    /// A velocity command or platform wrench older than this stops the
    /// wheels (zero speed / zero torque), s. Default 0.04 s: two periods of
    /// the 50 Hz tracking controller, the watchdog bound of issue 16 (the
    /// graph checks it against the producer's rate).
    pub command_timeout_s: f64,
    /// Platform state (measured steering) or steering status older than
    /// this gives zero wheel torque / speed and a counted fault, s.
    /// Default 0.02 s (20 missed 1 kHz cycles).
    pub state_timeout_s: f64,
    /// Preferred (initial) drive mode. Default `velocity`.
    pub mode: DriveMode,
    /// Run-time mode selection. Default `follow_input`.
    pub switching: ModeSwitching,
    /// Bumpless transfer time, s: after a mode switch the command ramps
    /// linearly from the measured wheel torque (into torque mode) or the
    /// measured wheel speed (into velocity mode) to the new mode's command.
    /// Default 0.2 s. 0 switches at once.
    pub transfer_s: f64,
    /// `[wheels.allocation]`: the wheel-force allocation.
    pub allocation: AllocationConfig,
    /// `[wheels.drive_friction]`: nominal drive friction added to the
    /// torque-mode commands. Default: none.
    pub drive_friction: DriveFrictionConfig,
}

impl Default for WheelSection {
    fn default() -> Self {
        Self {
            command_timeout_s: 0.04,
            state_timeout_s: 0.02,
            mode: DriveMode::default(),
            switching: ModeSwitching::default(),
            transfer_s: 0.2,
            allocation: AllocationConfig::default(),
            drive_friction: DriveFrictionConfig::default(),
        }
    }
}

/// The section as written; validated into [`WheelSection`] so that a bad
/// value is refused while parsing, at the `[wheels]` table of the file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct WheelSectionFile {
    command_timeout_s: f64,
    state_timeout_s: f64,
    mode: DriveMode,
    switching: ModeSwitching,
    transfer_s: f64,
    allocation: AllocationConfig,
    drive_friction: DriveFrictionConfig,
}

impl Default for WheelSectionFile {
    fn default() -> Self {
        let d = WheelSection::default();
        Self {
            command_timeout_s: d.command_timeout_s,
            state_timeout_s: d.state_timeout_s,
            mode: d.mode,
            switching: d.switching,
            transfer_s: d.transfer_s,
            allocation: d.allocation,
            drive_friction: d.drive_friction,
        }
    }
}

impl TryFrom<WheelSectionFile> for WheelSection {
    type Error = String;

    fn try_from(f: WheelSectionFile) -> Result<Self, String> {
        for (key, v, min) in [
            (
                "command_timeout_s",
                f.command_timeout_s,
                etna_contracts::TICK_S,
            ),
            ("state_timeout_s", f.state_timeout_s, etna_contracts::TICK_S),
        ] {
            if !(v.is_finite() && v >= min) {
                return Err(format!(
                    "[wheels] `{key}` must be ≥ {min} s (one cycle), got {v}"
                ));
            }
        }
        if !(f.transfer_s.is_finite() && f.transfer_s >= 0.0) {
            return Err(format!(
                "[wheels] `transfer_s` must be ≥ 0, got {}",
                f.transfer_s
            ));
        }
        // The platform's torque limit is checked when the node is built.
        f.allocation
            .validate(f64::INFINITY)
            .map_err(|e| format!("[wheels.allocation] {e}"))?;
        f.drive_friction
            .validate()
            .map_err(|e| format!("[wheels.drive_friction] {e}"))?;
        Ok(Self {
            command_timeout_s: f.command_timeout_s,
            state_timeout_s: f.state_timeout_s,
            mode: f.mode,
            switching: f.switching,
            transfer_s: f.transfer_s,
            allocation: f.allocation,
            drive_friction: f.drive_friction,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_control::allocation::{BodyForm, ForceWeighting};
    use std::path::Path;

    #[derive(Debug, Deserialize)]
    struct File {
        #[serde(default)]
        wheels: WheelSection,
    }

    fn parse(text: &str) -> Result<WheelSection, etna_config::ConfigError> {
        etna_config::parse_toml::<File>(Path::new("s.toml"), text).map(|f| f.wheels)
    }

    #[test]
    fn defaults_and_a_full_section() {
        assert_eq!(parse("").unwrap(), WheelSection::default());
        let w = parse(
            "[wheels]\nmode = \"torque\"\nswitching = \"fixed\"\ntransfer_s = 0.5\n\
             [wheels.allocation]\nweighting = \"force\"\nbody_form = \"full\"\nq_e = [1000.0, 1000.0, 1000.0]\n",
        )
        .unwrap();
        assert_eq!(w.mode, DriveMode::Torque);
        assert_eq!(w.switching, ModeSwitching::Fixed);
        assert_eq!(w.transfer_s, 0.5);
        assert_eq!(w.allocation.weighting, ForceWeighting::Force);
        assert_eq!(w.allocation.body_form, BodyForm::Full);
        assert_eq!(w.allocation.q_e, [1000.0; 3]);
        assert_eq!(w.command_timeout_s, 0.04);
    }

    #[test]
    fn bad_values_are_refused_with_the_key_and_line() {
        let e = parse("[scenario]\n[wheels]\nmode = \"speed\"\n").unwrap_err();
        assert!(e.reason.contains("speed"), "{e}");
        let e = parse("\n[wheels]\ntransfer_s = -1.0\n").unwrap_err();
        assert!(e.reason.contains("transfer_s") && e.line.is_some(), "{e}");
        let e = parse("[wheels.allocation]\nq_e = [1.0, -2.0, 1.0]\n").unwrap_err();
        assert!(e.reason.contains("q_e"), "{e}");
        let e = parse("[wheels.allocation]\nq_f = 1.0\n").unwrap_err();
        assert!(e.reason.contains("q_f"), "{e}");
        let e = parse("[wheels]\nstate_timeout_s = 0.0\n").unwrap_err();
        assert!(e.reason.contains("state_timeout_s"), "{e}");
    }
}
