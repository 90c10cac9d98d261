//! What the HAL counts for its diagnostics.

etna_runtime::named_counters! {
    /// Counters of the HAL-boundary rules, cumulative since start.
    pub struct HalCounters {
        /// Ticks at which the steering command was missing or stale (steering held).
        stale_steering,
        /// Ticks at which the wheel command was missing or stale (wheels stopped).
        stale_wheel,
        /// Ticks at which the arm command was missing or stale (brakes engaged).
        stale_arm,
        /// Command elements clipped to the Table 2.2 limits (also published as
        /// `limit_violations` in the platform and arm state).
        clipped,
        /// Commands refused for a non-finite value, or an arm torque command
        /// for other than every joint (that actuator safe).
        refused_non_finite,
        /// Failed [`crate::Hardware::read`] calls.
        read_errors,
        /// Failed [`crate::Hardware::write`] calls.
        write_errors,
        /// Entries into the fault state ([`crate::Hardware::on_error`] calls).
        hardware_faults,
    }
}

impl HalCounters {
    /// Faults in the sense of the diagnostics (`Diag::faults`): bad commands
    /// and hardware errors. Stale commands are not faults of the HAL; they
    /// have their own counters.
    pub fn faults(&self) -> u64 {
        self.refused_non_finite + self.read_errors + self.write_errors
    }
}
