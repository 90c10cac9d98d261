//! [`NnClient`]: lbmpc's side of the request-response service `etna/obc/nn`
//! (iceoryx2), with a deadline. The request carries Γ_k (Eq. 4.58), the
//! response NN(Γ_k) (Eq. 4.60). A client notifies
//! [`NN_REQUEST_EVENT`] after sending (dnn_inference sleeps on it) and waits
//! on [`NN_RESPONSE_EVENT`] for the answer, never longer than the deadline:
//! a late or absent dnn_inference yields `None`, and the MPC runs without the
//! DNN term for that cycle.

use crate::{HORIZON, INPUTS, OUTPUTS};
use etna_contracts::samples::nn::{NN_FEATURES, NN_SEQUENCE};
use etna_contracts::services::{qos, NN, NN_REQUEST_EVENT, NN_RESPONSE_EVENT};
use etna_contracts::{flags, NnRequest, NnResponse, Sample, SourceId};
use etna_runtime::clock::monotonic_ns;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::request_response::PortFactory;
use std::time::Duration;

/// The iceoryx2 flavour of `etna/obc/nn` and its events: inter-process and
/// thread-safe, so that a client can live inside a `Node` (which is `Send`).
pub type NnIpc = ipc_threadsafe::Service;
/// An iceoryx2 node of that flavour.
pub type NnNode = iceoryx2::node::Node<NnIpc>;
/// The request-response service `etna/obc/nn`.
pub type NnService = PortFactory<NnIpc, NnRequest, (), NnResponse, ()>;

/// A node of the [`NnIpc`] flavour named `name`, under the prefix of
/// `ETNA_IPC_PREFIX` (as every etna process; signal handling is ours).
pub fn create_nn_node(name: &str) -> Result<NnNode, String> {
    create_nn_node_with(name, &etna_runtime::ipc::ipc_config()?)
}

/// A node of the [`NnIpc`] flavour named `name` with `config` (a test's own prefix).
pub fn create_nn_node_with(name: &str, config: &Config) -> Result<NnNode, String> {
    let node_name: NodeName = name
        .try_into()
        .map_err(|e| format!("invalid node name `{name}`: {e:?}"))?;
    set_log_level_from_env_or(LogLevel::Error);
    NodeBuilder::new()
        .name(&node_name)
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<NnIpc>()
        .map_err(|e| format!("cannot create iceoryx2 node `{name}`: {e:?}"))
}

/// The event `name` of the [`NnIpc`] flavour.
pub fn open_nn_event(
    node: &NnNode,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<NnIpc>, String> {
    let service: ServiceName = name
        .try_into()
        .map_err(|e| format!("invalid service name `{name}`: {e:?}"))?;
    node.service_builder(&service)
        .event()
        .max_listeners(qos::MAX_EVENT_PORTS)
        .max_notifiers(qos::MAX_EVENT_PORTS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .map_err(|e| format!("cannot open event `{name}`: {e:?}"))
}

/// Requests a client may have in flight (a late one stays until dropped).
const MAX_ACTIVE_REQUESTS: usize = 2;
/// Clients of the service: lbmpc, a benchmark or test, a monitor.
const MAX_CLIENTS: usize = 4;
/// Servers: dnn_inference and a replacement while it restarts.
const MAX_SERVERS: usize = 2;

/// Opens (or creates) `etna/obc/nn` with the QoS every client and server
/// agrees on: the newest request replaces an unread one (safe overflow),
/// two requests in flight per client, one response each.
pub fn open_nn_service(node: &NnNode) -> Result<NnService, String> {
    let name: ServiceName = NN
        .try_into()
        .map_err(|e| format!("invalid service name `{NN}`: {e:?}"))?;
    node.service_builder(&name)
        .request_response::<NnRequest, NnResponse>()
        .max_active_requests_per_client(MAX_ACTIVE_REQUESTS)
        .max_response_buffer_size(1)
        .max_clients(MAX_CLIENTS)
        .max_servers(MAX_SERVERS)
        .max_nodes(qos::MAX_NODES)
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true)
        .open_or_create()
        .map_err(|e| format!("cannot open service `{NN}`: {e:?}"))
}

/// What a client counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NnClientCounters {
    /// Requests asked for.
    pub requests: u64,
    /// Answered within the deadline.
    pub answered: u64,
    /// No answer within the deadline (dnn_inference late or stalled).
    pub late: u64,
    /// No dnn_inference connected to the service.
    pub absent: u64,
    /// Refused: an answer that failed validation or a request dnn_inference
    /// refused, or an iceoryx2 error.
    pub refused: u64,
}

/// An answer of dnn_inference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NnAnswer {
    /// NN(Γ_k): (Δx̂, Δŷ, Δθ̂) of step 1, then step 2, …, step-major.
    pub output: [f32; OUTPUTS],
    /// Weights generation that answered (1 at start, + 1 per hot reload).
    pub generation: u32,
    /// Time from the request to the answer, ns.
    pub round_trip_ns: u64,
}

impl NnAnswer {
    /// The offsets E_i of the MPC prediction, Eq. (4.54)/(4.61): row i − 1
    /// is (Δx̂, Δŷ, Δθ̂) of step i.
    pub fn offsets(&self) -> [[f64; 3]; HORIZON] {
        std::array::from_fn(|i| std::array::from_fn(|a| f64::from(self.output[3 * i + a])))
    }
}

/// The client of dnn_inference (one per process; not shared between threads).
pub struct NnClient {
    client: Client<NnIpc, NnRequest, (), NnResponse, ()>,
    request_event: Notifier<NnIpc>,
    response_event: Listener<NnIpc>,
    source: SourceId,
    seq: u64,
    counters: NnClientCounters,
    // Dropped last: the ports above belong to it.
    _node: NnNode,
}

impl NnClient {
    /// A client on a new iceoryx2 node named `node_name`, under the prefix of
    /// `ETNA_IPC_PREFIX` (as every etna process); `source` stamps the requests.
    pub fn connect(node_name: &str, source: SourceId) -> Result<Self, String> {
        Self::with_node(create_nn_node(node_name)?, source)
    }

    /// A client on `node` (a test gives it a configuration of its own).
    pub fn with_node(node: NnNode, source: SourceId) -> Result<Self, String> {
        let client = open_nn_service(&node)?
            .client_builder()
            .create()
            .map_err(|e| format!("cannot create a client of `{NN}`: {e:?}"))?;
        let request_event = open_nn_event(&node, NN_REQUEST_EVENT)?
            .notifier_builder()
            .create()
            .map_err(|e| format!("cannot create a notifier on `{NN_REQUEST_EVENT}`: {e:?}"))?;
        let response_event = open_nn_event(&node, NN_RESPONSE_EVENT)?
            .listener_builder()
            .create()
            .map_err(|e| format!("cannot create a listener on `{NN_RESPONSE_EVENT}`: {e:?}"))?;
        Ok(Self {
            client,
            request_event,
            response_event,
            source,
            seq: 0,
            counters: NnClientCounters::default(),
            _node: node,
        })
    }

    /// What this client counted so far.
    pub fn counters(&self) -> NnClientCounters {
        self.counters
    }

    /// Asks dnn_inference for NN(Γ_k) of `features` (Γ_k, l × n_γ, oldest
    /// first, as [`crate::FeatureHistory::feature_matrix`] gives it) at HAL
    /// `tick`, waiting at most `deadline`. `None` when nobody serves
    /// `etna/obc/nn`, when no valid answer came within the deadline, or when
    /// the request was refused; each is counted.
    pub fn request(
        &mut self,
        tick: u64,
        stamp_ns: u64,
        features: &[f32; INPUTS],
        deadline: Duration,
    ) -> Option<NnAnswer> {
        let start = monotonic_ns();
        let deadline_ns = start.saturating_add(deadline.as_nanos().min(u64::MAX as u128) as u64);
        self.counters.requests += 1;
        self.seq += 1;
        let mut request = match self.client.loan() {
            Ok(r) => r,
            Err(_) => {
                self.counters.refused += 1;
                return None;
            }
        };
        {
            let r = request.payload_mut();
            r.header.seq = self.seq;
            r.header.tick = tick;
            r.header.stamp_ns = stamp_ns;
            r.header.source_id = self.source as u32;
            r.header.flags = flags::VALID;
            r.seq_len = NN_SEQUENCE as u32;
            r.n_features = NN_FEATURES as u32;
            r.features = *features;
        }
        let pending = match request.send() {
            Ok(p) => p,
            Err(_) => {
                self.counters.refused += 1;
                return None;
            }
        };
        if pending.number_of_server_connections() == 0 {
            self.counters.absent += 1;
            return None;
        }
        let _ = self.request_event.notify();
        loop {
            match pending.receive() {
                Ok(Some(response)) => {
                    let r: &NnResponse = response.payload();
                    if r.validate().is_err() || r.n_outputs as usize != OUTPUTS {
                        self.counters.refused += 1;
                        return None;
                    }
                    self.counters.answered += 1;
                    return Some(NnAnswer {
                        output: r.output,
                        generation: r.generation,
                        round_trip_ns: monotonic_ns() - start,
                    });
                }
                Ok(None) => {}
                Err(_) => {
                    self.counters.refused += 1;
                    return None;
                }
            }
            if !pending.is_connected() {
                // The server went away with the request.
                self.counters.absent += 1;
                return None;
            }
            let now = monotonic_ns();
            if now >= deadline_ns {
                self.counters.late += 1;
                return None;
            }
            // Woken by any answer of the service (also another client's):
            // the loop looks again.
            let _ = self
                .response_event
                .timed_wait(|_| {}, Duration::from_nanos(deadline_ns - now));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_client_may_move_into_a_node() {
        fn assert_send<T: Send>() {}
        assert_send::<NnClient>();
    }

    #[test]
    fn offsets_are_step_major() {
        let mut output = [0.0f32; OUTPUTS];
        for (i, o) in output.iter_mut().enumerate() {
            *o = i as f32;
        }
        let a = NnAnswer {
            output,
            generation: 1,
            round_trip_ns: 0,
        };
        let e = a.offsets();
        assert_eq!(e[0], [0.0, 1.0, 2.0]);
        assert_eq!(e[9], [27.0, 28.0, 29.0]);
    }
}
