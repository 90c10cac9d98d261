//! Input watchdogs and their check against the producer's rate.
//!
//! Every RTC node bounds the age of the inputs it acts on: an input older
//! than its timeout puts that node in its safe state (wheels at zero speed
//! or torque, steering held, arm holding) until a fresh one arrives. A node
//! declares each bound as a [`Watchdog`]; the graph checks it against the
//! period at which the graph's producer publishes that input:
//!
//! - a timeout shorter than one producer period cannot work: the input
//!   would be stale between every two samples, even in lockstep;
//! - on a command (a motion demand from the OBC, [`is_command`]), a timeout
//!   longer than two producer periods lets the rover act on a dead
//!   producer's last command for longer than issue 16 allows: the RTC side
//!   must be in its safe state within two command periods of the last
//!   command. Below [`COMMAND_TIMEOUT_FLOOR_TICKS`] the bound is the floor:
//!   a best-effort OBC process at 1 kHz is woken with several milliseconds
//!   of jitter on a loaded 2-core machine, and a 2-tick watchdog would trip
//!   on scheduling noise, not on a dead producer.

use crate::bus::Topic;
use crate::node::{Node, Side};

/// The age bound a node applies to one of its inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Watchdog {
    /// The input.
    pub topic: Topic,
    /// An input older than this many ticks is stale (safe state).
    pub timeout_ticks: u64,
    /// Where the timeout is configured, as a refusal names it:
    /// ``"[wheels] `command_timeout_s`"``.
    pub key: &'static str,
}

/// The smallest command watchdog bound, ticks (20 ms): see the module doc.
pub const COMMAND_TIMEOUT_FLOOR_TICKS: u64 = 20;

/// Commands from the OBC that move actuators: their watchdogs are bounded
/// by two producer periods. Feedback (pose, state) is bounded only below.
pub fn is_command(topic: Topic) -> bool {
    matches!(
        topic,
        Topic::velocity_cmd | Topic::arm_reference | Topic::platform_wrench | Topic::steering_ref
    )
}

/// The largest timeout, in ticks, a command watchdog on a producer of
/// period `producer_period_ticks` may have: two periods, at least
/// [`COMMAND_TIMEOUT_FLOOR_TICKS`].
pub fn command_timeout_bound(producer_period_ticks: u64) -> u64 {
    (2 * producer_period_ticks).max(COMMAND_TIMEOUT_FLOOR_TICKS)
}

/// Checks `watchdog` of `consumer` against `producer`, which publishes the
/// input every `producer_period_ticks`; `producer_is_obc`: the bound of two
/// periods applies to commands from the OBC only (the RTC loops' own 1 kHz
/// streams need just the lower bound). The refusal names the key, both
/// processes and the admissible range.
pub fn check(
    watchdog: &Watchdog,
    consumer: &str,
    producer: &str,
    producer_period_ticks: u64,
    producer_is_obc: bool,
) -> Result<(), String> {
    let period = producer_period_ticks.max(1);
    let ms = |ticks: u64| etna_contracts::seconds_from_ticks(ticks) * 1e3;
    let what = format!(
        "{} = {} ms on `{}` (read by `{consumer}`)",
        watchdog.key,
        ms(watchdog.timeout_ticks),
        watchdog.topic.service_name()
    );
    if watchdog.timeout_ticks < period {
        return Err(format!(
            "{what} is shorter than one period of its producer `{producer}` ({} ms): \
             the input would be stale between every two samples; make it at least {} s",
            ms(period),
            ms(period) / 1e3
        ));
    }
    let bound = command_timeout_bound(period);
    if producer_is_obc && is_command(watchdog.topic) && watchdog.timeout_ticks > bound {
        return Err(format!(
            "{what} is longer than two periods of its producer `{producer}` ({} ms each): \
             after the producer dies the rover would act on its last command for up to {} ms; \
             make it at most {} s",
            ms(period),
            ms(watchdog.timeout_ticks),
            ms(bound) / 1e3
        ));
    }
    Ok(())
}

/// [`check`] of every RTC node's watchdogs against every node of `nodes`
/// that publishes the input (a graph composed in one process); the
/// refusals, in node order.
pub fn check_nodes(nodes: &[&dyn Node]) -> Vec<String> {
    let mut refusals = Vec::new();
    for consumer in nodes.iter().filter(|n| n.side() == Side::Rtc) {
        for w in consumer.watchdogs() {
            for producer in nodes.iter().filter(|n| n.outputs().contains(w.topic)) {
                if let Err(e) = check(
                    &w,
                    consumer.name(),
                    producer.name(),
                    producer.publish_period_ticks(w.topic),
                    producer.side() == Side::Obc,
                ) {
                    refusals.push(e);
                }
            }
        }
    }
    refusals
}

#[cfg(test)]
mod tests {
    use super::*;

    const WHEELS: Watchdog = Watchdog {
        topic: Topic::velocity_cmd,
        timeout_ticks: 40,
        key: "[wheels] `command_timeout_s`",
    };

    #[test]
    fn two_periods_of_a_50_hz_command_pass_and_one_tick_more_is_refused() {
        assert_eq!(check(&WHEELS, "wti", "lbmpc", 20, true), Ok(()));
        let long = Watchdog {
            timeout_ticks: 41,
            ..WHEELS
        };
        let e = check(&long, "wti", "lbmpc", 20, true).unwrap_err();
        assert!(e.contains("[wheels] `command_timeout_s` = 41 ms"), "{e}");
        assert!(e.contains("at most 0.04 s"), "{e}");
        assert!(e.contains("`lbmpc`"), "{e}");
    }

    #[test]
    fn a_timeout_below_one_producer_period_is_refused_for_every_input() {
        let pose = Watchdog {
            topic: Topic::pose,
            timeout_ticks: 9,
            key: "[controller] `pose_timeout_s`",
        };
        let e = check(&pose, "arm_torque_loop", "ekf", 10, true).unwrap_err();
        assert!(e.contains("stale between every two samples"), "{e}");
        assert!(e.contains("at least 0.01 s"), "{e}");
        // Feedback has no upper bound.
        let slow = Watchdog {
            timeout_ticks: 1000,
            ..pose
        };
        assert_eq!(check(&slow, "arm_torque_loop", "ekf", 10, true), Ok(()));
    }

    #[test]
    fn fast_obc_commands_are_bounded_by_the_floor_and_rtc_streams_only_below() {
        assert_eq!(command_timeout_bound(1), COMMAND_TIMEOUT_FLOOR_TICKS);
        assert_eq!(command_timeout_bound(20), 40);
        let arm = Watchdog {
            topic: Topic::arm_reference,
            timeout_ticks: 20,
            key: "[arm] `reference_timeout_s`",
        };
        assert_eq!(check(&arm, "arm_torque_loop", "planner", 1, true), Ok(()));
        let wrench = Watchdog {
            topic: Topic::platform_wrench,
            timeout_ticks: 100,
            ..WHEELS
        };
        assert_eq!(
            check(
                &wrench,
                "wheel_torque_interface",
                "arm_torque_loop",
                1,
                false
            ),
            Ok(())
        );
        assert!(check(&wrench, "wheel_torque_interface", "planner", 1, true).is_err());
    }
}
