//! The two clocks of etna (architecture brief, principle 2) and absolute sleeps.

use nix::sys::time::TimeSpec;
use nix::time::{clock_gettime, clock_nanosleep, ClockId, ClockNanosleepFlags};

/// Which clock a process graph runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ClockMode {
    /// The HAL ticks at 1 kHz on CLOCK_MONOTONIC; RTC nodes wake on its event,
    /// OBC nodes run at their own rates on wall time.
    #[default]
    Realtime,
    /// Every node runs on simulated time; the HAL advances a tick only when
    /// every output due at that tick has arrived.
    Lockstep,
}

impl std::str::FromStr for ClockMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "realtime" => Ok(Self::Realtime),
            "lockstep" => Ok(Self::Lockstep),
            other => Err(format!(
                "unknown clock `{other}` (expected realtime or lockstep)"
            )),
        }
    }
}

impl std::fmt::Display for ClockMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Realtime => "realtime",
            Self::Lockstep => "lockstep",
        })
    }
}

/// CLOCK_MONOTONIC in ns.
pub fn monotonic_ns() -> u64 {
    // CLOCK_MONOTONIC cannot fail on Linux; fall back to 0 rather than panic.
    clock_gettime(ClockId::CLOCK_MONOTONIC)
        .map(|t| t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64)
        .unwrap_or(0)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (absolute, so periodic
/// loops do not accumulate drift). Returns at once if the deadline passed.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = TimeSpec::new(
        (deadline_ns / 1_000_000_000) as _,
        (deadline_ns % 1_000_000_000) as _,
    );
    // EINTR (a signal) ends the sleep early; callers re-check their state.
    let _ = clock_nanosleep(
        ClockId::CLOCK_MONOTONIC,
        ClockNanosleepFlags::TIMER_ABSTIME,
        &ts,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clock_mode_parses_and_prints() {
        assert_eq!("lockstep".parse::<ClockMode>(), Ok(ClockMode::Lockstep));
        assert_eq!(ClockMode::Realtime.to_string(), "realtime");
        assert!("wall".parse::<ClockMode>().unwrap_err().contains("wall"));
    }

    #[test]
    fn absolute_sleep_does_not_return_before_the_deadline() {
        let deadline = monotonic_ns() + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
    }
}
