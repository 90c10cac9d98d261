//! Who produces each command service in a graph, as the consumers are told
//! ([`etna_runtime::ipc::PRODUCERS_ENV`]): the sources of the nodes that
//! publish it, plus the operator ([`SourceId::Deploy`]) where the contract
//! takes run-time commands. A command service nobody in the graph publishes
//! accepts no sample at all (only the operator's, on the mode services).

use super::{Graph, Side};
use etna_contracts::services::{command_producers, COMMAND_SERVICES};
use etna_contracts::SourceId;
use etna_runtime::Topic;
use etna_scenario::Scenario;

/// The value of [`etna_runtime::ipc::PRODUCERS_ENV`] that the supervisor
/// gives every process of `graph` ([`crate::supervisor::RunOptions::command_producers`]),
/// which `etna-deploy run` and the benchmarks that run graphs share.
pub fn command_producers_env(graph: &Graph, scenario: &Scenario) -> Result<String, String> {
    command_producers_of(graph, scenario).map(|p| etna_runtime::ipc::producers_env_value(&p))
}

/// Per command service, the sources its consumers in `graph` accept; a
/// service whose producer cannot be known (a process of a binary etna
/// does not build, which may publish it) is left out, so that its
/// consumers keep the contract's producers.
pub fn command_producers_of(
    graph: &Graph,
    scenario: &Scenario,
) -> Result<Vec<(&'static str, Vec<SourceId>)>, String> {
    let mut published: Vec<(Topic, SourceId)> = Vec::new();
    let mut all_known = true;
    for p in &graph.processes {
        if matches!(p.side, Side::Hal | Side::Tool) {
            continue;
        }
        for n in p.nodes() {
            match crate::sim::build_node(n, scenario) {
                Some(node) => {
                    let node = node.map_err(|e| format!("process `{}`: {e}", p.name))?;
                    published.extend(node.outputs().iter().map(|t| (t, node.source())));
                }
                None => all_known = false,
            }
        }
    }
    let mut producers = Vec::new();
    for service in COMMAND_SERVICES {
        let mut ids: Vec<SourceId> = published
            .iter()
            .filter(|(t, _)| t.service_name() == service)
            .map(|(_, s)| *s)
            .collect();
        if ids.is_empty() && !all_known {
            continue;
        }
        let contract = command_producers(service);
        if contract.contains(&SourceId::Deploy) {
            ids.push(SourceId::Deploy);
        }
        ids.retain(|s| contract.contains(s));
        ids.dedup();
        producers.push((service, ids));
    }
    Ok(producers)
}
