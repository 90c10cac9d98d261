//! The data flow of a graph: what each process reads and publishes, and
//! the checks on it.
//!
//! - Every input a process reads needs a producer in the graph, or is listed
//!   in its `optional_inputs`.
//! - A node that publishes a command service must be that service's
//!   producer (`etna_contracts::services::command_producers`): its
//!   consumers drop every other source's samples.
//! - A `depends_on` must be explained by the data flow: the dependency
//!   publishes something the dependent reads. A tool that reads the
//!   dependent (the recorder) may be a dependency too: it must listen before
//!   the first sample is published.
//!
//! Ports come from the nodes themselves, built from the graph's scenario by
//! node name (the process name, or each entry of `hosts`). The process with
//! side = "hal" has the HAL node's ports; its command inputs are optional
//! because a missing command puts the actuator in its safe state. A tool
//! reads everything and publishes nothing. A binary etna does not know
//! declares `inputs` and `outputs` (service names) in its entry; without
//! them its ports are unknown and the checks leave it and its dependencies
//! alone.

use super::schema::{GraphFile, ProcessEntry, Side};
use super::validate::Errors;
use etna_contracts::services::command_producers;
use etna_contracts::SourceId;
use etna_runtime::{Topic, TopicSet, Watchdog};
use etna_scenario::Scenario;
use std::collections::HashMap;
use toml::Spanned;

/// What a process reads and publishes.
#[derive(Debug, Clone)]
pub(super) struct Ports {
    pub inputs: TopicSet,
    /// Inputs it runs without (never refused for lack of a producer).
    pub optional: TopicSet,
    pub outputs: TopicSet,
    /// The input watchdogs of its nodes, with the node's name.
    pub watchdogs: Vec<(&'static str, Watchdog)>,
    /// The period, ticks, at which it publishes each of its outputs (the
    /// shortest over its nodes); unknown for a binary etna does not know.
    pub publish_periods: Vec<(Topic, u64)>,
}

fn union(a: TopicSet, b: TopicSet) -> TopicSet {
    b.iter().fold(a, TopicSet::with)
}

fn intersects(a: TopicSet, b: TopicSet) -> bool {
    a.iter().any(|t| b.contains(t))
}

fn names(set: TopicSet) -> String {
    if set.is_empty() {
        return "nothing".into();
    }
    set.iter()
        .map(Topic::service_name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The topics of a list of service names; an unknown name is an error at its line.
fn topics(errors: &mut Errors, pname: &str, key: &str, list: &[Spanned<String>]) -> TopicSet {
    let mut set = TopicSet::EMPTY;
    for s in list {
        match Topic::from_service_name(s.get_ref()) {
            Some(t) => set = set.with(t),
            None => errors.at(
                s.span(),
                format!(
                    "process `{pname}`: `{key}` names `{}`, which is not a service of the etna bus",
                    s.get_ref()
                ),
            ),
        }
    }
    set
}

/// One message per command service in `outputs` that node `node` (of
/// process `pname`, stamping `source`) publishes without being its producer.
fn wrong_producer(pname: &str, node: &str, source: SourceId, outputs: TopicSet) -> Vec<String> {
    outputs
        .iter()
        .filter_map(|t| {
            let producers = command_producers(t.service_name());
            if producers.is_empty() || producers.contains(&source) {
                return None;
            }
            let accepted: Vec<String> = producers
                .iter()
                .map(|s| format!("`{}`", s.process_name()))
                .collect();
            Some(format!(
                "process `{pname}`: node `{node}` publishes `{}` as source `{}`, but its \
                 consumers accept that command only from {}",
                t.service_name(),
                source.process_name(),
                accepted.join(" or ")
            ))
        })
        .collect()
}

/// The ports of `entry` (hosting `nodes`), or `None` when they are unknown.
fn ports_of(
    errors: &mut Errors,
    entry: &ProcessEntry,
    nodes: &[&str],
    scenario: &Scenario,
) -> Option<Ports> {
    let pname = entry.name.get_ref().as_str();
    let side = *entry.side.get_ref();
    let optional = topics(errors, pname, "optional_inputs", &entry.optional_inputs);
    if entry.inputs.is_some() || entry.outputs.is_some() {
        let inputs = topics(
            errors,
            pname,
            "inputs",
            entry.inputs.as_deref().unwrap_or(&[]),
        );
        let outputs = topics(
            errors,
            pname,
            "outputs",
            entry.outputs.as_deref().unwrap_or(&[]),
        );
        return Some(Ports {
            inputs,
            optional,
            outputs,
            watchdogs: Vec::new(),
            publish_periods: Vec::new(),
        });
    }
    if side == Side::Tool {
        return Some(Ports {
            inputs: TopicSet::all(),
            optional: TopicSet::all(),
            outputs: TopicSet::EMPTY,
            watchdogs: Vec::new(),
            publish_periods: Vec::new(),
        });
    }
    let node_name = |n: &str| {
        if side == Side::Hal {
            "hal_sim".to_string()
        } else {
            n.to_string()
        }
    };
    let mut ports = Ports {
        inputs: TopicSet::EMPTY,
        optional,
        outputs: TopicSet::EMPTY,
        watchdogs: Vec::new(),
        publish_periods: Vec::new(),
    };
    for n in nodes {
        let built = crate::sim::build_node(&node_name(n), scenario)?;
        match built {
            Ok(node) => {
                ports.inputs = union(ports.inputs, node.inputs());
                ports.outputs = union(ports.outputs, node.outputs());
                for message in wrong_producer(pname, n, node.source(), node.outputs()) {
                    errors.at(entry.name.span(), message);
                }
                let name = node.name();
                ports
                    .watchdogs
                    .extend(node.watchdogs().into_iter().map(|w| (name, w)));
                for t in node.outputs().iter() {
                    let period = node.publish_period_ticks(t);
                    match ports.publish_periods.iter_mut().find(|(p, _)| *p == t) {
                        Some((_, known)) => *known = (*known).min(period),
                        None => ports.publish_periods.push((t, period)),
                    }
                }
            }
            Err(e) => {
                errors.at(
                    entry.name.span(),
                    format!("process `{pname}`: node `{n}` cannot be built from the scenario: {e}"),
                );
                return None;
            }
        }
    }
    if side == Side::Hal {
        ports.optional = union(ports.optional, ports.inputs);
    }
    Some(ports)
}

/// Checks the data flow of `file` (its processes hosting `nodes`) against
/// `scenario`; `index_of` maps process names to entries. Returns the ports
/// of each process (`None`: unknown), for the checks across hosts.
pub(super) fn check(
    errors: &mut Errors,
    file: &GraphFile,
    nodes: &[Vec<&str>],
    index_of: &HashMap<&str, usize>,
    scenario: &Scenario,
) -> Vec<Option<Ports>> {
    let ports: Vec<Option<Ports>> = file
        .processes
        .iter()
        .zip(nodes)
        .map(|(entry, nodes)| ports_of(errors, entry, nodes, scenario))
        .collect();
    let produced = ports
        .iter()
        .flatten()
        .fold(TopicSet::EMPTY, |set, p| union(set, p.outputs));

    for (entry, p) in file.processes.iter().zip(&ports) {
        let Some(p) = p else { continue };
        let pname = entry.name.get_ref();
        for s in &entry.optional_inputs {
            if let Some(t) = Topic::from_service_name(s.get_ref()) {
                if !p.inputs.contains(t) {
                    errors.at(
                        s.span(),
                        format!(
                            "process `{pname}`: optional input `{}` is not an input of it (it reads {})",
                            s.get_ref(),
                            names(p.inputs)
                        ),
                    );
                }
            }
        }
        for t in p.inputs.iter() {
            if !produced.contains(t) && !p.optional.contains(t) {
                errors.at(
                    entry.name.span(),
                    format!(
                        "process `{pname}` reads `{}`, but no process of the graph publishes it; \
                         add its producer or list it in `optional_inputs`",
                        t.service_name()
                    ),
                );
            }
        }
    }

    for (entry, p) in file.processes.iter().zip(&ports) {
        let Some(dependent) = p else { continue };
        for dep in &entry.depends_on {
            let Some(&d) = index_of.get(dep.get_ref().as_str()) else {
                continue;
            };
            let Some(dependency) = &ports[d] else {
                continue;
            };
            let feeds = intersects(dependency.outputs, dependent.inputs);
            let listens_first = *file.processes[d].side.get_ref() == Side::Tool
                && intersects(dependent.outputs, dependency.inputs);
            if !(feeds || listens_first) {
                errors.at(
                    dep.span(),
                    format!(
                        "process `{}` depends on `{}`, but no data flows between them: `{}` publishes {}, \
                         `{}` reads {}; drop the dependency",
                        entry.name.get_ref(),
                        dep.get_ref(),
                        dep.get_ref(),
                        names(dependency.outputs),
                        entry.name.get_ref(),
                        names(dependent.inputs)
                    ),
                );
            }
        }
    }
    ports
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_node_publishing_a_command_it_does_not_produce_is_named_with_the_producer() {
        let outputs = TopicSet::of(&[Topic::trajectory, Topic::wheel_cmd, Topic::arm_mode]);
        let errors = wrong_producer("obc", "planner", SourceId::Planner, outputs);
        assert_eq!(errors.len(), 1, "{errors:?}");
        assert!(
            errors[0].contains("`etna/hal/wheel_cmd`")
                && errors[0].contains("as source `planner`")
                && errors[0].contains("only from `wheel_torque_interface`"),
            "{}",
            errors[0]
        );
        assert!(
            wrong_producer("rtc", "x", SourceId::WheelTorqueInterface, outputs)
                .iter()
                .any(|e| e.contains("`etna/obc/arm_mode`") && e.contains("`planner` or `deploy`"))
        );
    }
}
