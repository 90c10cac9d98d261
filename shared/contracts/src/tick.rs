//! The HAL tick: the one period every process of the graph counts in.
//!
//! [`TICK_NS`] is the single source of truth; everything else here is derived
//! from it, so that a service converts seconds or rates to ticks through these
//! helpers rather than through a literal 1000.

/// HAL tick period, ns (1 kHz, the EtherCAT cycle of §2.1.1).
pub const TICK_NS: u64 = 1_000_000;

/// Ticks per second (1000).
pub const TICK_RATE_HZ: u32 = (1_000_000_000 / TICK_NS) as u32;

/// HAL tick period, s.
pub const TICK_S: f64 = 1.0 / TICK_RATE_HZ as f64;

/// Whole ticks nearest to `seconds` (negative or NaN durations give 0).
pub fn ticks_from_seconds(seconds: f64) -> u64 {
    (seconds * f64::from(TICK_RATE_HZ)).round() as u64
}

/// Seconds since tick 0 at `tick`.
pub fn seconds_from_ticks(tick: u64) -> f64 {
    tick as f64 / f64::from(TICK_RATE_HZ)
}

/// Period in ticks of something running at `rate_hz`, which must divide
/// [`TICK_RATE_HZ`]: configurations check that with [`rate_divides_tick_rate`].
///
/// # Panics
/// If `rate_hz` is 0.
pub fn period_ticks(rate_hz: u32) -> u64 {
    u64::from(TICK_RATE_HZ / rate_hz)
}

/// `true` if `rate_hz` runs on a whole number of ticks.
pub fn rate_divides_tick_rate(rate_hz: u32) -> bool {
    rate_hz != 0 && TICK_RATE_HZ.is_multiple_of(rate_hz)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_values_follow_the_tick_period() {
        assert_eq!(TICK_RATE_HZ, 1000);
        assert_eq!(TICK_S, 1e-3);
        assert_eq!(ticks_from_seconds(2.5), 2500);
        assert_eq!(ticks_from_seconds(0.0004), 0);
        assert_eq!(ticks_from_seconds(0.0005), 1);
        assert_eq!(ticks_from_seconds(-1.0), 0);
        assert_eq!(ticks_from_seconds(f64::NAN), 0);
        assert_eq!(seconds_from_ticks(1500), 1.5);
        assert_eq!(period_ticks(50), 20);
        assert_eq!(period_ticks(1000), 1);
        assert!(rate_divides_tick_rate(250));
        assert!(!rate_divides_tick_rate(300));
        assert!(!rate_divides_tick_rate(0));
    }
}
