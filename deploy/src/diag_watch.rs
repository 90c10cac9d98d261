//! Watches `etna/diag/<process>` of every process of a running graph: the
//! progress line shows cycles and overruns, the report uses the last summary.
//! It also publishes etna-deploy's own diagnostics, `etna/diag/etna_deploy`,
//! at once on every death and restart, so that the recording holds the
//! failure policy's transitions beside the samples they affected.

use crate::graph::Graph;
use crate::supervisor::{Hooks, Incident, Transition};
use etna_contracts::services::diag_service;
use etna_contracts::{Diag, SourceId};
use etna_runtime::diagnostics::DiagPublisher;
use etna_runtime::ipc::{self, IpcNode, Sub};
use etna_runtime::loop_stats::LoopStats;
use etna_runtime::NamedCounters;
use std::collections::BTreeMap;
use std::time::Duration;

/// The name of etna-deploy's diagnostics (`etna/diag/etna_deploy`).
pub const DEPLOY_DIAG_NAME: &str = "etna_deploy";

etna_runtime::named_counters! {
    /// etna-deploy's diagnostics: the failure policy's transitions so far.
    pub struct DeployCounters {
        /// Processes that died while the graph ran.
        deaths,
        /// Restarts started.
        restarts,
        /// Deaths that stopped the graph (no restart left or allowed).
        fatal_deaths,
    }
}

/// Subscribers to the diagnostics of a graph's processes.
pub struct DiagWatch {
    node: Option<IpcNode>,
    /// `etna/diag/etna_deploy`, opened with the node.
    publisher: Option<DiagPublisher>,
    counters: DeployCounters,
    /// HAL tick of the newest HAL summary (stamps etna-deploy's diagnostics).
    hal_tick: u64,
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
            publisher: None,
            counters: DeployCounters::default(),
            hal_tick: 0,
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
        match ipc::create_node(DEPLOY_DIAG_NAME) {
            Ok(node) => {
                match DiagPublisher::new(
                    &node,
                    DEPLOY_DIAG_NAME,
                    SourceId::Deploy,
                    Default::default(),
                ) {
                    Ok(p) => self.publisher = Some(p),
                    Err(e) => eprintln!("etna-deploy: diagnostics publisher: {e}"),
                }
                self.node = Some(node);
            }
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
        if let Some(hal) = self.latest.get(&self.hal) {
            self.hal_tick = hal.header.tick;
        }
    }

    /// Publishes etna-deploy's counters now.
    fn publish_counters(&mut self) {
        let counters: NamedCounters = self.counters.named();
        if let Some(p) = self.publisher.as_mut() {
            p.maybe_publish(&LoopStats::default(), 0, &counters, self.hal_tick, true);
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
        self.publisher = None;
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
    fn on_transition(&mut self, incident: &Incident) {
        match incident.what {
            Transition::Died { restart_in, .. } => {
                self.counters.deaths += 1;
                if restart_in.is_none() {
                    self.counters.fatal_deaths += 1;
                }
            }
            Transition::Restarted { .. } => self.counters.restarts += 1,
        }
        self.poll();
        self.publish_counters();
    }

    fn on_graph_stopped(&mut self) {
        self.poll();
        self.close();
    }
}
