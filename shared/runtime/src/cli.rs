//! Command-line options every etna process accepts.

use crate::clock::ClockMode;
use crate::realtime_setup::RtRequest;
use std::path::PathBuf;

/// Options common to every etna process (flatten into the process' own clap struct).
#[derive(Debug, Clone, clap::Args)]
pub struct CommonArgs {
    /// Clock of the graph: realtime or lockstep.
    #[arg(long, default_value = "realtime")]
    pub clock: ClockMode,
    /// Scenario file configuring every node (the default figure-eight scenario otherwise).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// CPU to pin to.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (1–99).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    pub priority: Option<u8>,
    /// Do not lock memory with mlockall.
    #[arg(long)]
    pub no_mlock: bool,
    /// Seconds without a HAL tick (lockstep) or without progress before the process gives up.
    #[arg(long, default_value_t = 30.0, value_parser = stall_timeout_seconds)]
    pub stall_timeout_s: f64,
}

/// The longest run or timeout a command line accepts, s (a year): far
/// beyond any run, and small enough that every conversion to nanoseconds
/// (`u64`), to a `Duration` or to an `Instant` deadline stays exact instead
/// of saturating or panicking.
pub const MAX_SECONDS: f64 = 365.0 * 86_400.0;

/// The longest `--stall-timeout-s`, s (a day): a process that saw no
/// progress for that long is stuck, whatever it waits for.
pub const MAX_STALL_TIMEOUT_S: f64 = 86_400.0;

/// A finite number of seconds above 0 (or from 0 on, unless
/// `min_exclusive`) and at most `max`, for a clap `value_parser` (clap
/// names the flag in front of the error); the flags below are its common
/// cases, a process with a flag of its own meaning wraps it.
pub fn seconds_in(s: &str, min_exclusive: bool, max: f64) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|e| format!("not a number of seconds ({e})"))?;
    let above_min = if min_exclusive { v > 0.0 } else { v >= 0.0 };
    if v.is_finite() && above_min && v <= max {
        Ok(v)
    } else {
        let low = if min_exclusive { "> 0" } else { ">= 0" };
        Err(format!(
            "must be a number of seconds {low} and at most {max}, got {v}"
        ))
    }
}

/// clap `value_parser` of a duration or timeout: finite, > 0 and at most
/// [`MAX_SECONDS`] (0 or a negative time would end the wait at once; NaN
/// makes every comparison false).
pub fn positive_seconds(s: &str) -> Result<f64, String> {
    seconds_in(s, true, MAX_SECONDS)
}

/// clap `value_parser` of a wait where 0 means "do not wait": finite, ≥ 0
/// and at most [`MAX_SECONDS`].
pub fn non_negative_seconds(s: &str) -> Result<f64, String> {
    seconds_in(s, false, MAX_SECONDS)
}

/// clap `value_parser` of `--stall-timeout-s`: finite, > 0 and at most
/// [`MAX_STALL_TIMEOUT_S`]. 0 (or a negative or NaN value, which the
/// conversion to nanoseconds turns into 0) would make every node give up on
/// its first loop with "no HAL tick for 0 s".
pub fn stall_timeout_seconds(s: &str) -> Result<f64, String> {
    seconds_in(s, true, MAX_STALL_TIMEOUT_S)
}

impl CommonArgs {
    /// The real-time request these options describe.
    pub fn rt_request(&self) -> RtRequest {
        RtRequest {
            priority: self.priority,
            cpu: self.cpu,
            mlock: !self.no_mlock,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cmd {
        #[command(flatten)]
        common: CommonArgs,
    }

    fn parse(args: &[&str]) -> Result<CommonArgs, String> {
        Cmd::try_parse_from(std::iter::once("node").chain(args.iter().copied()))
            .map(|c| c.common)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn the_stall_timeout_defaults_to_30_s_and_takes_a_positive_value() {
        assert_eq!(parse(&[]).unwrap().stall_timeout_s, 30.0);
        assert_eq!(
            parse(&["--stall-timeout-s", "0.5"])
                .unwrap()
                .stall_timeout_s,
            0.5
        );
        assert_eq!(
            parse(&["--stall-timeout-s", "86400"])
                .unwrap()
                .stall_timeout_s,
            MAX_STALL_TIMEOUT_S
        );
    }

    #[test]
    fn a_stall_timeout_that_would_fail_every_node_at_once_is_refused_naming_the_flag() {
        for bad in ["0", "-1", "NaN", "inf", "1e30", "86401", "ten"] {
            let e = parse(&[&format!("--stall-timeout-s={bad}")]).unwrap_err();
            assert!(e.contains("--stall-timeout-s"), "{bad}: {e}");
            assert!(e.contains("seconds"), "{bad}: {e}");
        }
    }

    #[test]
    fn seconds_parsers_bound_both_ends() {
        assert_eq!(positive_seconds("2.5"), Ok(2.5));
        assert!(positive_seconds("0").is_err());
        assert_eq!(positive_seconds(&MAX_SECONDS.to_string()), Ok(MAX_SECONDS));
        assert!(positive_seconds("1.8e19").is_err());
        assert_eq!(non_negative_seconds("0"), Ok(0.0));
        assert!(non_negative_seconds("-0.1").is_err());
        assert!(non_negative_seconds("NaN").is_err());
        assert!(non_negative_seconds("1e300").is_err());
    }
}
