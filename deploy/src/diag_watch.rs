//! Watches `etna/diag/<process>` of every process of a running graph: the
//! progress line shows cycles and overruns, the report uses the last summary.

use crate::graph::Graph;
use crate::supervisor::Hooks;
use etna_contracts::services::diag_service;
use etna_contracts::Diag;
use etna_runtime::ipc::{self, IpcNode, Sub};
use std::collections::BTreeMap;
use std::time::Duration;

/// Subscribers to the diagnostics of a graph's processes.
pub struct DiagWatch {
    node: Option<IpcNode>,
    names: Vec<String>,
    subs: BTreeMap<String, Sub<Diag>>,
    latest: BTreeMap<String, Diag>,
    hal: String,
    /// Why the node could not be created (yet); reported once.
    node_error: Option<String>,
    /// `false` after [`Self::close`]: no node is created again.
    open: bool,
}

impl DiagWatch {
    /// A watch for every process of `graph` (subscribes lazily, as services appear).
    pub fn new(graph: &Graph) -> Self {
        let names = graph
            .processes
            .iter()
            .flat_map(|p| p.nodes())
            .map(str::to_string)
            .collect();
        let mut watch = Self {
            node: None,
            names,
            subs: BTreeMap::new(),
            latest: BTreeMap::new(),
            hal: graph.hal().map(|h| h.name.clone()).unwrap_or_default(),
            node_error: None,
            open: true,
        };
        watch.ensure_node();
        watch
    }

    /// Creates the iceoryx2 node if there is none yet: a failed creation
    /// is retried at the next poll rather than leaving the watch blind for
    /// the whole run, and its reason is printed once.
    fn ensure_node(&mut self) {
        if self.node.is_some() || !self.open {
            return;
        }
        match ipc::create_node("etna_deploy") {
            Ok(node) => self.node = Some(node),
            Err(e) => {
                if self.node_error.is_none() {
                    eprintln!("etna-deploy: diagnostics watch: {e} (retrying)");
                }
                self.node_error = Some(e);
            }
        }
    }

    /// Drains every subscriber; subscribes to services that appeared.
    pub fn poll(&mut self) {
        self.ensure_node();
        let Some(node) = self.node.as_ref() else {
            return;
        };
        for name in &self.names {
            if !self.subs.contains_key(name) {
                if let Ok(sub) = ipc::subscriber::<Diag>(node, &diag_service(name)) {
                    self.subs.insert(name.clone(), sub);
                }
            }
        }
        for (name, sub) in &self.subs {
            while let Ok(Some(s)) = sub.receive() {
                self.latest.insert(name.clone(), *s.payload());
            }
        }
    }

    /// The newest summary of every process that published one, in graph order.
    pub fn summaries(&self) -> Vec<Diag> {
        self.names
            .iter()
            .filter_map(|n| self.latest.get(n).copied())
            .collect()
    }

    /// Why the watch's iceoryx2 node could not be created, if it never was.
    pub fn node_error(&self) -> Option<&str> {
        match (&self.node, self.subs.is_empty(), &self.node_error) {
            (None, true, Some(e)) if self.latest.is_empty() => Some(e),
            _ => None,
        }
    }

    /// Drops the iceoryx2 node (before the graph's cleanup check).
    pub fn close(&mut self) {
        self.subs.clear();
        self.node = None;
        self.open = false;
    }
}

impl Hooks for DiagWatch {
    fn on_progress(&mut self, _elapsed: Duration) -> Option<String> {
        self.poll();
        let hal = self.latest.get(&self.hal)?;
        let overruns: u64 = self.latest.values().map(|d| d.overruns).sum();
        let faults: u64 = self.latest.values().map(|d| d.faults).sum();
        Some(format!(
            "HAL cycles {}, overruns {overruns}, faults {faults}, HAL→commands p99 {:.0} µs",
            hal.cycles,
            hal.e2e_ns[1] as f64 / 1000.0
        ))
    }

    /// Takes the last summaries and drops the subscriptions, so that the
    /// supervisor's check after the stop does not find our own diagnostics
    /// services.
    fn on_graph_stopped(&mut self) {
        self.poll();
        self.close();
    }
}
