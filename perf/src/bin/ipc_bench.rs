//! IPC latency: round trips between two processes (ping pinned to one CPU,
//! pong to the other), all transports interleaved in blocks in one run so
//! that machine noise hits each of them alike:
//!
//! - (a) raw iceoryx2 publish-subscribe, iceoryx2's default QoS, busy polling;
//!   both ends copy the sample out of shared memory (the pong to echo it);
//! - (a′) the same raw ports on services with etna's contract QoS: (a′)/(a)
//!   is the cost of that QoS, (b)/(a′) the cost of etna's port logic;
//! - (b) etna's ports as a realtime RTC node host uses them
//!   (`etna_runtime::ipc`: contract QoS, `InputQueue::for_clock(Realtime)`
//!   queues, `Outbox::stamp` headers, `InputPorts::drain` validation and
//!   newest-sample rule), busy polling;
//! - (c) (b) woken by an iceoryx2 event (`Listener::timed_wait`), as the RTC
//!   services wait for the HAL tick;
//! - (d) a Unix domain stream socket, blocking reads;
//! - (e) UDP on loopback, blocking reads.
//!
//! Two payloads: the real `PlatformState` sample (256 B) and a 4 KiB sample.
//! The 4 KiB sample is not a bus topic, so (b)/(c) carry it through the
//! single-topic ports the bus ports are made of (`ipc::InputPort` and
//! `ipc::OutputPort`, the same queue, validation and newest-sample rule, and
//! `Stamp::apply`, what `Outbox::stamp` does per topic). Sockets carry the
//! same number of bytes without serialisation (their best case).
//!
//! ```text
//! ipc_bench [--json] [--smoke] [--quick] [--round-trips N] [--block K]
//! ```
//! Every wait is bounded (`--timeout-s` per round trip); the child process is
//! killed and the run's iceoryx2 files and socket removed on every exit path.

use clap::Parser;
use etna_contracts::{sample, PlatformState, Sample, SourceId};
use etna_perf::bench_line::finish;
use etna_perf::iox_files;
use etna_perf::latency::{log_bars_us, new_histogram, ratio, LatencySummary};
use etna_perf::percentile_plot::nines;
use etna_runtime::bus::{Bus, Outbox, Producer, Sequences, Stamp, Topic, TopicSet};
use etna_runtime::ipc::{
    self, InputPort, InputPorts, InputQueue, IpcListener, IpcNode, IpcNotifier, OutputPort,
    OutputPorts, Pub, Sub, Visibility,
};
use etna_runtime::monotonic_ns;
use etna_runtime::realtime_setup::{self, RtRequest};
use etna_runtime::ClockMode;
use hdrhistogram::Histogram;
use iceoryx2::prelude::*;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::UdpSocket;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

sample! {
    /// A 4 KiB sample (header + 507 doubles) for the large-payload runs.
    pub struct Blob4k = "etna.perf.Blob4k", size 4096 {
        /// Arbitrary content, validated like every sample (all finite).
        data: [f64; 507] => "",
    }
}
impl etna_contracts::sample::RangeCheck for Blob4k {}

#[derive(Parser, Debug)]
#[command(
    about = "IPC round-trip latency: raw iceoryx2, etna ports (poll, event), UDS, UDP",
    after_help = "Round trips per configuration: 100 000 (full), 20 000 (--quick), 300 (--smoke)."
)]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    /// Round trips per configuration (overrides --quick/--smoke).
    #[arg(long)]
    round_trips: Option<u64>,
    /// Round trips per configuration in one block of the interleaving.
    #[arg(long, default_value_t = 1000)]
    block: u64,
    /// CPU of the ping (measuring) process.
    #[arg(long, default_value_t = 0)]
    ping_cpu: usize,
    /// CPU of the pong (echo) process.
    #[arg(long, default_value_t = 1)]
    pong_cpu: usize,
    /// Longest wait for one round trip before the run is abandoned, s.
    #[arg(long, default_value_t = 2.0)]
    timeout_s: f64,
    /// Internal: run as the echo process.
    #[arg(long, hide = true)]
    echo: bool,
    /// Internal: Unix socket path.
    #[arg(long, hide = true)]
    uds: Option<PathBuf>,
    /// Internal: UDP port of the ping process.
    #[arg(long, hide = true)]
    udp_port: Option<u16>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Transport {
    RawIox,
    RawIoxEtnaQos,
    EtnaPoll,
    EtnaEvent,
    Uds,
    Udp,
}

impl Transport {
    const ALL: [Transport; 6] = [
        Transport::RawIox,
        Transport::RawIoxEtnaQos,
        Transport::EtnaPoll,
        Transport::EtnaEvent,
        Transport::Uds,
        Transport::Udp,
    ];
    fn key(self) -> &'static str {
        match self {
            Transport::RawIox => "a",
            Transport::RawIoxEtnaQos => "a_qos",
            Transport::EtnaPoll => "b",
            Transport::EtnaEvent => "c",
            Transport::Uds => "d",
            Transport::Udp => "e",
        }
    }
    fn label(self) -> &'static str {
        match self {
            Transport::RawIox => "(a) raw iceoryx2, busy poll",
            Transport::RawIoxEtnaQos => "(a′) raw iceoryx2 with etna's QoS, busy poll",
            Transport::EtnaPoll => "(b) etna ports, busy poll",
            Transport::EtnaEvent => "(c) etna ports + event wake-up",
            Transport::Uds => "(d) Unix domain socket",
            Transport::Udp => "(e) UDP loopback",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Payload {
    State,
    Blob,
}

impl Payload {
    const ALL: [Payload; 2] = [Payload::State, Payload::Blob];
    fn key(self) -> &'static str {
        match self {
            Payload::State => "platform_state",
            Payload::Blob => "4KiB",
        }
    }
    fn bytes(self) -> usize {
        match self {
            Payload::State => std::mem::size_of::<PlatformState>(),
            Payload::Blob => std::mem::size_of::<Blob4k>(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Ping,
    Pong,
}

type Result<T> = std::result::Result<T, String>;

fn timed_out(what: &str, i: u64) -> String {
    format!("{what}: no answer to round trip {i} within the timeout (peer gone?)")
}

/// Spins until `poll` returns true; checks the deadline every 256 polls.
fn spin(deadline: u64, what: &str, i: u64, mut poll: impl FnMut() -> Result<bool>) -> Result<()> {
    let mut n: u32 = 0;
    loop {
        if poll()? {
            return Ok(());
        }
        n = n.wrapping_add(1);
        if n.is_multiple_of(256) && monotonic_ns() > deadline {
            return Err(timed_out(what, i));
        }
        std::hint::spin_loop();
    }
}

/// One end of a shared-memory round trip: the ping sends `sample` and waits
/// for its echo, the pong echoes what it receives.
trait RoundTrip {
    type Payload;
    fn ping(&mut self, sample: &mut Self::Payload, i: u64, deadline: u64) -> Result<()>;
    fn pong(&mut self, i: u64, deadline: u64) -> Result<()>;
}

/// This process' half of round trip `i` on `ports`.
fn turn<P: RoundTrip>(
    ports: &mut P,
    sample: &mut P::Payload,
    role: Role,
    i: u64,
    deadline: u64,
) -> Result<()> {
    match role {
        Role::Ping => ports.ping(sample, i, deadline),
        Role::Pong => ports.pong(i, deadline),
    }
}

/// (a): plain iceoryx2 ports with iceoryx2's default QoS; (a′): the same
/// ports on services with the contract's QoS (`ipc::open_pubsub`: 512-deep
/// subscriber queues so that the recorder absorbs bursts, 16 subscribers),
/// which separates the cost of that QoS from the cost of etna's port logic.
struct RawPorts<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    tx: Pub<T>,
    rx: Sub<T>,
}

impl<T: Sample + ZeroCopySend> RawPorts<T> {
    fn new(node: &IpcNode, base: &str, role: Role, contract_qos: bool) -> Result<Self> {
        let open = |dir: &str| {
            if contract_qos {
                return ipc::open_pubsub::<T>(node, &format!("{base}/{dir}"));
            }
            let name: ServiceName = format!("{base}/{dir}")
                .as_str()
                .try_into()
                .map_err(|e| format!("service name: {e:?}"))?;
            node.service_builder(&name)
                .publish_subscribe::<T>()
                .open_or_create()
                .map_err(|e| format!("raw service {base}/{dir}: {e:?}"))
        };
        let (ping, pong) = (open("ping")?, open("pong")?);
        let (tx_f, rx_f) = match role {
            Role::Ping => (&ping, &pong),
            Role::Pong => (&pong, &ping),
        };
        Ok(Self {
            tx: tx_f
                .publisher_builder()
                .create()
                .map_err(|e| format!("{e:?}"))?,
            rx: rx_f
                .subscriber_builder()
                .create()
                .map_err(|e| format!("{e:?}"))?,
        })
    }
}

impl<T: Sample + ZeroCopySend> RoundTrip for RawPorts<T> {
    type Payload = T;

    fn ping(&mut self, sample: &mut T, i: u64, deadline: u64) -> Result<()> {
        sample.header_mut().tick = i;
        self.tx
            .send_copy(*sample)
            .map_err(|e| format!("raw send: {e:?}"))?;
        let rx = &self.rx;
        spin(deadline, "raw iceoryx2", i, || match rx.receive() {
            // The answer is copied out of shared memory, as the pong copies
            // what it echoes and as every consumer takes its sample: without
            // it (a) would time the header's cache line only, and (b)/(a)
            // the cost of reading 4 KiB across cores rather than etna's ports.
            Ok(Some(s)) => Ok(std::hint::black_box(*s.payload()).header().tick == i),
            Ok(None) => Ok(false),
            Err(e) => Err(format!("raw receive: {e:?}")),
        })
    }

    fn pong(&mut self, i: u64, deadline: u64) -> Result<()> {
        let (rx, tx) = (&self.rx, &self.tx);
        spin(deadline, "raw iceoryx2", i, || match rx.receive() {
            Ok(Some(s)) => {
                tx.send_copy(*s.payload())
                    .map_err(|e| format!("raw send: {e:?}"))?;
                Ok(true)
            }
            Ok(None) => Ok(false),
            Err(e) => Err(format!("raw receive: {e:?}")),
        })
    }
}

/// The etna event pair of (c): notify after publishing, wait before draining.
struct Wakeup {
    notifier: IpcNotifier,
    listener: IpcListener,
}

impl Wakeup {
    fn new(node: &IpcNode, base: &str, role: Role) -> Result<Self> {
        let (tx, rx) = match role {
            Role::Ping => ("ping", "pong"),
            Role::Pong => ("pong", "ping"),
        };
        Ok(Self {
            notifier: ipc::notifier(node, &format!("{base}/{tx}"))?,
            listener: ipc::listener(node, &format!("{base}/{rx}"))?,
        })
    }

    fn notify(&self) -> Result<()> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| format!("notify: {e:?}"))
    }

    /// Waits for an event until `deadline` (the services' `wait_event`).
    fn wait(&self, deadline: u64) {
        let left = deadline.saturating_sub(monotonic_ns()).max(1_000);
        let _ = self.listener.timed_wait(|_| {}, Duration::from_nanos(left));
    }
}

/// (b)/(c) with the platform state: the real `OutputPorts`/`InputPorts`.
/// The contract names one service per topic, so the two directions live
/// under two iceoryx2 prefixes (two nodes per process).
struct EtnaStatePorts {
    _nodes: [IpcNode; 2],
    outputs: OutputPorts,
    inputs: InputPorts,
    bus: Bus,
    out: Outbox,
    sequences: Sequences,
    wakeup: Option<Wakeup>,
}

fn set_file_name<const N: usize, T: SemanticString<N>>(field: &mut T, value: &str) -> Result<()> {
    *field = T::new(value.as_bytes()).map_err(|e| format!("iceoryx2 prefix `{value}`: {e:?}"))?;
    Ok(())
}

fn node_with_prefix(name: &str, prefix: &str) -> Result<IpcNode> {
    let mut config = ipc::ipc_config()?;
    set_file_name(&mut config.global.prefix, prefix)?;
    let name: NodeName = name.try_into().map_err(|e| format!("node name: {e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::IpcService>()
        .map_err(|e| format!("iceoryx2 node: {e:?}"))
}

impl EtnaStatePorts {
    fn new(prefix: &str, tag: &str, role: Role, wakeup: Option<Wakeup>) -> Result<Self> {
        let ping = node_with_prefix("perf_ipc", &format!("{prefix}{tag}p_"))?;
        let pong = node_with_prefix("perf_ipc", &format!("{prefix}{tag}q_"))?;
        let state = TopicSet::of(&[Topic::platform_state]);
        let (tx, rx) = match role {
            Role::Ping => (&ping, &pong),
            Role::Pong => (&pong, &ping),
        };
        let outputs = OutputPorts::new(tx, state)?;
        // The queue of a realtime RTC node host.
        let inputs = InputPorts::with_queue(rx, state, InputQueue::for_clock(ClockMode::Realtime))?;
        Ok(Self {
            _nodes: [ping, pong],
            outputs,
            inputs,
            bus: Bus::default(),
            out: Outbox::default(),
            sequences: Sequences::default(),
            wakeup,
        })
    }

    /// Stamps and publishes what is in the outbox, as a node host does.
    fn publish(&mut self, i: u64) -> Result<()> {
        let stamp = Stamp {
            tick: i,
            stamp_ns: monotonic_ns(),
            input_stamp_ns: 0,
            source: SourceId::Hal,
            extra_flags: 0,
        };
        self.out.stamp(&stamp, &mut self.sequences);
        let r = self.outputs.publish(&self.out);
        self.out.clear();
        r?;
        if let Some(w) = &self.wakeup {
            w.notify()?;
        }
        Ok(())
    }

    /// Drains until the bus holds the state of round trip `i`.
    fn receive(&mut self, i: u64, deadline: u64) -> Result<()> {
        let what = if self.wakeup.is_some() {
            "etna event"
        } else {
            "etna poll"
        };
        let mut n: u32 = 0;
        loop {
            let updated = self.inputs.drain(&mut self.bus, Visibility::Newest);
            if updated.contains(Topic::platform_state)
                && self.bus.platform_state.map(|s| s.header.tick) == Some(i)
            {
                return Ok(());
            }
            if let Some(w) = &self.wakeup {
                if monotonic_ns() > deadline {
                    return Err(timed_out(what, i));
                }
                w.wait(deadline);
            } else {
                n = n.wrapping_add(1);
                if n.is_multiple_of(256) && monotonic_ns() > deadline {
                    return Err(timed_out(what, i));
                }
                std::hint::spin_loop();
            }
        }
    }
}

impl RoundTrip for EtnaStatePorts {
    type Payload = PlatformState;

    fn ping(&mut self, state: &mut PlatformState, i: u64, deadline: u64) -> Result<()> {
        state.wheel_speed[0] = (i % 1000) as f64 * 1e-3;
        self.out.platform_state = Some(*state);
        self.publish(i)?;
        self.receive(i, deadline)
    }

    /// The echo is a node whose output is its input.
    fn pong(&mut self, i: u64, deadline: u64) -> Result<()> {
        self.receive(i, deadline)?;
        self.out.platform_state = self.bus.platform_state;
        self.publish(i)
    }
}

/// (b)/(c) with the 4 KiB sample: the single-topic ports `InputPorts` and
/// `OutputPorts` are made of, with the realtime RTC queue, and the header
/// stamped as `Outbox::stamp` stamps each topic.
struct EtnaGenericPorts {
    tx: OutputPort<Blob4k>,
    rx: InputPort<Blob4k>,
    /// The newest received sample (a bus slot) and the output.
    slot: Option<Blob4k>,
    out: Blob4k,
    seq: u64,
    wakeup: Option<Wakeup>,
}

impl EtnaGenericPorts {
    fn new(node: &IpcNode, base: &str, role: Role, wakeup: Option<Wakeup>) -> Result<Self> {
        let (tx, rx) = match role {
            Role::Ping => ("ping", "pong"),
            Role::Pong => ("pong", "ping"),
        };
        Ok(Self {
            tx: OutputPort::new(node, &format!("{base}/{tx}"))?,
            rx: InputPort::new(
                node,
                &format!("{base}/{rx}"),
                InputQueue::for_clock(ClockMode::Realtime),
            )?,
            slot: None,
            out: Blob4k::zeroed(),
            seq: 0,
            wakeup,
        })
    }

    /// Stamps and publishes `sample` (the ping's own, or the echo's output).
    fn publish(&mut self, sample: Option<&mut Blob4k>, i: u64) -> Result<()> {
        self.seq += 1;
        let stamp = Stamp {
            tick: i,
            stamp_ns: monotonic_ns(),
            input_stamp_ns: 0,
            source: SourceId::Hal,
            extra_flags: etna_contracts::flags::VALID,
        };
        let sample = sample.unwrap_or(&mut self.out);
        stamp.apply(sample.header_mut(), self.seq);
        self.tx.publish(sample)?;
        if let Some(w) = &self.wakeup {
            w.notify()?;
        }
        Ok(())
    }

    /// Drains until the slot holds the sample of round trip `i`.
    fn receive(&mut self, i: u64, deadline: u64) -> Result<()> {
        let what = if self.wakeup.is_some() {
            "etna event 4 KiB"
        } else {
            "etna poll 4 KiB"
        };
        let mut n: u32 = 0;
        loop {
            let changed = self
                .rx
                .drain(Producer::Hal, Visibility::Newest, &mut self.slot);
            if let Some(e) = self.rx.take_last_error() {
                return Err(format!("{what}: refused sample: {e}"));
            }
            if changed && self.slot.map(|b| b.header.tick) == Some(i) {
                return Ok(());
            }
            if let Some(w) = &self.wakeup {
                if monotonic_ns() > deadline {
                    return Err(timed_out(what, i));
                }
                w.wait(deadline);
            } else {
                n = n.wrapping_add(1);
                if n.is_multiple_of(256) && monotonic_ns() > deadline {
                    return Err(timed_out(what, i));
                }
                std::hint::spin_loop();
            }
        }
    }
}

impl RoundTrip for EtnaGenericPorts {
    type Payload = Blob4k;

    fn ping(&mut self, b: &mut Blob4k, i: u64, deadline: u64) -> Result<()> {
        b.data[0] = (i % 1000) as f64;
        self.publish(Some(b), i)?;
        self.receive(i, deadline)
    }

    /// The echo is a node whose output is its input: it publishes the bus
    /// slot itself, as (a)'s pong publishes what it received, so that (b)
    /// times the ports and not a node's copy of its input into its output.
    fn pong(&mut self, i: u64, deadline: u64) -> Result<()> {
        self.receive(i, deadline)?;
        let mut slot = self.slot.take();
        let r = self.publish(slot.as_mut(), i);
        self.slot = slot;
        r
    }
}

/// (d) and (e): blocking socket round trips of the payload's size.
struct Sockets {
    uds: Option<UnixStream>,
    udp: UdpSocket,
    buf: Vec<u8>,
}

impl Sockets {
    fn round_trip(&mut self, t: Transport, bytes: usize, i: u64, role: Role) -> Result<()> {
        let buf = &mut self.buf[..bytes];
        let what = if t == Transport::Uds {
            "Unix socket"
        } else {
            "UDP"
        };
        let io = |e: std::io::Error| {
            if matches!(
                e.kind(),
                std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
            ) {
                timed_out(what, i)
            } else {
                format!("{what}: {e}")
            }
        };
        if role == Role::Ping {
            buf[..8].copy_from_slice(&i.to_le_bytes());
        }
        match t {
            Transport::Uds => {
                let s = self.uds.as_mut().ok_or("Unix socket not connected")?;
                if role == Role::Ping {
                    s.write_all(buf).map_err(io)?;
                    s.read_exact(buf).map_err(io)?;
                } else {
                    s.read_exact(buf).map_err(io)?;
                    s.write_all(buf).map_err(io)?;
                }
            }
            _ => {
                if role == Role::Ping {
                    self.udp.send(buf).map_err(io)?;
                }
                let n = self.udp.recv(buf).map_err(io)?;
                if n != bytes {
                    return Err(format!("UDP: datagram of {n} bytes, expected {bytes}"));
                }
                if role == Role::Pong {
                    self.udp.send(buf).map_err(io)?;
                }
            }
        }
        let echoed = u64::from_le_bytes(buf[..8].try_into().expect("8 bytes"));
        if role == Role::Ping && echoed != i {
            return Err(format!(
                "{what}: answer to round trip {echoed}, expected {i}"
            ));
        }
        Ok(())
    }
}

struct Endpoints {
    raw_state: RawPorts<PlatformState>,
    raw_blob: RawPorts<Blob4k>,
    raw_qos_state: RawPorts<PlatformState>,
    raw_qos_blob: RawPorts<Blob4k>,
    poll_state: EtnaStatePorts,
    event_state: EtnaStatePorts,
    poll_blob: EtnaGenericPorts,
    event_blob: EtnaGenericPorts,
    state: PlatformState,
    blob: Blob4k,
    _node: IpcNode,
}

impl Endpoints {
    fn new(prefix: &str, role: Role) -> Result<Self> {
        let node = ipc::create_node("perf_ipc")?;
        let ev = |base: &str| Wakeup::new(&node, base, role).map(Some);
        Ok(Self {
            raw_state: RawPorts::new(&node, "perf/raw/state", role, false)?,
            raw_blob: RawPorts::new(&node, "perf/raw/blob", role, false)?,
            raw_qos_state: RawPorts::new(&node, "perf/raw_qos/state", role, true)?,
            raw_qos_blob: RawPorts::new(&node, "perf/raw_qos/blob", role, true)?,
            poll_state: EtnaStatePorts::new(prefix, "b", role, None)?,
            event_state: EtnaStatePorts::new(prefix, "c", role, ev("perf/event/state")?)?,
            poll_blob: EtnaGenericPorts::new(&node, "perf/etna/blob_poll", role, None)?,
            event_blob: EtnaGenericPorts::new(
                &node,
                "perf/etna/blob_event",
                role,
                ev("perf/event/blob")?,
            )?,
            state: PlatformState::zeroed(),
            blob: Blob4k::zeroed(),
            _node: node,
        })
    }

    fn round_trip(
        &mut self,
        sockets: &mut Sockets,
        t: Transport,
        p: Payload,
        i: u64,
        role: Role,
        deadline: u64,
    ) -> Result<()> {
        let (state, blob) = (&mut self.state, &mut self.blob);
        match (t, p) {
            (Transport::RawIox, Payload::State) => {
                turn(&mut self.raw_state, state, role, i, deadline)
            }
            (Transport::RawIox, Payload::Blob) => turn(&mut self.raw_blob, blob, role, i, deadline),
            (Transport::RawIoxEtnaQos, Payload::State) => {
                turn(&mut self.raw_qos_state, state, role, i, deadline)
            }
            (Transport::RawIoxEtnaQos, Payload::Blob) => {
                turn(&mut self.raw_qos_blob, blob, role, i, deadline)
            }
            (Transport::EtnaPoll, Payload::State) => {
                turn(&mut self.poll_state, state, role, i, deadline)
            }
            (Transport::EtnaPoll, Payload::Blob) => {
                turn(&mut self.poll_blob, blob, role, i, deadline)
            }
            (Transport::EtnaEvent, Payload::State) => {
                turn(&mut self.event_state, state, role, i, deadline)
            }
            (Transport::EtnaEvent, Payload::Blob) => {
                turn(&mut self.event_blob, blob, role, i, deadline)
            }
            (Transport::Uds | Transport::Udp, _) => sockets.round_trip(t, p.bytes(), i, role),
        }
    }
}

fn configs() -> Vec<(Transport, Payload)> {
    Payload::ALL
        .iter()
        .flat_map(|&p| Transport::ALL.iter().map(move |&t| (t, p)))
        .collect()
}

/// The common schedule of both processes: one warm-up block, then `blocks`
/// blocks, each running `block` round trips of every configuration in turn.
/// Only the ping side records.
fn run_schedule(
    ep: &mut Endpoints,
    sockets: &mut Sockets,
    role: Role,
    blocks: u64,
    block: u64,
    timeout_ns: u64,
    hists: &mut [Histogram<u64>],
) -> Result<()> {
    let cfgs = configs();
    let mut i: u64 = 0;
    for b in 0..=blocks {
        for (ci, &(t, p)) in cfgs.iter().enumerate() {
            for _ in 0..block {
                i += 1;
                let t0 = monotonic_ns();
                ep.round_trip(sockets, t, p, i, role, t0 + timeout_ns)
                    .map_err(|e| format!("{} {}: {e}", t.label(), p.key()))?;
                let rtt = monotonic_ns() - t0;
                if role == Role::Ping && b > 0 {
                    let _ = hists[ci].record(rtt.max(1));
                }
            }
        }
    }
    Ok(())
}

/// Kills and reaps the echo process on every exit path.
struct ChildGuard(Option<Child>);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Removes the socket file and the run's iceoryx2 files.
struct FilesGuard {
    uds: PathBuf,
    prefix: String,
}

impl Drop for FilesGuard {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.uds);
        iox_files::remove_prefixed(&self.prefix);
    }
}

fn echo_main(args: &Args) -> Result<()> {
    let prefix = std::env::var(ipc::PREFIX_ENV).map_err(|_| "echo: no iceoryx2 prefix")?;
    realtime_setup::apply(
        "ipc_bench echo",
        &RtRequest {
            priority: None,
            cpu: Some(args.pong_cpu),
            mlock: false,
        },
    );
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let mut ep = Endpoints::new(&prefix, Role::Pong)?;
    let uds_path = args.uds.as_ref().ok_or("echo: --uds missing")?;
    let uds = UnixStream::connect(uds_path)
        .map_err(|e| format!("echo: connect {}: {e}", uds_path.display()))?;
    uds.set_read_timeout(Some(timeout))
        .map_err(|e| e.to_string())?;
    let udp = UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("echo: UDP bind: {e}"))?;
    udp.connect((
        "127.0.0.1",
        args.udp_port.ok_or("echo: --udp-port missing")?,
    ))
    .map_err(|e| format!("echo: UDP connect: {e}"))?;
    udp.set_read_timeout(Some(timeout))
        .map_err(|e| e.to_string())?;
    udp.send(b"hello")
        .map_err(|e| format!("echo: UDP hello: {e}"))?;
    let mut sockets = Sockets {
        uds: Some(uds),
        udp,
        buf: vec![0; 4096],
    };
    println!("ready");
    std::io::stdout().flush().map_err(|e| e.to_string())?;
    let (blocks, block) = schedule(args);
    run_schedule(
        &mut ep,
        &mut sockets,
        Role::Pong,
        blocks,
        block,
        timeout.as_nanos() as u64,
        &mut [],
    )
}

fn schedule(args: &Args) -> (u64, u64) {
    let n = args
        .round_trips
        .unwrap_or(args.mode.pick(100_000, 20_000, 300));
    let block = args.block.clamp(1, n.max(1));
    (n.div_ceil(block), block)
}

fn ping_main(args: &Args) -> Result<Value> {
    let prefix = iox_files::unique_prefix("ipc");
    // Set before any thread exists; the echo process inherits it.
    std::env::set_var(ipc::PREFIX_ENV, &prefix);
    let uds_path = std::env::temp_dir().join(format!("{prefix}uds.sock"));
    let _files = FilesGuard {
        uds: uds_path.clone(),
        prefix: prefix.clone(),
    };
    let granted = realtime_setup::apply(
        "ipc_bench",
        &RtRequest {
            priority: None,
            cpu: Some(args.ping_cpu),
            mlock: false,
        },
    );
    let timeout = Duration::from_secs_f64(args.timeout_s);
    let mut ep = Endpoints::new(&prefix, Role::Ping)?;
    let listener =
        UnixListener::bind(&uds_path).map_err(|e| format!("bind {}: {e}", uds_path.display()))?;
    let udp = UdpSocket::bind("127.0.0.1:0").map_err(|e| format!("UDP bind: {e}"))?;
    let udp_port = udp.local_addr().map_err(|e| e.to_string())?.port();

    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut cmd = Command::new(exe);
    cmd.arg("--echo")
        .arg("--uds")
        .arg(&uds_path)
        .arg("--udp-port")
        .arg(udp_port.to_string())
        .arg("--pong-cpu")
        .arg(args.pong_cpu.to_string())
        .arg("--block")
        .arg(args.block.to_string())
        .arg("--timeout-s")
        .arg(args.timeout_s.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped());
    if let Some(n) = args.round_trips {
        cmd.arg("--round-trips").arg(n.to_string());
    }
    if args.mode.smoke {
        cmd.arg("--smoke");
    }
    if args.mode.quick {
        cmd.arg("--quick");
    }
    let mut child = ChildGuard(Some(
        cmd.spawn()
            .map_err(|e| format!("cannot start the echo process: {e}"))?,
    ));
    let stdout = child
        .0
        .as_mut()
        .and_then(|c| c.stdout.take())
        .ok_or("echo stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = BufReader::new(stdout).read_line(&mut line);
        let _ = tx.send(line);
    });
    match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(l) if l.trim() == "ready" => {}
        Ok(l) => return Err(format!("echo process did not start (said `{}`)", l.trim())),
        Err(_) => return Err("echo process not ready within 20 s".into()),
    }
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    let accept_deadline = monotonic_ns() + 5_000_000_000;
    let uds = loop {
        match listener.accept() {
            Ok((s, _)) => break s,
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    && monotonic_ns() < accept_deadline =>
            {
                std::thread::sleep(Duration::from_millis(1))
            }
            Err(e) => return Err(format!("Unix socket accept: {e}")),
        }
    };
    uds.set_nonblocking(false).map_err(|e| e.to_string())?;
    uds.set_read_timeout(Some(timeout))
        .map_err(|e| e.to_string())?;
    udp.set_read_timeout(Some(Duration::from_secs(5)))
        .map_err(|e| e.to_string())?;
    let mut hello = [0u8; 16];
    let (_, peer) = udp
        .recv_from(&mut hello)
        .map_err(|e| format!("UDP hello from the echo process: {e}"))?;
    udp.connect(peer).map_err(|e| e.to_string())?;
    udp.set_read_timeout(Some(timeout))
        .map_err(|e| e.to_string())?;
    let mut sockets = Sockets {
        uds: Some(uds),
        udp,
        buf: vec![0; 4096],
    };

    let (blocks, block) = schedule(args);
    let cfgs = configs();
    let mut hists: Vec<Histogram<u64>> = cfgs.iter().map(|_| new_histogram()).collect();
    let t0 = monotonic_ns();
    run_schedule(
        &mut ep,
        &mut sockets,
        Role::Ping,
        blocks,
        block,
        timeout.as_nanos() as u64,
        &mut hists,
    )?;
    let wall_s = (monotonic_ns() - t0) as f64 * 1e-9;
    if let Some(mut c) = child.0.take() {
        let deadline = monotonic_ns() + 5_000_000_000;
        while c.try_wait().ok().flatten().is_none() && monotonic_ns() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = c.kill();
        let _ = c.wait();
    }
    Ok(results(
        args,
        &cfgs,
        &hists,
        blocks * block,
        block,
        wall_s,
        granted.cpu,
    ))
}

fn results(
    args: &Args,
    cfgs: &[(Transport, Payload)],
    hists: &[Histogram<u64>],
    n: u64,
    block: u64,
    wall_s: f64,
    cpu: Option<usize>,
) -> Value {
    let summaries: Vec<LatencySummary> = hists.iter().map(LatencySummary::of).collect();
    let find =
        |t: Transport, p: Payload| cfgs.iter().position(|&c| c == (t, p)).map(|i| summaries[i]);
    let us = |ns: f64| ns / 1000.0;
    let mut md = String::new();
    md.push_str(&format!(
        "Round trips between two processes (ping on CPU {}, echo on CPU {}; SCHED_OTHER), {n} per configuration, \
         interleaved in blocks of {block}; {:.1} s in all. Round-trip time in µs.\n\n",
        cpu.map_or("any".to_string(), |c| c.to_string()),
        args.pong_cpu,
        wall_s
    ));
    md.push_str(
        "| payload | transport | p50 | p90 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|\n",
    );
    let mut rows = Vec::new();
    for (i, &(t, p)) in cfgs.iter().enumerate() {
        let s = summaries[i];
        md.push_str(&format!(
            "| {} ({} B) | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.1} |\n",
            p.key(),
            p.bytes(),
            t.label(),
            us(s.p50_ns),
            us(s.p90_ns),
            us(s.p99_ns),
            us(s.p999_ns),
            us(s.max_ns)
        ));
        rows.push(json!({"transport": t.key(), "label": t.label(), "payload": p.key(), "bytes": p.bytes(), "summary": s}));
    }
    md.push_str(
        "\n| payload | ratio | p50 | p99 | p99.9 | budget (p50) |\n|---|---|---|---|---|---|\n",
    );
    let mut ratios = Vec::new();
    let mut budgets = Vec::new();
    for p in Payload::ALL {
        for (name, num, den, budget) in [
            (
                "(b)/(a)",
                Transport::EtnaPoll,
                Transport::RawIox,
                Some(("≤", 1.2)),
            ),
            (
                "(a′)/(a)",
                Transport::RawIoxEtnaQos,
                Transport::RawIox,
                None,
            ),
            (
                "(b)/(a′)",
                Transport::EtnaPoll,
                Transport::RawIoxEtnaQos,
                None,
            ),
            ("(c)/(a)", Transport::EtnaEvent, Transport::RawIox, None),
            (
                "(d)/(b)",
                Transport::Uds,
                Transport::EtnaPoll,
                Some(("≥", 10.0)),
            ),
        ] {
            let (Some(a), Some(b)) = (find(num, p), find(den, p)) else {
                continue;
            };
            let r = [
                ratio(a.p50_ns, b.p50_ns),
                ratio(a.p99_ns, b.p99_ns),
                ratio(a.p999_ns, b.p999_ns),
            ];
            let f = |x: Option<f64>| x.map_or("–".into(), |x| format!("{x:.2}"));
            let verdict = match (budget, r[0]) {
                (Some(("≤", lim)), Some(x)) => {
                    budgets.push(json!({"what": format!("IPC {name} p50, {}", p.key()), "value": x, "budget": format!("≤ {lim}"), "met": x <= lim}));
                    format!("≤ {lim}: {}", if x <= lim { "met" } else { "MISSED" })
                }
                (Some((_, lim)), Some(x)) => {
                    budgets.push(json!({"what": format!("IPC {name} p50, {}", p.key()), "value": x, "budget": format!("≥ {lim}"), "met": x >= lim}));
                    format!("≥ {lim}: {}", if x >= lim { "met" } else { "MISSED" })
                }
                _ => "–".into(),
            };
            md.push_str(&format!(
                "| {} | {name} | {} | {} | {} | {verdict} |\n",
                p.key(),
                f(r[0]),
                f(r[1]),
                f(r[2])
            ));
            ratios.push(
                json!({"payload": p.key(), "ratio": name, "p50": r[0], "p99": r[1], "p999": r[2]}),
            );
        }
    }
    let mut plots = Vec::new();
    let mut histograms = Vec::new();
    for p in Payload::ALL {
        let series: Vec<Value> = cfgs
            .iter()
            .enumerate()
            .filter(|(_, c)| c.1 == p)
            .map(|(i, c)| {
                let h = &hists[i];
                let points: Vec<[f64; 2]> = [
                    0.0, 0.5, 0.75, 0.9, 0.95, 0.99, 0.995, 0.999, 0.9995, 0.9999,
                ]
                .iter()
                .filter(|&&q| !h.is_empty() && (q < 0.999 || h.len() >= 1000))
                .map(|&q| [nines(q), h.value_at_quantile(q) as f64 / 1000.0])
                .collect();
                json!({"name": c.0.label(), "points": points})
            })
            .collect();
        plots.push(json!({
            "file": format!("ipc_{}.png", p.key()),
            "title": format!("IPC round trip, {} ({} B)", p.key(), p.bytes()),
            "y_label": "round-trip time [µs] (log)",
            "series": series,
        }));
        for (i, c) in cfgs
            .iter()
            .enumerate()
            .filter(|(_, c)| c.1 == p && c.0 == Transport::EtnaEvent)
        {
            histograms.push(json!({
                "file": format!("ipc_{}_{}.png", c.0.key(), p.key()),
                "title": format!("{} {}: round trip ({} samples)", c.0.label(), p.key(), hists[i].len()),
                "x_label": "round-trip time [µs] (log)",
                "bars": log_bars_us(&hists[i], 20),
            }));
        }
    }
    json!({
        "bench": "ipc",
        "title": "IPC latency (round trip between two processes)",
        "smoke": args.mode.smoke,
        "round_trips_per_config": n,
        "block": block,
        "wall_s": wall_s,
        "configs": rows,
        "ratios": ratios,
        "budgets": budgets,
        "markdown": md,
        "percentile_plots": plots,
        "histograms": histograms,
    })
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    if args.echo {
        return match echo_main(&args) {
            Ok(()) => std::process::ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("ipc_bench echo: {e}");
                std::process::ExitCode::FAILURE
            }
        };
    }
    finish("ipc_bench", args.mode.json, ping_main(&args))
}
