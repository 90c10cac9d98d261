//! The input watchdogs of the RTC side against their producers' rates
//! (issue 16: the RTC side reaches its safe state within two command
//! periods of the last command). Each RTC node declares the age bound of
//! the inputs it acts on ([`etna_runtime::Watchdog`]); for every process of
//! the graph that publishes such an input, the bound must hold at least one
//! producer period and, for a command from the OBC, at most two
//! ([`etna_runtime::watchdog::check`]). A refusal is placed at the key in
//! the scenario that sets the timeout, and names the producer.

use super::schema::{GraphFile, Side};
use super::validate::Errors;
use super::wiring::Ports;
use etna_scenario::Scenario;

/// Checks every watchdog of every RTC process of `file` against every
/// producer of its input; `ports[i]` are the ports of process `i`.
pub(super) fn check(
    errors: &mut Errors,
    file: &GraphFile,
    ports: &[Option<Ports>],
    scenario: &Scenario,
) {
    for (consumer, cports) in file.processes.iter().zip(ports) {
        let Some(cports) = cports else { continue };
        if *consumer.side.get_ref() != Side::Rtc {
            continue;
        }
        for (node, watchdog) in &cports.watchdogs {
            for (producer, pports) in file.processes.iter().zip(ports) {
                let Some(pports) = pports else { continue };
                let Some(&(_, period)) = pports
                    .publish_periods
                    .iter()
                    .find(|(t, _)| *t == watchdog.topic)
                else {
                    continue;
                };
                let producer_is_obc = *producer.side.get_ref() == Side::Obc;
                if let Err(reason) = etna_runtime::watchdog::check(
                    watchdog,
                    node,
                    producer.name.get_ref(),
                    period,
                    producer_is_obc,
                ) {
                    errors.push(scenario.locate_error(&reason));
                }
            }
        }
    }
}
