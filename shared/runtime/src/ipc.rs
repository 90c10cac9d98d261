//! The iceoryx2 side: services opened with the contract's QoS, typed ports
//! for every bus topic, validation of every received sample, and the
//! lockstep visibility rule.

use crate::bus::{Bus, Outbox, Producer, SampleVisitor, Topic, TopicSet};
use crate::clock::ClockMode;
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
    queue: InputQueue,
    pending: [Option<T>; PENDING],
    /// Occupied entries of `pending`: the scan is skipped while it is 0,
    /// which it always is in realtime.
    held: usize,
    faults: u64,
    last_error: Option<String>,
}

impl<T: Sample + ZeroCopySend> InputPort<T> {
    /// Subscribes to `service` with a queue of kind `queue`.
    pub fn new(node: &IpcNode, service: &str, queue: InputQueue) -> Result<Self, String> {
        let sub = open_pubsub::<T>(node, service)?
            .subscriber_builder()
            .buffer_size(queue.buffer_size())
            .create()
            .map_err(|e| format!("cannot create subscriber on `{service}`: {e:?}"))?;
        Ok(Self {
            sub,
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
    /// A [`InputQueue::NewestOnly`] queue holds at most the newest sample, so
    /// one `receive()` drains it. Returns `true` if `slot` changed.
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
            (InputQueue::Deep, _) => while self.receive_one(producer, vis, slot, &mut changed) {},
            (InputQueue::NewestOnly, Visibility::Newest) => {
                self.receive_one(producer, vis, slot, &mut changed);
            }
            (InputQueue::NewestOnly, Visibility::Lockstep(_)) => {
                // A sample overwritten before it was read makes a lockstep
                // run depend on timing; say so on every drain.
                self.refuse("a depth-1 (realtime) queue drained in lockstep".into());
                while self.receive_one(producer, vis, slot, &mut changed) {}
            }
        }
        changed
    }

    /// Receives one sample, if any, and files it (slot, held back or
    /// refused). Returns `false` once the queue is empty or failed.
    fn receive_one(
        &mut self,
        producer: Producer,
        vis: Visibility,
        slot: &mut Option<T>,
        changed: &mut bool,
    ) -> bool {
        let received = match self.sub.receive() {
            Ok(Some(s)) => s,
            Ok(None) => return false,
            Err(e) => {
                self.refuse(format!("receive failed: {e:?}"));
                return false;
            }
        };
        // Validated where it lies: the sample is borrowed (no publisher may
        // reuse it meanwhile), and only a good one is copied, once.
        let sample: &T = received.payload();
        if let Err(e) = sample.validate() {
            // A bad sample never reaches the core; the newest good one stays.
            self.refuse(e.to_string());
            return true;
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
        true
    }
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
}

impl<T: Sample + ZeroCopySend> OutputPort<T> {
    /// A publisher on `service`.
    pub fn new(node: &IpcNode, service: &str) -> Result<Self, String> {
        Ok(Self {
            publisher: publisher::<T>(node, service)?,
        })
    }

    /// Publishes `sample`, copied once, straight into shared memory.
    pub fn publish(&self, sample: &T) -> Result<(), String> {
        let chunk = self
            .publisher
            .loan_uninit()
            .map_err(|e| format!("send failed: {e:?}"))?;
        chunk
            .write_payload(*sample)
            .send()
            .map(|_| ())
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
                                Some(p) => p.publish(s).map_err(|e| format!("{}: {e}", $service))?,
                                None => return Err(format!("output on undeclared topic {}", $service)),
                            }
                        }
                    }
                )*
                if let Some(s) = &out.platform_state {
                    match &self.platform_state {
                        Some(p) => p.publish(s).map_err(|e| format!("etna/hal/platform_state: {e}"))?,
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
    use etna_contracts::{PlatformState, VelocityCmd};

    /// An iceoryx2 node on a prefix of its own: the test's services vanish
    /// with it (also when an assertion unwinds) and meet nobody else's.
    fn test_node(test: &str) -> IpcNode {
        let mut config = ipc_config().unwrap();
        let prefix = format!("etna_ipc_test_{}_{test}_", std::process::id());
        set_semantic(&mut config.global.prefix, &prefix).unwrap();
        NodeBuilder::new()
            .config(&config)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .unwrap()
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
}
