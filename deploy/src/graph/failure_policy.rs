//! The failure policy of a process: whether the supervisor restarts it
//! when it dies, with which backoff, and what cannot work.
//!
//! Defaults per side (issue 16, "failure policy per side"):
//! - **obc** in a realtime graph: `on-failure`, [`DEFAULT_MAX_RESTARTS`]
//!   restarts, [`DEFAULT_RESTART_BACKOFF`] doubling up to
//!   [`MAX_RESTART_BACKOFF`]. Meanwhile the RTC side holds its safe state on
//!   its input watchdogs, and a restarted process rejoins the running graph.
//! - **hal** and **rtc**: `never`; a restart policy is refused. The HAL is
//!   the clock master and the actuators' last guard, and the RTC loops
//!   are the watchdogs that keep the robot safe while the OBC is away:
//!   when one of them dies the graph stops in order (the HAL's stale-command
//!   rule holds the actuators meanwhile).
//! - **tool** in a realtime graph: `on-failure` too. The recorder is one:
//!   restarted after a crash, it records into a new segment
//!   (`recording.1.mcap`, …) and the report joins the segments.
//! - In a **lockstep** graph every restart is refused: the HAL waits for
//!   every participant at every tick, and a process restarted from its
//!   initial state mid-run makes the run depend on when it died, which
//!   lockstep exists to exclude.
//!
//! [`DEFAULT_MAX_RESTARTS`]: super::DEFAULT_MAX_RESTARTS
//! [`DEFAULT_RESTART_BACKOFF`]: super::DEFAULT_RESTART_BACKOFF
//! [`MAX_RESTART_BACKOFF`]: super::MAX_RESTART_BACKOFF

use super::schema::{ClockName, ProcessEntry, RestartName, Side};
use super::validate::{positive_seconds, Errors};
use super::{RestartPolicy, DEFAULT_MAX_RESTARTS, DEFAULT_RESTART_BACKOFF};
use std::time::Duration;

/// The clock a graph is validated on: the file's, or a command line's
/// `--clock` over it (the defaults and refusals below depend on it, so they
/// must see the clock the graph will run on).
#[derive(Debug, Clone, Copy)]
pub(super) struct Clock {
    /// The clock the graph runs on.
    pub name: ClockName,
    /// It is not the file's `[graph] clock` (a refusal says so: the file
    /// alone does not explain it).
    pub overridden: bool,
}

/// The restart policy of `entry` in a graph on `clock`; a policy that
/// cannot work is an error at its line.
pub(super) fn restart_policy(
    errors: &mut Errors,
    entry: &ProcessEntry,
    clock: Clock,
) -> RestartPolicy {
    let pname = entry.name.get_ref();
    let side = *entry.side.get_ref();
    let Clock {
        name: clock,
        overridden,
    } = clock;
    let default = match (side, clock) {
        (Side::Obc | Side::Tool, ClockName::Realtime) => RestartName::OnFailure,
        _ => RestartName::Never,
    };
    let name = entry.restart.as_ref().map_or(default, |r| *r.get_ref());
    if let (Some(r), RestartName::OnFailure) = (&entry.restart, name) {
        let refusal = match (side, clock) {
            (Side::Hal, _) => Some(
                "a restart policy on the HAL cannot work: it is the clock master and the \
                 actuators' last guard; when it dies the graph stops",
            ),
            (Side::Rtc, _) => Some(
                "a restart policy on an RTC process cannot work: the RTC loops hold the robot \
                 in its safe state while the OBC is away; when one dies the graph stops in order",
            ),
            (_, ClockName::Lockstep) => Some(
                "a restart in a lockstep graph cannot work: a process restarted mid-run from \
                 its initial state makes the run depend on when it died",
            ),
            _ => None,
        };
        if let Some(reason) = refusal {
            let note = if overridden && clock == ClockName::Lockstep {
                " (the graph runs on the lockstep clock by an override of its `clock`, e.g. `--clock lockstep`)"
            } else {
                ""
            };
            errors.at(r.span(), format!("process `{pname}`: {reason}{note}"));
            return RestartPolicy::Never;
        }
    }
    match name {
        RestartName::Never => {
            for (key, span) in [
                (
                    "max_restarts",
                    entry.max_restarts.as_ref().map(|m| m.span()),
                ),
                (
                    "restart_backoff_s",
                    entry.restart_backoff_s.as_ref().map(|b| b.span()),
                ),
            ] {
                if let Some(span) = span {
                    errors.at(
                        span,
                        format!("process `{pname}`: `{key}` needs restart = \"on-failure\""),
                    );
                }
            }
            RestartPolicy::Never
        }
        RestartName::OnFailure => {
            let max_restarts = match &entry.max_restarts {
                None => DEFAULT_MAX_RESTARTS,
                Some(m) => {
                    let v = *m.get_ref();
                    if (0..=i64::from(u16::MAX)).contains(&v) {
                        v as u32
                    } else {
                        errors.at(
                            m.span(),
                            format!(
                                "process `{pname}`: max_restarts = {v} must be between 0 and 65535"
                            ),
                        );
                        0
                    }
                }
            };
            let backoff = entry
                .restart_backoff_s
                .as_ref()
                .and_then(|b| positive_seconds(errors, b, "restart_backoff_s"))
                .map_or(DEFAULT_RESTART_BACKOFF, Duration::from_secs_f64);
            RestartPolicy::OnFailure {
                max_restarts,
                backoff,
            }
        }
    }
}
