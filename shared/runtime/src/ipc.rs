//! The iceoryx2 side: services opened with the contract's QoS, typed ports
//! for every bus topic, validation of every received sample, and the
//! lockstep visibility rule.

use crate::bus::{Bus, Outbox, Producer, SampleVisitor, Topic, TopicSet};
use crate::clock::ClockMode;
use crate::sample_drop::SampleDrop;
use etna_contracts::services::{command_producers, qos};
use etna_contracts::{for_each_topic, Sample, SourceId};
use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::fmt::Debug;

/// The marker of types iceoryx2 may place in shared memory (every sample type).
pub use iceoryx2::prelude::ZeroCopySend;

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
    create_node_with(process, ipc_config()?)
}

/// [`create_node`] on the iceoryx2 prefix `prefix` rather than the one of
/// [`PREFIX_ENV`]: a test's thread joining the graph it started.
pub fn create_node_with_prefix(process: &str, prefix: &str) -> Result<IpcNode, String> {
    let mut config = Config::global_config().clone();
    set_semantic(&mut config.global.prefix, prefix)?;
    create_node_with(process, config)
}

fn create_node_with(process: &str, config: Config) -> Result<IpcNode, String> {
    let name: NodeName = process
        .try_into()
        .map_err(|e| format!("invalid node name `{process}`: {e:?}"))?;
    // iceoryx2 warns when no config file exists; defaults are what we want.
    set_log_level_from_env_or(LogLevel::Error);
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

/// Sends a copy of `sample`; returns the number of subscribers it was
/// delivered to. The services keep no history (`history_size(0)`), so a
/// sample sent while nobody subscribes is gone: a one-shot command must
/// check for 0 (see [`no_subscriber`]), a periodic stream may ignore it.
pub fn send<T: Debug + ZeroCopySend + Copy + 'static>(
    p: &Pub<T>,
    sample: T,
) -> Result<usize, String> {
    p.send_copy(sample)
        .map_err(|e| format!("send failed: {e:?}"))
}

/// The error of a one-shot command on `service` that reached no subscriber
/// of `node`'s iceoryx2 prefix: no graph runs, or it runs under another
/// [`PREFIX_ENV`].
pub fn no_subscriber(node: &IpcNode, service: &str) -> String {
    format!(
        "no subscriber on `{service}` (iceoryx2 prefix `{}`): is the graph running, \
         with the same {PREFIX_ENV}?",
        node.config().global.prefix
    )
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

/// How deep a consumer's subscriber queue is, which decides how its port
/// drains it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputQueue {
    /// The contract's queue ([`qos::SUBSCRIBER_BUFFER`] samples), drained
    /// until empty. Lockstep needs it: a producer may publish tick k + 1
    /// before this consumer has read tick k, and the held-back rule keeps that
    /// sample for tick k + 1 instead of losing it.
    Deep,
    /// [`qos::NEWEST_ONLY_BUFFER`] sample per publisher, a newer one
    /// replacing an unread one (safe overflow). A realtime consumer only ever
    /// uses the newest sample, so one `receive()` finds it, and no further
    /// call is spent on learning that the queue is empty.
    NewestOnly,
}

impl InputQueue {
    /// The queue a consumer on `clock` needs: [`InputQueue::NewestOnly`] in
    /// realtime, [`InputQueue::Deep`] in lockstep.
    pub fn for_clock(clock: ClockMode) -> Self {
        match clock {
            ClockMode::Realtime => InputQueue::NewestOnly,
            ClockMode::Lockstep => InputQueue::Deep,
        }
    }

    fn buffer_size(self) -> usize {
        match self {
            InputQueue::Deep => qos::SUBSCRIBER_BUFFER,
            InputQueue::NewestOnly => qos::NEWEST_ONLY_BUFFER,
        }
    }
}

/// Capacity of the held-back queue per input (at most one tick ahead per publisher).
const PENDING: usize = 8;

/// The input of one topic: a subscriber, the validation of every received
/// sample, the newest-by-(tick, seq) rule and the lockstep held-back queue.
/// [`InputPorts`] holds one per declared bus topic; it is public so that a
/// sample type outside the bus takes the same path (the IPC benchmark).
pub struct InputPort<T: Sample + ZeroCopySend> {
    sub: Sub<T>,
    producer: ProducerFilter<T>,
    queue: InputQueue,
    pending: [Option<T>; PENDING],
    /// Occupied entries of `pending`: the scan is skipped while it is 0,
    /// which it always is in realtime.
    held: usize,
    faults: u64,
    last_error: Option<String>,
}

/// Most sources a command service accepts (its producer and the operator).
const MAX_SOURCES: usize = 2;

/// Environment variable with the producers of the command services in the
/// running graph, which etna-deploy derives from the graph's wiring:
/// `service=source+source;…` with sources by process name
/// ([`SourceId::process_name`]), e.g.
/// `etna/hal/wheel_cmd=wheel_torque_interface;etna/rtc/steering_ref=`.
/// A listed service accepts only the sources listed (none: every sample is
/// dropped, nobody in the graph produces it); an unlisted one, and every
/// service when the variable is unset (a process started by hand or by a
/// test), accepts the contract's producers ([`command_producers`]).
pub const PRODUCERS_ENV: &str = "ETNA_COMMAND_PRODUCERS";

/// The sources the consumers of one service accept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sources {
    /// `false`: not a command service, every sample passes.
    command: bool,
    ids: [SourceId; MAX_SOURCES],
    len: usize,
}

impl Sources {
    /// Every sample passes (not a command service).
    pub const ANY: Sources = Sources {
        command: false,
        ids: [SourceId::Hal; MAX_SOURCES],
        len: 0,
    };

    /// The accepted sources (empty for [`Sources::ANY`] and for a command
    /// service without a producer).
    pub fn ids(&self) -> &[SourceId] {
        &self.ids[..self.len]
    }

    /// `true` if a sample whose header names `source` may pass.
    pub fn accepts(&self, source: u32) -> bool {
        !self.command || self.ids().iter().any(|s| *s as u32 == source)
    }

    fn of(ids: &[SourceId]) -> Self {
        let mut s = Sources {
            command: true,
            ..Sources::ANY
        };
        for id in ids.iter().take(MAX_SOURCES) {
            s.ids[s.len] = *id;
            s.len += 1;
        }
        s
    }

    /// The sources accepted on `service`: from `spec` (the value of
    /// [`PRODUCERS_ENV`]) if it lists the service, else the contract's.
    /// A source the contract does not accept on the service is an error.
    pub fn for_service(service: &str, spec: Option<&str>) -> Result<Self, String> {
        let contract = command_producers(service);
        if contract.is_empty() {
            return Ok(Sources::ANY);
        }
        let listed = spec.and_then(|spec| {
            spec.split(';')
                .filter_map(|e| e.split_once('='))
                .find(|(s, _)| s.trim() == service)
                .map(|(_, sources)| sources)
        });
        let Some(listed) = listed else {
            return Ok(Self::of(contract));
        };
        let mut ids = Vec::new();
        for name in listed.split('+').map(str::trim).filter(|n| !n.is_empty()) {
            match SourceId::from_process_name(name) {
                Some(id) if contract.contains(&id) => ids.push(id),
                _ => {
                    return Err(format!(
                    "{PRODUCERS_ENV}: `{name}` for `{service}` is not one of its producers ({})",
                    contract
                        .iter()
                        .map(|s| s.process_name())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
                }
            }
        }
        Ok(Self::of(&ids))
    }

    /// The sources accepted on `service` under this process' [`PRODUCERS_ENV`].
    pub fn from_env(service: &str) -> Result<Self, String> {
        Self::for_service(service, std::env::var(PRODUCERS_ENV).ok().as_deref())
    }
}

/// The value of [`PRODUCERS_ENV`] for `producers` (per command service,
/// the sources a graph's consumers accept).
pub fn producers_env_value(producers: &[(&str, Vec<SourceId>)]) -> String {
    producers
        .iter()
        .map(|(service, ids)| {
            let names: Vec<&str> = ids.iter().map(|s| s.process_name()).collect();
            format!("{service}={}", names.join("+"))
        })
        .collect::<Vec<_>>()
        .join(";")
}

/// Why a command sample was dropped as foreign (kept without allocating; the
/// text is made when the diagnostics print it).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Foreign {
    /// Its header names a source that is not a producer of the service.
    Source(u32),
    /// Its header names an accepted source, but another iceoryx2 publisher
    /// of that source is connected and was accepted first.
    Publisher(u32),
}

impl std::fmt::Display for Foreign {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = |id: u32| SourceId::from_u32(id).map_or("unknown", SourceId::process_name);
        match *self {
            Foreign::Source(id) => write!(
                f,
                "sample from source {id} ({}), which does not produce this service",
                name(id)
            ),
            Foreign::Publisher(id) => write!(
                f,
                "sample with source {id} ({}) from a second publisher while the first is connected",
                name(id)
            ),
        }
    }
}

/// One producer per command service: the sources whose samples a consumer
/// accepts ([`Sources`]) and, per source, the iceoryx2 publisher accepted. A sample of another source, or of another publisher while the
/// accepted one is connected, is dropped and counted; once the accepted
/// publisher is gone (its process stopped, or was restarted), the first
/// publisher that sends with that source is accepted in its place.
struct ProducerFilter<T: Sample + ZeroCopySend> {
    sources: Sources,
    accepted: [Option<UniquePublisherId>; MAX_SOURCES],
    factory: PubSubFactory<ipc::Service, T, ()>,
    dropped: u64,
    last: Option<Foreign>,
}

impl<T: Sample + ZeroCopySend> ProducerFilter<T> {
    fn new(sources: Sources, factory: PubSubFactory<ipc::Service, T, ()>) -> Self {
        Self {
            sources,
            accepted: [None; MAX_SOURCES],
            factory,
            dropped: 0,
            last: None,
        }
    }

    /// Publishers connected to the service (one atomic read).
    fn publishers(&self) -> usize {
        self.factory.dynamic_config().number_of_publishers()
    }

    /// `true` if `publisher` is still connected to the service.
    fn connected(&self, publisher: UniquePublisherId) -> bool {
        let mut found = false;
        self.factory.dynamic_config().list_publishers(|p| {
            found = p.publisher_id == publisher;
            if found {
                CallbackProgression::Stop
            } else {
                CallbackProgression::Continue
            }
        });
        found
    }

    /// `true` if a sample with header source `source` from `publisher` is
    /// the producer's; otherwise counts it.
    fn admits(&mut self, source: u32, publisher: UniquePublisherId) -> bool {
        if !self.sources.command {
            return true;
        }
        let Some(i) = self.sources.ids().iter().position(|s| *s as u32 == source) else {
            return self.drop_foreign(Foreign::Source(source));
        };
        match self.accepted[i] {
            Some(p) if p == publisher => true,
            Some(p) if self.connected(p) => self.drop_foreign(Foreign::Publisher(source)),
            _ => {
                self.accepted[i] = Some(publisher);
                true
            }
        }
    }

    fn drop_foreign(&mut self, why: Foreign) -> bool {
        self.dropped += 1;
        self.last = Some(why);
        false
    }
}

impl<T: Sample + ZeroCopySend> InputPort<T> {
    /// Subscribes to `service` with a queue of kind `queue`.
    /// On a command service ([`command_producers`]) only the producer's
    /// samples pass (see [`InputPort::foreign`], [`PRODUCERS_ENV`]).
    pub fn new(node: &IpcNode, service: &str, queue: InputQueue) -> Result<Self, String> {
        let sources = Sources::from_env(service)?;
        let factory = open_pubsub::<T>(node, service)?;
        let sub = factory
            .subscriber_builder()
            .buffer_size(queue.buffer_size())
            .create()
            .map_err(|e| format!("cannot create subscriber on `{service}`: {e:?}"))?;
        Ok(Self {
            sub,
            producer: ProducerFilter::new(sources, factory),
            queue,
            pending: [None; PENDING],
            held: 0,
            faults: 0,
            last_error: None,
        })
    }

    /// Samples refused (invalid, or queue errors) so far.
    pub fn faults(&self) -> u64 {
        self.faults
    }

    /// Command samples dropped so far because they were not the producer's:
    /// another source in the header, or a second publisher of the producer's
    /// source while the first is connected. They are not validated and not
    /// counted in [`InputPort::faults`].
    pub fn foreign(&self) -> u64 {
        self.producer.dropped
    }

    /// Why the most recent foreign sample was dropped, if any since the last call.
    pub fn take_last_foreign(&mut self) -> Option<Foreign> {
        self.producer.last.take()
    }

    /// The most recent refusal reason, if any (for logs).
    pub fn take_last_error(&mut self) -> Option<String> {
        self.last_error.take()
    }

    fn refuse(&mut self, reason: String) {
        self.faults += 1;
        self.last_error = Some(reason);
    }

    /// Moves every visible sample (held back first, then the queue) into
    /// `slot`, keeping the newest by (tick, sequence) so that the result does
    /// not depend on whether a sample waited in the held-back queue.
    /// A [`InputQueue::NewestOnly`] queue holds at most the newest sample of
    /// each publisher, so with one publisher one `receive()` drains it; with
    /// more, every publisher's is read. Returns `true` if `slot` changed.
    pub fn drain(&mut self, producer: Producer, vis: Visibility, slot: &mut Option<T>) -> bool {
        let mut changed = false;
        if self.held > 0 {
            for p in self.pending.iter_mut() {
                if let Some(s) = p {
                    if vis.admits(producer, s.header().tick) {
                        if newer(s, slot) {
                            store(slot, s);
                            changed = true;
                        }
                        *p = None;
                        self.held -= 1;
                    }
                }
            }
        }
        match (self.queue, vis) {
            (InputQueue::Deep, _) => {
                while self.receive_one(producer, vis, slot, &mut changed) != Received::Nothing {}
            }
            (InputQueue::NewestOnly, Visibility::Newest) => {
                if self.producer.publishers() > 1 {
                    // Each publisher has its own newest sample (a foreign
                    // one, or a replacement starting): all are read, so
                    // that a foreign sample neither takes the place of the
                    // producer's nor waits unread and uncounted.
                    while self.receive_one(producer, vis, slot, &mut changed) != Received::Nothing {
                    }
                } else {
                    while self.receive_one(producer, vis, slot, &mut changed) == Received::Foreign {
                    }
                }
            }
            (InputQueue::NewestOnly, Visibility::Lockstep(_)) => {
                // A sample overwritten before it was read makes a lockstep
                // run depend on timing; say so on every drain.
                self.refuse("a depth-1 (realtime) queue drained in lockstep".into());
                while self.receive_one(producer, vis, slot, &mut changed) != Received::Nothing {}
            }
        }
        changed
    }

    /// Receives one sample, if any, and files it (slot, held back, dropped
    /// as foreign or refused).
    fn receive_one(
        &mut self,
        producer: Producer,
        vis: Visibility,
        slot: &mut Option<T>,
        changed: &mut bool,
    ) -> Received {
        let received = match self.sub.receive() {
            Ok(Some(s)) => s,
            Ok(None) => return Received::Nothing,
            Err(e) => {
                self.refuse(format!("receive failed: {e:?}"));
                return Received::Nothing;
            }
        };
        // Validated where it lies: the sample is borrowed (no publisher may
        // reuse it meanwhile), and only a good one is copied, once.
        let sample: &T = received.payload();
        if !self
            .producer
            .admits(sample.header().source_id, received.header().publisher_id())
        {
            // Not the producer's: dropped before it is even validated.
            return Received::Foreign;
        }
        if let Err(e) = sample.validate() {
            // A bad sample never reaches the core; the newest good one stays.
            self.refuse(e.to_string());
            return Received::Filed;
        }
        if vis.admits(producer, sample.header().tick) {
            if newer(sample, slot) {
                store(slot, sample);
                *changed = true;
            }
        } else if let Some(free) = self.pending.iter_mut().find(|p| p.is_none()) {
            *free = Some(*sample);
            self.held += 1;
        } else {
            self.refuse("held-back queue full (a producer ran ahead)".into());
        }
        Received::Filed
    }
}

/// What one `receive()` of an input port found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Received {
    /// The queue was empty (or failed).
    Nothing,
    /// A sample, filed: into the slot, held back, or refused as invalid.
    Filed,
    /// A sample of a publisher other than the producer, dropped.
    Foreign,
}

/// Copies `sample` into `slot` in place: `*slot = Some(*sample)` builds the
/// `Option` in a temporary first, a second copy of the whole sample (4 KiB
/// for the largest) on every receive.
fn store<T: Copy>(slot: &mut Option<T>, sample: &T) {
    match slot {
        Some(current) => *current = *sample,
        None => *slot = Some(*sample),
    }
}

/// `true` if `candidate` is at least as new as `current` by (tick, sequence).
fn newer<T: Sample>(candidate: &T, current: &Option<T>) -> bool {
    match current {
        None => true,
        Some(c) => {
            let (a, b) = (candidate.header(), c.header());
            (a.tick, a.seq) >= (b.tick, b.seq)
        }
    }
}

/// The output of one topic. [`OutputPorts`] holds one per declared bus topic;
/// public for sample types outside the bus, as [`InputPort`].
pub struct OutputPort<T: Sample + ZeroCopySend> {
    publisher: Pub<T>,
    /// The test hook's rule for this service ([`crate::sample_drop`]).
    drop: Option<SampleDrop>,
    dropped: std::cell::Cell<u64>,
}

impl<T: Sample + ZeroCopySend> OutputPort<T> {
    /// A publisher on `service`; under the test hook
    /// [`DROP_ENV`](crate::sample_drop::DROP_ENV) naming `service` it drops
    /// that fraction of its samples, and says so on stderr.
    pub fn new(node: &IpcNode, service: &str) -> Result<Self, String> {
        let drop = SampleDrop::from_env(service)?;
        if let Some(d) = &drop {
            eprintln!(
                "etna: TEST HOOK {}: dropping {:.1} % of the samples published on {service} (seed {})",
                crate::sample_drop::DROP_ENV,
                d.fraction * 100.0,
                d.seed
            );
        }
        Ok(Self {
            publisher: publisher::<T>(node, service)?,
            drop,
            dropped: std::cell::Cell::new(0),
        })
    }

    /// Samples the test hook dropped so far (0 without it).
    pub fn dropped_by_test_hook(&self) -> u64 {
        self.dropped.get()
    }

    /// Publishes `sample`, copied once, straight into shared memory (or,
    /// under the test hook, drops it if its sequence number is selected);
    /// returns the number of subscribers it was delivered to (0 for a
    /// dropped one). A bus output may ignore it (the next tick's sample
    /// replaces this one); a one-shot command must not, see [`send`].
    pub fn publish(&self, sample: &T) -> Result<usize, String> {
        if let Some(d) = &self.drop {
            if d.drops(sample.header().seq) {
                self.dropped.set(self.dropped.get() + 1);
                return Ok(0);
            }
        }
        let chunk = self
            .publisher
            .loan_uninit()
            .map_err(|e| format!("send failed: {e:?}"))?;
        chunk
            .write_payload(*sample)
            .send()
            .map_err(|e| format!("send failed: {e:?}"))
    }
}

macro_rules! define_ports {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        /// Publishers for a node's outputs.
        #[derive(Default)]
        pub struct OutputPorts {
            $( $field: Option<OutputPort<$ty>>, )*
        }

        impl OutputPorts {
            /// Creates a publisher for every topic in `topics`.
            pub fn new(node: &IpcNode, topics: TopicSet) -> Result<Self, String> {
                let mut ports = Self::default();
                $(
                    if topics.contains(Topic::$field) {
                        ports.$field = Some(OutputPort::new(node, $service)?);
                    }
                )*
                Ok(ports)
            }

            /// Samples the test hook dropped so far, over every output
            /// ([`OutputPort::dropped_by_test_hook`]).
            pub fn dropped_by_test_hook(&self) -> u64 {
                0 $( + self.$field.as_ref().map(|p| p.dropped_by_test_hook()).unwrap_or(0) )*
            }

            /// Publishes every output present in `out` (outputs without a port are an error).
            ///
            /// The platform state goes last: a consumer that has seen the state
            /// of tick k then also finds every other HAL sample of tick k in its
            /// queues (they were delivered before), whenever it happens to drain.
            pub fn publish(&self, out: &Outbox) -> Result<(), String> {
                $(
                    if Topic::$field != Topic::platform_state {
                        if let Some(s) = &out.$field {
                            match &self.$field {
                                // Nobody subscribed: the next tick's sample replaces it.
                                Some(p) => { p.publish(s).map_err(|e| format!("{}: {e}", $service))?; }
                                None => return Err(format!("output on undeclared topic {}", $service)),
                            }
                        }
                    }
                )*
                if let Some(s) = &out.platform_state {
                    match &self.platform_state {
                        Some(p) => { p.publish(s).map_err(|e| format!("etna/hal/platform_state: {e}"))?; }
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
            /// Creates a subscriber with the contract's deep queue for every
            /// topic in `topics` ([`InputQueue::Deep`], as lockstep needs).
            pub fn new(node: &IpcNode, topics: TopicSet) -> Result<Self, String> {
                Self::with_queue(node, topics, InputQueue::Deep)
            }

            /// Creates a subscriber with a queue of kind `queue` for every
            /// topic in `topics`; a node host passes
            /// [`InputQueue::for_clock`] of its clock.
            pub fn with_queue(node: &IpcNode, topics: TopicSet, queue: InputQueue) -> Result<Self, String> {
                let mut ports = Self::default();
                $(
                    if topics.contains(Topic::$field) {
                        ports.$field = Some(InputPort::new(node, $service, queue)?);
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
                0 $( + self.$field.as_ref().map(|p| p.faults()).unwrap_or(0) )*
            }

            /// Command samples dropped as foreign so far ([`InputPort::foreign`]).
            pub fn foreign(&self) -> u64 {
                0 $( + self.$field.as_ref().map(|p| p.foreign()).unwrap_or(0) )*
            }

            /// Why the most recent foreign sample was dropped, by topic (for logs).
            pub fn take_last_foreign(&mut self) -> Option<(Topic, Foreign)> {
                let mut last = None;
                $(
                    if let Some(p) = self.$field.as_mut() {
                        if let Some(f) = p.take_last_foreign() {
                            last = Some((Topic::$field, f));
                        }
                    }
                )*
                last
            }

            /// The most recent refusal reason, if any (for logs).
            pub fn take_last_error(&mut self) -> Option<(Topic, String)> {
                $(
                    if let Some(p) = self.$field.as_mut() {
                        if let Some(e) = p.take_last_error() {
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

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::{flags, PlatformState, VelocityCmd, WheelCmd};

    /// A test's node and, dropped after it, the guard of its prefix's files.
    struct TestNode {
        node: IpcNode,
        _files: crate::ipc_files::PrefixFiles,
    }

    impl std::ops::Deref for TestNode {
        type Target = IpcNode;
        fn deref(&self) -> &IpcNode {
            &self.node
        }
    }

    /// An iceoryx2 node on a prefix of its own: the test's services vanish
    /// with it, and so does the prefix's management segment iceoryx2 keeps
    /// (also when an assertion unwinds: it had been left in /dev/shm by
    /// every run); it meets nobody else's.
    fn test_node(test: &str) -> TestNode {
        let mut config = ipc_config().unwrap();
        let prefix = format!("etna_ipc_test_{}_{test}_", std::process::id());
        set_semantic(&mut config.global.prefix, &prefix).unwrap();
        let files = crate::ipc_files::PrefixFiles::new(prefix);
        TestNode {
            node: NodeBuilder::new()
                .config(&config)
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .unwrap(),
            _files: files,
        }
    }

    fn state(tick: u64, seq: u64, wheel_speed: f64) -> PlatformState {
        let mut s = PlatformState::zeroed();
        s.header.tick = tick;
        s.header.seq = seq;
        s.wheel_speed[0] = wheel_speed;
        s
    }

    /// A publisher writing raw iceoryx2, as a faulty or rogue process would.
    fn raw_publisher<T: Sample + ZeroCopySend>(node: &IpcNode, service: &str) -> Pub<T> {
        publisher::<T>(node, service).unwrap()
    }

    #[test]
    fn a_depth_one_queue_yields_the_newest_sample_in_one_drain() {
        let node = test_node("newest");
        let service = "etna/test/newest";
        let mut input =
            InputPort::<PlatformState>::new(&node, service, InputQueue::NewestOnly).unwrap();
        let raw = raw_publisher::<PlatformState>(&node, service);
        for tick in 1..=3 {
            send(&raw, state(tick, tick, tick as f64)).unwrap();
        }
        let mut slot = None;
        assert!(input.drain(Producer::Hal, Visibility::Newest, &mut slot));
        assert_eq!(slot.map(|s| s.header.tick), Some(3));
        assert!(!input.drain(Producer::Hal, Visibility::Newest, &mut slot));
        assert_eq!(input.faults(), 0);
    }

    #[test]
    fn a_sample_with_nan_is_refused_and_the_last_good_one_stays() {
        let node = test_node("nan");
        let service = "etna/test/nan";
        for queue in [InputQueue::Deep, InputQueue::NewestOnly] {
            let mut input = InputPort::<PlatformState>::new(&node, service, queue).unwrap();
            let raw = raw_publisher::<PlatformState>(&node, service);
            send(&raw, state(1, 1, 0.5)).unwrap();
            let mut slot = None;
            assert!(input.drain(Producer::Hal, Visibility::Newest, &mut slot));
            send(&raw, state(2, 2, f64::NAN)).unwrap();
            assert!(
                !input.drain(Producer::Hal, Visibility::Newest, &mut slot),
                "{queue:?}"
            );
            assert_eq!(slot.map(|s| s.header.tick), Some(1), "{queue:?}");
            assert_eq!(input.faults(), 1, "{queue:?}");
            let reason = input.take_last_error().unwrap();
            assert!(
                reason.contains("wheel_speed") && reason.contains("NaN"),
                "{reason}"
            );
        }
    }

    #[test]
    fn a_deep_queue_holds_a_sample_of_the_future_back_until_its_tick() {
        let node = test_node("held");
        let service = "etna/test/held";
        let mut input = InputPort::<VelocityCmd>::new(&node, service, InputQueue::Deep).unwrap();
        let raw = raw_publisher::<VelocityCmd>(&node, service);
        for tick in [4, 5] {
            let mut cmd = VelocityCmd::zeroed();
            cmd.header.tick = tick;
            cmd.header.seq = tick;
            send(&raw, cmd).unwrap();
        }
        let mut slot = None;
        // At tick 5 a node's sample of tick 5 is not visible yet.
        assert!(input.drain(Producer::Node, Visibility::Lockstep(5), &mut slot));
        assert_eq!(slot.map(|s| s.header.tick), Some(4));
        assert!(input.drain(Producer::Node, Visibility::Lockstep(6), &mut slot));
        assert_eq!(slot.map(|s| s.header.tick), Some(5));
        assert_eq!(input.faults(), 0);
    }

    #[test]
    fn a_depth_one_queue_drained_in_lockstep_is_reported() {
        let node = test_node("misuse");
        let mut input =
            InputPort::<VelocityCmd>::new(&node, "etna/test/misuse", InputQueue::NewestOnly)
                .unwrap();
        let mut slot = None;
        input.drain(Producer::Node, Visibility::Lockstep(1), &mut slot);
        assert_eq!(input.faults(), 1);
        assert!(input.take_last_error().unwrap().contains("lockstep"));
    }
    fn wheel_cmd(tick: u64, source: SourceId, speed: f64) -> WheelCmd {
        let mut c = WheelCmd::zeroed();
        c.header.tick = tick;
        c.header.seq = tick;
        c.header.flags = flags::VALID;
        c.header.source_id = source as u32;
        c.speed = [speed; etna_contracts::N_WHEELS];
        c
    }

    #[test]
    fn a_command_with_another_source_is_dropped_and_counted_unvalidated() {
        let node = test_node("source");
        let service = "etna/hal/wheel_cmd";
        let mut input = InputPort::<WheelCmd>::new(&node, service, InputQueue::Deep).unwrap();
        let producer = raw_publisher::<WheelCmd>(&node, service);
        let mut slot = None;
        send(&producer, wheel_cmd(1, SourceId::WheelTorqueInterface, 0.5)).unwrap();
        assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
        // The same publisher, other sources: the planner, and a NaN from the
        // ekf (dropped as foreign before validation, so not a fault).
        send(&producer, wheel_cmd(2, SourceId::Planner, 0.7)).unwrap();
        send(&producer, wheel_cmd(3, SourceId::Ekf, f64::NAN)).unwrap();
        assert!(!input.drain(Producer::Node, Visibility::Newest, &mut slot));
        assert_eq!(slot.map(|c| c.speed[0]), Some(0.5));
        assert_eq!((input.foreign(), input.faults()), (2, 0));
        let why = input.take_last_foreign().unwrap();
        assert_eq!(why, Foreign::Source(SourceId::Ekf as u32));
        assert!(why.to_string().contains("ekf"), "{why}");
    }

    #[test]
    fn a_second_publisher_with_the_producers_source_is_accepted_only_once_the_first_is_gone() {
        let node = test_node("replace");
        let service = "etna/hal/steering_cmd";
        let mut input =
            InputPort::<etna_contracts::SteeringCmd>::new(&node, service, InputQueue::Deep)
                .unwrap();
        let cmd = |tick: u64, angle: f64| {
            let mut c = etna_contracts::SteeringCmd::zeroed();
            c.header.tick = tick;
            c.header.seq = tick;
            c.header.flags = flags::VALID;
            c.header.source_id = SourceId::SteeringPositionLoop as u32;
            c.angle = [angle; etna_contracts::N_WHEELS];
            c
        };
        let first = raw_publisher::<etna_contracts::SteeringCmd>(&node, service);
        let second = raw_publisher::<etna_contracts::SteeringCmd>(&node, service);
        let mut slot = None;
        send(&first, cmd(1, 0.1)).unwrap();
        assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
        // A forger with the producer's source, even with a newer tick.
        send(&second, cmd(5, 0.3)).unwrap();
        assert!(!input.drain(Producer::Node, Visibility::Newest, &mut slot));
        assert_eq!(slot.map(|c| c.angle[0]), Some(0.1));
        assert_eq!(
            input.take_last_foreign(),
            Some(Foreign::Publisher(SourceId::SteeringPositionLoop as u32))
        );
        send(&first, cmd(2, 0.2)).unwrap();
        assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
        assert_eq!(slot.map(|c| c.angle[0]), Some(0.2));
        // The producer goes (its process stopped): the replacement is accepted.
        drop(first);
        send(&second, cmd(6, 0.4)).unwrap();
        assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
        assert_eq!(slot.map(|c| c.angle[0]), Some(0.4));
        assert_eq!((input.foreign(), input.faults()), (1, 0));
    }

    #[test]
    fn the_operator_and_the_producer_each_have_their_publisher_on_a_mode_service() {
        let node = test_node("mode");
        let service = "etna/obc/arm_mode";
        let mut input =
            InputPort::<etna_contracts::ArmModeCmd>::new(&node, service, InputQueue::Deep).unwrap();
        let cmd = |seq: u64, source: SourceId| {
            let mut c = etna_contracts::ArmModeCmd::zeroed();
            c.header.seq = seq;
            c.request_id = seq as u32;
            c.header.flags = flags::VALID;
            c.header.source_id = source as u32;
            c
        };
        let planner = raw_publisher::<etna_contracts::ArmModeCmd>(&node, service);
        let operator = raw_publisher::<etna_contracts::ArmModeCmd>(&node, service);
        let mut slot = None;
        send(&planner, cmd(1, SourceId::Planner)).unwrap();
        send(&operator, cmd(2, SourceId::Deploy)).unwrap();
        assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
        assert_eq!(slot.map(|c| c.header.seq), Some(2));
        // The operator's publisher claiming to be the planner is not.
        send(&operator, cmd(3, SourceId::Planner)).unwrap();
        assert!(!input.drain(Producer::Node, Visibility::Newest, &mut slot));
        assert_eq!(input.foreign(), 1);
    }

    #[test]
    fn a_non_command_service_takes_every_publisher() {
        let node = test_node("open");
        let service = "etna/obc/pose";
        let mut input =
            InputPort::<etna_contracts::Pose>::new(&node, service, InputQueue::Deep).unwrap();
        let a = raw_publisher::<etna_contracts::Pose>(&node, service);
        let b = raw_publisher::<etna_contracts::Pose>(&node, service);
        let mut slot = None;
        for (tick, p) in [(1, &a), (2, &b)] {
            let mut pose = etna_contracts::Pose::zeroed();
            pose.header.tick = tick;
            pose.header.source_id = SourceId::Planner as u32;
            send(p, pose).unwrap();
            assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
        }
        assert_eq!(input.foreign(), 0);
    }
    #[test]
    fn a_realtime_drain_finds_the_producers_sample_and_counts_every_foreign_one() {
        let node = test_node("starve");
        let service = "etna/hal/wheel_cmd";
        let mut input = InputPort::<WheelCmd>::new(&node, service, InputQueue::NewestOnly).unwrap();
        // Connected first, so that its samples are the first a receive finds.
        let rogue = raw_publisher::<WheelCmd>(&node, service);
        let producer = raw_publisher::<WheelCmd>(&node, service);
        let mut slot = None;
        send(&producer, wheel_cmd(1, SourceId::WheelTorqueInterface, 0.1)).unwrap();
        assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
        // Every cycle both publish; each drain must still find the producer's.
        for tick in 2..6 {
            send(&rogue, wheel_cmd(tick, SourceId::WheelTorqueInterface, 9.0)).unwrap();
            send(
                &producer,
                wheel_cmd(tick, SourceId::WheelTorqueInterface, 0.1 * tick as f64),
            )
            .unwrap();
            assert!(input.drain(Producer::Node, Visibility::Newest, &mut slot));
            assert_eq!(slot.map(|c| c.header.tick), Some(tick));
            assert_eq!(slot.map(|c| c.speed[0]), Some(0.1 * tick as f64));
        }
        assert_eq!(input.foreign(), 4);
    }

    #[test]
    fn a_send_reports_how_many_subscribers_it_reached() {
        let test = "recipients";
        let prefix = format!("etna_ipc_test_{}_{test}_", std::process::id());
        {
            let node = test_node(test);
            let service = etna_contracts::services::HAL_RESET;
            let raw = raw_publisher::<etna_contracts::HalResetCmd>(&node, service);
            let port = OutputPort::<etna_contracts::HalResetCmd>::new(&node, service).unwrap();
            let cmd = etna_contracts::HalResetCmd::zeroed();
            // Nobody listens: the sample is gone, and both helpers say so.
            assert_eq!(send(&raw, cmd), Ok(0));
            assert_eq!(port.publish(&cmd), Ok(0));
            let sub = subscriber::<etna_contracts::HalResetCmd>(&node, service).unwrap();
            assert_eq!(send(&raw, cmd), Ok(1));
            assert_eq!(port.publish(&cmd), Ok(1));
            let mut received = 0;
            while let Ok(Some(_)) = sub.receive() {
                received += 1;
            }
            assert_eq!(received, 2);
            let second = subscriber::<etna_contracts::HalResetCmd>(&node, service).unwrap();
            assert_eq!(port.publish(&cmd), Ok(2));
            drop(second);
            let message = no_subscriber(&node, service);
            assert!(
                message.contains("`etna/hal/reset`") && message.contains(&prefix),
                "{message}"
            );
        }
        crate::ipc_files::remove_prefixed(&prefix);
        let mut left = Vec::new();
        for dir in ["/dev/shm", "/tmp/iceoryx2/services", "/tmp/iceoryx2/nodes"] {
            if let Ok(entries) = std::fs::read_dir(dir) {
                left.extend(
                    entries
                        .flatten()
                        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                        .map(|e| e.path()),
                );
            }
        }
        assert!(left.is_empty(), "iceoryx2 files left: {left:?}");
    }
}
