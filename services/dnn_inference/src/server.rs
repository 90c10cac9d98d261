//! The serving loop's core: requests in, NN(Γ_k) out, reloads swapped in
//! between requests.

use crate::config::DnnInferenceConfig;
use crate::reloader::{stamp, LoadOutcome, Reloader};
use etna_contracts::services::{NN_RELOAD, NN_REQUEST_EVENT, NN_RESPONSE_EVENT};
use etna_contracts::{flags, NnReloadCmd, NnRequest, NnResponse, Sample, SourceId};
use etna_learning::{open_nn_event, open_nn_service, Network, NnIpc, NnNode, Workspace, OUTPUTS};
use etna_runtime::clock::monotonic_ns;
use etna_runtime::ipc::{self, IpcNode, Sub};
use etna_runtime::loop_stats::LoopStats;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server as RrServer;
use std::path::PathBuf;
use std::time::Duration;

/// A forward pass is counted as an overrun of the diagnostics beyond this
/// (the LB-MPC cycle budget of the issue: 1 ms including the round trip).
const ANSWER_BUDGET_NS: u64 = 1_000_000;

etna_runtime::named_counters! {
    /// Counters of dnn_inference's diagnostics.
    pub struct DnnCounters {
        /// Requests received.
        requests,
        /// Requests answered with NN(Γ_k).
        answered,
        /// Requests refused (bad sizes, NaN): answered with `n_outputs` = 0.
        refused_requests,
        /// Weights files swapped in after the first.
        reloads,
        /// Weights files refused (the running network stayed).
        refused_weights,
        /// Generation of the weights serving (1 = the file loaded at start).
        generation,
    }
}

/// What [`Server::serve`] did besides answering.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ServerEvent {
    /// New weights serve from now on.
    Reloaded {
        /// Their generation.
        generation: u32,
    },
    /// A weights file was refused; the running network stays.
    RefusedWeights(String),
}

/// dnn_inference: the server of `etna/obc/nn` with its weights.
pub struct Server {
    server: RrServer<NnIpc, NnRequest, (), NnResponse, ()>,
    requests_event: Listener<NnIpc>,
    response_event: Notifier<NnIpc>,
    reload_cmd: Sub<NnReloadCmd>,
    network: Network,
    workspace: Box<Workspace>,
    reloader: Reloader,
    weights: PathBuf,
    counters: DnnCounters,
    stats: LoopStats,
    seq: u64,
    last_tick: u64,
    _node: NnNode,
}

impl Server {
    /// Loads the weights of `config` (refusing to start on a bad file) and
    /// serves `etna/obc/nn` on `node`; reload commands arrive through
    /// `ipc_node` (the process' etna node).
    pub fn new(
        node: NnNode,
        ipc_node: &IpcNode,
        config: &DnnInferenceConfig,
    ) -> Result<Self, String> {
        let loaded = stamp(&config.weights);
        let network = etna_learning::load_weights(&config.weights).map_err(|e| e.to_string())?;
        let server = open_nn_service(&node)?
            .server_builder()
            .create()
            .map_err(|e| format!("cannot create the server of `etna/obc/nn`: {e:?}"))?;
        let requests_event = open_nn_event(&node, NN_REQUEST_EVENT)?
            .listener_builder()
            .create()
            .map_err(|e| format!("cannot listen on `{NN_REQUEST_EVENT}`: {e:?}"))?;
        let response_event = open_nn_event(&node, NN_RESPONSE_EVENT)?
            .notifier_builder()
            .create()
            .map_err(|e| format!("cannot notify `{NN_RESPONSE_EVENT}`: {e:?}"))?;
        let reload_cmd = ipc::subscriber::<NnReloadCmd>(ipc_node, NN_RELOAD)?;
        let reloader = Reloader::start(config.weights.clone(), config.poll_interval(), loaded)?;
        Ok(Self {
            server,
            requests_event,
            response_event,
            reload_cmd,
            network,
            workspace: Box::new(Workspace::new()),
            reloader,
            weights: config.weights.clone(),
            counters: DnnCounters {
                generation: 1,
                ..DnnCounters::default()
            },
            stats: LoopStats::default(),
            seq: 0,
            last_tick: 0,
            _node: node,
        })
    }

    /// The counters so far.
    pub fn counters(&self) -> DnnCounters {
        self.counters
    }

    /// Timing of the answers (compute per request) for the diagnostics.
    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// HAL tick of the newest request.
    pub fn last_tick(&self) -> u64 {
        self.last_tick
    }

    /// The network serving now.
    pub fn network(&self) -> &Network {
        &self.network
    }

    /// The weights file served.
    pub fn weights(&self) -> &std::path::Path {
        &self.weights
    }

    /// Waits up to `wait` for requests and answers every one queued; swaps
    /// in a network the loader finished (between two requests, never during
    /// one) and forwards reload commands to it. Returns the number of
    /// requests answered and what happened to the weights.
    pub fn serve(&mut self, wait: Duration) -> Result<(usize, Option<ServerEvent>), String> {
        let pending = self
            .server
            .has_requests()
            .map_err(|e| format!("etna/obc/nn: {e:?}"))?;
        if !pending {
            // A notification that came meanwhile returns at once.
            let _ = self.requests_event.timed_wait(|_| {}, wait);
        }
        let event = self.take_reload();
        let mut answered = 0;
        while let Some(active) = self
            .server
            .receive()
            .map_err(|e| format!("etna/obc/nn: receive failed: {e:?}"))?
        {
            let t0 = monotonic_ns();
            self.counters.requests += 1;
            self.seq += 1;
            let request: &NnRequest = active.payload();
            self.last_tick = request.header.tick;
            let mut response = NnResponse::zeroed();
            response.header = request.header;
            response.header.seq = self.seq;
            response.header.source_id = SourceId::DnnInference as u32;
            response.generation = self.counters.generation as u32;
            if request.validate().is_ok() {
                self.network
                    .forward(&mut self.workspace, &request.features, &mut response.output);
                response.n_outputs = OUTPUTS as u32;
                response.header.flags = flags::VALID;
                self.counters.answered += 1;
            } else {
                response.header.flags = flags::FAULT;
                self.counters.refused_requests += 1;
            }
            let sent = active
                .loan_uninit()
                .map(|r| r.write_payload(response).send());
            self.stats
                .record_cycle(None, monotonic_ns() - t0, ANSWER_BUDGET_NS);
            if let Err(e) = sent {
                return Err(format!("etna/obc/nn: cannot answer: {e:?}"));
            }
            answered += 1;
        }
        if answered > 0 {
            let _ = self.response_event.notify();
        }
        Ok((answered, event))
    }

    /// Applies what the loader finished, and forwards a reload command.
    fn take_reload(&mut self) -> Option<ServerEvent> {
        while let Ok(Some(_)) = self.reload_cmd.receive() {
            self.reloader.reload_now();
        }
        let outcome = self.reloader.try_take()?;
        Some(match outcome {
            LoadOutcome::Loaded(network) => {
                self.network = network;
                self.counters.reloads += 1;
                self.counters.generation += 1;
                ServerEvent::Reloaded {
                    generation: self.counters.generation as u32,
                }
            }
            LoadOutcome::Refused(reason) => {
                self.counters.refused_weights += 1;
                ServerEvent::RefusedWeights(reason)
            }
        })
    }
}
