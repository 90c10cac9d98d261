//! Drive-mode selection of the wheel torque interface and the bumpless
//! transfer between velocity and torque mode (§3.1: the torque interface
//! replaces the velocity interface of §2.1.4 at run time).
//!
//! On a switch, the new mode's command starts at what the drives measure
//! (wheel torque into torque mode, wheel speed into velocity mode) and is
//! blended linearly into the new mode's own command over the transfer time,
//! so the commanded value never jumps. The drive-internal velocity PI of the
//! target mode is not ours to preset: entering velocity mode at the measured
//! speed makes its error start at zero.

use serde::Deserialize;

/// Drive mode the wheel interface commands (`[wheels] mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DriveMode {
    /// Wheel speeds from the body velocity command (Eq. 2.6–2.8).
    #[default]
    Velocity,
    /// Wheel torques from the allocated wheel forces (§3.1).
    Torque,
}

impl DriveMode {
    /// The other mode.
    pub fn other(self) -> Self {
        match self {
            Self::Velocity => Self::Torque,
            Self::Torque => Self::Velocity,
        }
    }
}

/// How the interface picks its mode at run time (`[wheels] switching`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ModeSwitching {
    /// Always the configured mode.
    Fixed,
    /// The configured mode while its input is fresh, the other mode while
    /// only the other input is fresh, no change while neither is. Default:
    /// a controller switches the platform by what it publishes.
    #[default]
    FollowInput,
}

/// The mode to run this cycle.
pub fn select_mode(
    switching: ModeSwitching,
    preferred: DriveMode,
    current: DriveMode,
    velocity_fresh: bool,
    wrench_fresh: bool,
) -> DriveMode {
    let fresh = |m: DriveMode| match m {
        DriveMode::Velocity => velocity_fresh,
        DriveMode::Torque => wrench_fresh,
    };
    match switching {
        ModeSwitching::Fixed => preferred,
        ModeSwitching::FollowInput if fresh(preferred) => preferred,
        ModeSwitching::FollowInput if fresh(preferred.other()) => preferred.other(),
        ModeSwitching::FollowInput => current,
    }
}

/// Linear blend from the measured value at the switch to the new command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BumplessTransfer {
    duration_ticks: u64,
    start_tick: u64,
    from: [f64; 4],
    active: bool,
}

impl BumplessTransfer {
    /// A transfer lasting `duration_ticks` cycles (0: switch at once).
    pub fn new(duration_ticks: u64) -> Self {
        Self {
            duration_ticks,
            start_tick: 0,
            from: [0.0; 4],
            active: false,
        }
    }

    /// Starts a transfer at `tick` from the measured values `from`
    /// (non-finite measurements start from zero).
    pub fn start(&mut self, tick: u64, from: &[f64; 4]) {
        self.start_tick = tick;
        self.from = from.map(|v| if v.is_finite() { v } else { 0.0 });
        self.active = self.duration_ticks > 0;
    }

    /// A transfer is in progress.
    pub fn active(&self) -> bool {
        self.active
    }

    /// The command at `tick`: (1 − α) · from + α · target with
    /// α = (tick − start) / duration, clamped to [0, 1]; `target` itself
    /// once the transfer is over.
    pub fn apply(&mut self, tick: u64, target: &[f64; 4]) -> [f64; 4] {
        if !self.active {
            return *target;
        }
        let elapsed = tick.saturating_sub(self.start_tick);
        if elapsed >= self.duration_ticks {
            self.active = false;
            return *target;
        }
        let alpha = elapsed as f64 / self.duration_ticks as f64;
        let mut out = [0.0; 4];
        for i in 0..4 {
            out[i] = (1.0 - alpha) * self.from[i] + alpha * target[i];
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follow_input_prefers_the_configured_mode_and_holds_without_input() {
        use DriveMode::*;
        let f = ModeSwitching::FollowInput;
        assert_eq!(select_mode(f, Velocity, Torque, true, true), Velocity);
        assert_eq!(select_mode(f, Velocity, Velocity, false, true), Torque);
        assert_eq!(select_mode(f, Torque, Velocity, true, false), Velocity);
        assert_eq!(select_mode(f, Velocity, Torque, false, false), Torque);
        assert_eq!(
            select_mode(ModeSwitching::Fixed, Velocity, Torque, false, true),
            Velocity
        );
    }

    #[test]
    fn transfer_starts_at_the_measurement_and_ends_at_the_target() {
        let mut t = BumplessTransfer::new(4);
        t.start(10, &[2.0, -1.0, f64::NAN, 0.0]);
        let target = [6.0, 3.0, 4.0, 8.0];
        assert_eq!(t.apply(10, &target), [2.0, -1.0, 0.0, 0.0]);
        assert_eq!(t.apply(11, &target), [3.0, 0.0, 1.0, 2.0]);
        assert_eq!(t.apply(13, &target), [5.0, 2.0, 3.0, 6.0]);
        assert_eq!(t.apply(14, &target), target);
        assert!(!t.active());
        let mut now = BumplessTransfer::new(0);
        now.start(3, &[1.0; 4]);
        assert_eq!(now.apply(3, &target), target);
    }
}
