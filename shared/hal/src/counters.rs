//! What the HAL counts for its diagnostics.

/// Counters of the HAL-boundary rules, cumulative since start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HalCounters {
    /// Ticks at which the steering command was missing or stale (steering held).
    pub stale_steering: u64,
    /// Ticks at which the wheel command was missing or stale (wheels stopped).
    pub stale_wheel: u64,
    /// Ticks at which the arm command was missing or stale (brakes engaged).
    pub stale_arm: u64,
    /// Command elements clipped to the Table 2.2 limits (also published as
    /// `limit_violations` in the platform and arm state).
    pub clipped: u64,
    /// Commands refused for a non-finite value (that actuator safe).
    pub refused_non_finite: u64,
    /// Failed [`crate::Hardware::read`] calls.
    pub read_errors: u64,
    /// Failed [`crate::Hardware::write`] calls.
    pub write_errors: u64,
    /// Entries into the fault state ([`crate::Hardware::on_error`] calls).
    pub hardware_faults: u64,
}

impl HalCounters {
    /// Faults in the sense of the diagnostics (`Diag::faults`): bad commands
    /// and hardware errors. Stale commands are not faults of the HAL; they
    /// have their own counters.
    pub fn faults(&self) -> u64 {
        self.refused_non_finite + self.read_errors + self.write_errors
    }

    /// The diagnostics slots (`Diag::counters`), in field order:
    /// 0 stale steering, 1 stale wheel, 2 stale arm, 3 clipped,
    /// 4 refused non-finite, 5 read errors, 6 write errors, 7 hardware faults.
    pub fn slots(&self) -> [u64; 8] {
        [
            self.stale_steering,
            self.stale_wheel,
            self.stale_arm,
            self.clipped,
            self.refused_non_finite,
            self.read_errors,
            self.write_errors,
            self.hardware_faults,
        ]
    }
}
