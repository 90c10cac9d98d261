//! The iceoryx2 side: services opened with the contract's QoS, typed ports
//! for every bus topic, validation of every received sample, and the
//! lockstep visibility rule.

use crate::bus::{Bus, Outbox, Producer, SampleVisitor, Topic, TopicSet};
use etna_contracts::services::qos;
use etna_contracts::{for_each_topic, Sample};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::fmt::Debug;

/// The iceoryx2 node type used by every etna process.
pub type IpcNode = iceoryx2::node::Node<ipc::Service>;
/// The iceoryx2 service flavour (inter-process).
pub type IpcService = ipc::Service;
/// Event listener.
pub type IpcListener = Listener<ipc::Service>;
/// Event notifier.
pub type IpcNotifier = Notifier<ipc::Service>;
/// Publisher of a sample type.
pub type Pub<T> = Publisher<ipc::Service, T, ()>;
/// Subscriber of a sample type.
pub type Sub<T> = Subscriber<ipc::Service, T, ()>;

/// Environment variable naming the iceoryx2 file prefix of a graph (default
/// `iox2_`). Tests give each graph its own prefix so that graphs running at
/// the same time on one machine never see each other's services.
pub const PREFIX_ENV: &str = "ETNA_IPC_PREFIX";

fn set_semantic<const N: usize, T: SemanticString<N>>(
    field: &mut T,
    value: &str,
) -> Result<(), String> {
    *field =
        T::new(value.as_bytes()).map_err(|e| format!("invalid {PREFIX_ENV} `{value}`: {e:?}"))?;
    Ok(())
}

/// The iceoryx2 configuration of this process: the global one with the
/// prefix of [`PREFIX_ENV`] if set.
pub fn ipc_config() -> Result<Config, String> {
    let mut config = Config::global_config().clone();
    if let Ok(prefix) = std::env::var(PREFIX_ENV) {
        set_semantic(&mut config.global.prefix, &prefix)?;
    }
    Ok(config)
}

/// Creates the iceoryx2 node of a process (signal handling is ours, not iceoryx2's).
pub fn create_node(process: &str) -> Result<IpcNode, String> {
    let name: NodeName = process
        .try_into()
        .map_err(|e| format!("invalid node name `{process}`: {e:?}"))?;
    // iceoryx2 warns when no config file exists; defaults are what we want.
    set_log_level_from_env_or(LogLevel::Error);
    let config = ipc_config()?;
    NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("cannot create iceoryx2 node `{process}`: {e:?}"))
}

fn service_name(name: &str) -> Result<ServiceName, String> {
    name.try_into()
        .map_err(|e| format!("invalid service name `{name}`: {e:?}"))
}

/// Opens (or creates) the pub-sub service `name` with the contract's QoS.
pub fn open_pubsub<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &IpcNode,
    name: &str,
) -> Result<
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    String,
> {
    // Many-to-one services (every participant acknowledges) take more publishers.
    let publishers = if name == etna_contracts::services::LOCKSTEP_ACK {
        qos::MAX_EVENT_PORTS
    } else {
        qos::MAX_PUBLISHERS
    };
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .max_publishers(publishers)
        .max_subscribers(qos::MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .subscriber_max_buffer_size(qos::SUBSCRIBER_BUFFER)
        .subscriber_max_borrowed_samples(qos::MAX_BORROWED)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| format!("cannot open service `{name}`: {e:?}"))
}

/// Opens (or creates) the event service `name`.
pub fn open_event(
    node: &IpcNode,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, String> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_listeners(qos::MAX_EVENT_PORTS)
        .max_notifiers(qos::MAX_EVENT_PORTS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .map_err(|e| format!("cannot open event `{name}`: {e:?}"))
}

/// A publisher of `T` on `name`.
pub fn publisher<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &IpcNode,
    name: &str,
) -> Result<Pub<T>, String> {
    open_pubsub::<T>(node, name)?
        .publisher_builder()
        .create()
        .map_err(|e| format!("cannot create publisher on `{name}`: {e:?}"))
}

/// A subscriber of `T` on `name`.
pub fn subscriber<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &IpcNode,
    name: &str,
) -> Result<Sub<T>, String> {
    open_pubsub::<T>(node, name)?
        .subscriber_builder()
        .create()
        .map_err(|e| format!("cannot create subscriber on `{name}`: {e:?}"))
}

/// A listener on the event `name`.
pub fn listener(node: &IpcNode, name: &str) -> Result<Listener<ipc::Service>, String> {
    open_event(node, name)?
        .listener_builder()
        .create()
        .map_err(|e| format!("cannot create listener on `{name}`: {e:?}"))
}

/// A notifier on the event `name`.
pub fn notifier(node: &IpcNode, name: &str) -> Result<Notifier<ipc::Service>, String> {
    open_event(node, name)?
        .notifier_builder()
        .create()
        .map_err(|e| format!("cannot create notifier on `{name}`: {e:?}"))
}

/// Sends a copy of `sample`.
pub fn send<T: Debug + ZeroCopySend + Copy + 'static>(p: &Pub<T>, sample: T) -> Result<(), String> {
    p.send_copy(sample)
        .map(|_| ())
        .map_err(|e| format!("send failed: {e:?}"))
}

/// Where a received sample may go under the lockstep rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Visibility {
    /// Realtime: the newest sample is always visible.
    Newest,
    /// Lockstep at tick k: HAL samples with tick ≤ k, node samples with tick < k.
    Lockstep(u64),
}

impl Visibility {
    fn admits(self, producer: Producer, tick: u64) -> bool {
        match self {
            Visibility::Newest => true,
            Visibility::Lockstep(k) => match producer {
                Producer::Hal => tick <= k,
                Producer::Node => tick < k,
            },
        }
    }
}

/// Capacity of the held-back queue per input (at most one tick ahead per publisher).
const PENDING: usize = 8;

/// A subscriber with a small queue of samples not yet visible.
struct InputPort<T: Sample + ZeroCopySend> {
    sub: Sub<T>,
    pending: [Option<T>; PENDING],
    faults: u64,
    last_error: Option<String>,
}

impl<T: Sample + ZeroCopySend> InputPort<T> {
    fn new(sub: Sub<T>) -> Self {
        Self {
            sub,
            pending: [None; PENDING],
            faults: 0,
            last_error: None,
        }
    }

    /// Moves every visible sample (pending first, then the queue) into `slot`,
    /// keeping the newest by (tick, sequence) so that the result does not
    /// depend on whether a sample waited in the held-back queue.
    /// Returns `true` if `slot` changed.
    fn drain(&mut self, producer: Producer, vis: Visibility, slot: &mut Option<T>) -> bool {
        fn newer<T: Sample>(candidate: &T, current: &Option<T>) -> bool {
            match current {
                None => true,
                Some(c) => {
                    let (a, b) = (candidate.header(), c.header());
                    (a.tick, a.seq) >= (b.tick, b.seq)
                }
            }
        }
        let mut changed = false;
        for p in self.pending.iter_mut() {
            if let Some(s) = p {
                if vis.admits(producer, s.header().tick) {
                    if newer(s, slot) {
                        *slot = Some(*s);
                        changed = true;
                    }
                    *p = None;
                }
            }
        }
        loop {
            let received = match self.sub.receive() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => {
                    self.faults += 1;
                    self.last_error = Some(format!("receive failed: {e:?}"));
                    break;
                }
            };
            // Validated where it lies: the sample is borrowed (no publisher
            // may reuse it meanwhile), and only a good one is copied, once.
            let sample: &T = received.payload();
            if let Err(e) = sample.validate() {
                // A bad sample never reaches the core; the newest good one stays.
                self.faults += 1;
                self.last_error = Some(e.to_string());
                continue;
            }
            if vis.admits(producer, sample.header().tick) {
                if newer(sample, slot) {
                    *slot = Some(*sample);
                    changed = true;
                }
            } else if let Some(free) = self.pending.iter_mut().find(|p| p.is_none()) {
                *free = Some(*sample);
            } else {
                self.faults += 1;
                self.last_error = Some("held-back queue full (a producer ran ahead)".into());
            }
        }
        changed
    }
}

macro_rules! define_ports {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        /// Publishers for a node's outputs.
        #[derive(Default)]
        pub struct OutputPorts {
            $( $field: Option<Pub<$ty>>, )*
        }

        impl OutputPorts {
            /// Creates a publisher for every topic in `topics`.
            pub fn new(node: &IpcNode, topics: TopicSet) -> Result<Self, String> {
                let mut ports = Self::default();
                $(
                    if topics.contains(Topic::$field) {
                        ports.$field = Some(publisher::<$ty>(node, $service)?);
                    }
                )*
                Ok(ports)
            }

            /// Publishes every output present in `out` (outputs without a port are an error).
            ///
            /// The platform state goes last: a consumer that has seen the state
            /// of tick k then also finds every other HAL sample of tick k in its
            /// queues (they were delivered before), whenever it happens to drain.
            pub fn publish(&self, out: &Outbox) -> Result<(), String> {
                $(
                    if let Some(s) = out.$field.filter(|_| Topic::$field != Topic::platform_state) {
                        match &self.$field {
                            Some(p) => send(p, s).map_err(|e| format!("{}: {e}", $service))?,
                            None => return Err(format!("output on undeclared topic {}", $service)),
                        }
                    }
                )*
                if let Some(s) = out.platform_state {
                    match &self.platform_state {
                        Some(p) => send(p, s).map_err(|e| format!("etna/hal/platform_state: {e}"))?,
                        None => return Err("output on undeclared topic etna/hal/platform_state".into()),
                    }
                }
                Ok(())
            }
        }

        /// Subscribers for a node's inputs, with validation and the lockstep rule.
        #[derive(Default)]
        pub struct InputPorts {
            $( $field: Option<InputPort<$ty>>, )*
        }

        impl InputPorts {
            /// Creates a subscriber for every topic in `topics`.
            pub fn new(node: &IpcNode, topics: TopicSet) -> Result<Self, String> {
                let mut ports = Self::default();
                $(
                    if topics.contains(Topic::$field) {
                        ports.$field = Some(InputPort::new(subscriber::<$ty>(node, $service)?));
                    }
                )*
                Ok(ports)
            }

            /// Drains every subscriber into `bus` under `vis`; returns the topics updated.
            pub fn drain(&mut self, bus: &mut Bus, vis: Visibility) -> TopicSet {
                let mut updated = TopicSet::EMPTY;
                $(
                    if let Some(p) = self.$field.as_mut() {
                        if p.drain(Producer::$producer, vis, &mut bus.$field) {
                            updated = updated.with(Topic::$field);
                        }
                    }
                )*
                updated
            }

            /// Samples refused (invalid, or queue errors) so far.
            pub fn faults(&self) -> u64 {
                0 $( + self.$field.as_ref().map(|p| p.faults).unwrap_or(0) )*
            }

            /// The most recent refusal reason, if any (for logs).
            pub fn take_last_error(&mut self) -> Option<(Topic, String)> {
                $(
                    if let Some(p) = self.$field.as_mut() {
                        if let Some(e) = p.last_error.take() {
                            return Some((Topic::$field, e));
                        }
                    }
                )*
                None
            }
        }

        /// Raw subscribers for every topic (the recorder), yielding JSON.
        #[derive(Default)]
        pub struct RecordingPorts {
            $( $field: Option<Sub<$ty>>, )*
        }

        impl RecordingPorts {
            /// Subscribes to every bus topic.
            pub fn new(node: &IpcNode) -> Result<Self, String> {
                Ok(Self { $( $field: Some(subscriber::<$ty>(node, $service)?), )* })
            }

            /// Drains every subscriber, handing each sample to `visitor` in
            /// arrival order per topic. Invalid samples are handed over too, so
            /// that nothing received is lost (the visitor flags them).
            pub fn drain<V: SampleVisitor>(&mut self, visitor: &mut V) -> usize {
                let mut n = 0;
                $(
                    if let Some(sub) = self.$field.as_ref() {
                        while let Ok(Some(s)) = sub.receive() {
                            let sample: $ty = *s.payload();
                            visitor.visit(Topic::$field, &sample);
                            n += 1;
                        }
                    }
                )*
                n
            }
        }
    };
}

for_each_topic!(define_ports);
