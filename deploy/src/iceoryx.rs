//! What etna-deploy needs from iceoryx2 directly: removing the stale shared
//! memory of dead nodes (a crashed process leaves its segments behind),
//! listing live nodes and probing whether a service exists (readiness).

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// A node found by [`remove_dead_nodes`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    /// Node name (may be empty; iceoryx2 does not require one).
    pub name: String,
    /// Process that owned it.
    pub pid: i32,
    /// Executable of that process.
    pub executable: String,
}

impl std::fmt::Display for NodeInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = if self.name.is_empty() {
            "<unnamed>"
        } else {
            &self.name
        };
        write!(f, "{name} (pid {}, {})", self.pid, self.executable)
    }
}

/// Result of a dead-node sweep.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NodeSweep {
    /// Dead nodes whose stale resources were removed.
    pub removed: Vec<NodeInfo>,
    /// Dead nodes that could not be cleaned, with the reason.
    pub failed: Vec<(NodeInfo, String)>,
    /// Nodes still alive that belong to the given processes.
    pub alive_of_interest: Vec<NodeInfo>,
}

fn info_of(details: &Option<iceoryx2::node::NodeDetails>) -> NodeInfo {
    match details {
        Some(d) => NodeInfo {
            name: d.name().as_str().to_string(),
            pid: d.process_id().value(),
            executable: d.executable().to_string(),
        },
        None => NodeInfo {
            name: String::new(),
            pid: -1,
            executable: "<unknown>".into(),
        },
    }
}

/// Removes the stale resources of every dead iceoryx2 node on this machine,
/// and lists live nodes owned by a process for which `of_interest(pid)` holds.
pub fn remove_dead_nodes(of_interest: impl Fn(i32) -> bool) -> Result<NodeSweep, String> {
    let mut sweep = NodeSweep::default();
    Node::<ipc::Service>::list(&graph_config(), |state| {
        match state {
            NodeState::Dead(view) => {
                let info = info_of(view.details());
                match view.try_remove_stale_resources() {
                    Ok(()) => sweep.removed.push(info),
                    Err(e) => sweep.failed.push((info, format!("{e:?}"))),
                }
            }
            NodeState::Alive(view) => {
                let info = info_of(view.details());
                if of_interest(info.pid) {
                    sweep.alive_of_interest.push(info);
                }
            }
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("cannot list iceoryx2 nodes: {e:?}"))?;
    Ok(sweep)
}

/// The live iceoryx2 nodes under the graph's prefix owned by a process for
/// which `of_interest(pid)` holds (nothing is cleaned).
pub fn live_nodes(of_interest: impl Fn(i32) -> bool) -> Result<Vec<NodeInfo>, String> {
    let mut live = Vec::new();
    Node::<ipc::Service>::list(&graph_config(), |state| {
        if let NodeState::Alive(view) = state {
            let info = info_of(view.details());
            if of_interest(info.pid) {
                live.push(info);
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("cannot list iceoryx2 nodes: {e:?}"))?;
    Ok(live)
}

const PATTERNS: [MessagingPattern; 4] = [
    MessagingPattern::PublishSubscribe,
    MessagingPattern::Event,
    MessagingPattern::RequestResponse,
    MessagingPattern::Blackboard,
];

/// Whether an iceoryx2 service called `name` exists, whatever its messaging pattern.
pub fn service_exists(name: &str) -> Result<bool, String> {
    let service_name =
        ServiceName::new(name).map_err(|e| format!("invalid service name {name:?}: {e:?}"))?;
    for pattern in PATTERNS {
        match ipc::Service::does_exist(&service_name, &graph_config(), pattern) {
            Ok(true) => return Ok(true),
            Ok(false) => {}
            Err(e) => return Err(format!("cannot probe service {name:?}: {e:?}")),
        }
    }
    Ok(false)
}

/// Names of the existing services that start with `prefix`, sorted.
pub fn services_with_prefix(prefix: &str) -> Result<Vec<String>, String> {
    let mut names = Vec::new();
    ipc::Service::list(&graph_config(), |details| {
        let name = details.static_details.name().as_str();
        if name.starts_with(prefix) {
            names.push(name.to_string());
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("cannot list iceoryx2 services: {e:?}"))?;
    names.sort();
    names.dedup();
    Ok(names)
}

/// The iceoryx2 configuration of the graph: the global one with the file
/// prefix of `ETNA_IPC_PREFIX`, exactly as the graph's processes use it.
fn graph_config() -> Config {
    etna_runtime::ipc::ipc_config().unwrap_or_else(|e| {
        eprintln!("etna-deploy: {e}; using iceoryx2's default prefix");
        Config::global_config().clone()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_created_service_exists_until_its_owner_drops_it() {
        let name = format!("etna/test/deploy/probe_{}", std::process::id());
        assert!(!service_exists(&name).unwrap());
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .expect("iceoryx2 node");
        let service = node
            .service_builder(&ServiceName::new(&name).unwrap())
            .event()
            .create()
            .expect("event service");
        assert!(service_exists(&name).unwrap());
        assert!(services_with_prefix("etna/test/deploy/")
            .unwrap()
            .contains(&name));
        drop(service);
        assert!(!service_exists(&name).unwrap());
        drop(node);
    }

    #[test]
    fn sweep_reports_our_own_live_node() {
        let node = NodeBuilder::new()
            .create::<ipc::Service>()
            .expect("iceoryx2 node");
        let me = std::process::id() as i32;
        let sweep = remove_dead_nodes(|pid| pid == me).unwrap();
        assert!(sweep.alive_of_interest.iter().any(|n| n.pid == me));
        drop(node);
    }
}
