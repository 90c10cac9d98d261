//! The IPC shell: runs one [`Node`] as a process on either clock. It owns
//! every iceoryx2 port, validates inputs, stamps and publishes outputs,
//! records timing and publishes diagnostics; the node only computes.

use crate::bus::{Bus, Outbox, Sequences, Stamp, Topic, TopicSet};
use crate::cli::CommonArgs;
use crate::clock::{monotonic_ns, sleep_until_ns, ClockMode};
use crate::ipc::{
    self, InputPorts, IpcListener, IpcNode, IpcNotifier, OutputPorts, Pub, Visibility,
};
use crate::loop_stats::LoopStats;
use crate::node::{is_due, Node, Side, StepContext};
use crate::realtime_setup::{self, RtGranted};
use crate::shutdown::ShutdownFlag;
use etna_contracts::samples::diag::HELLO;
use etna_contracts::services::{diag_service, HAL_TICK_EVENT, LOCKSTEP_ACK, LOCKSTEP_ACK_EVENT};
use etna_contracts::{flags, Diag, LockstepAck, Sample, SourceId, TICK_NS};
use std::time::Duration;

/// Diagnostics are published once per second of wall time.
const DIAG_PERIOD_NS: u64 = 1_000_000_000;
/// Longest single blocking wait, so that signals are noticed promptly.
const WAIT_SLICE: Duration = Duration::from_millis(50);

/// How a process run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Exit {
    /// Stopped by SIGINT/SIGTERM or because the node finished.
    Clean,
    /// Gave up (stall, lost HAL); the message says why.
    Failed(String),
}

struct Common {
    name: &'static str,
    source: SourceId,
    node: IpcNode,
    inputs: InputPorts,
    outputs: OutputPorts,
    diag: Pub<Diag>,
    ack: Pub<LockstepAck>,
    ack_event: IpcNotifier,
    rt: RtGranted,
    stats: LoopStats,
    sequences: Sequences,
    diag_seq: u64,
    last_diag_ns: u64,
    shutdown: ShutdownFlag,
}

impl Common {
    fn new(node: &dyn Node, args: &CommonArgs, extra_inputs: TopicSet) -> Result<Self, String> {
        let shutdown =
            ShutdownFlag::install().map_err(|e| format!("cannot install signal handlers: {e}"))?;
        let rt = realtime_setup::apply(node.name(), &args.rt_request());
        let iox = ipc::create_node(node.name())?;
        let mut input_topics = node.inputs();
        for t in extra_inputs.iter() {
            input_topics = input_topics.with(t);
        }
        let inputs = InputPorts::new(&iox, input_topics)?;
        let outputs = OutputPorts::new(&iox, node.outputs())?;
        let diag = ipc::publisher::<Diag>(&iox, &diag_service(node.name()))?;
        let ack = ipc::publisher::<LockstepAck>(&iox, LOCKSTEP_ACK)?;
        let ack_event = ipc::notifier(&iox, LOCKSTEP_ACK_EVENT)?;
        Ok(Self {
            name: node.name(),
            source: node.source(),
            node: iox,
            inputs,
            outputs,
            diag,
            ack,
            ack_event,
            rt,
            stats: LoopStats::default(),
            sequences: Sequences::default(),
            diag_seq: 0,
            last_diag_ns: monotonic_ns(),
            shutdown,
        })
    }

    fn publish_step(&mut self, out: &mut Outbox, stamp: &Stamp) -> Result<(), String> {
        out.stamp(stamp, &mut self.sequences);
        let r = self.outputs.publish(out);
        out.clear();
        r
    }

    fn send_ack(&self, tick: u64, period: u64) -> Result<(), String> {
        let mut a = LockstepAck::zeroed();
        a.header.flags = flags::VALID | flags::LOCKSTEP;
        a.header.tick = if tick == HELLO { 0 } else { tick };
        a.header.source_id = self.source as u32;
        a.participant = self.source as u32;
        a.period_ticks = period.min(u64::from(u32::MAX)) as u32;
        a.completed_tick = tick;
        ipc::send(&self.ack, a)?;
        let _ = self.ack_event.notify();
        Ok(())
    }

    fn maybe_publish_diag(&mut self, node: &dyn Node, tick: u64, force: bool) {
        let now = monotonic_ns();
        if !force && now.saturating_sub(self.last_diag_ns) < DIAG_PERIOD_NS {
            return;
        }
        self.last_diag_ns = now;
        self.diag_seq += 1;
        let faults = node.faults() + self.inputs.faults();
        let mut d = self
            .stats
            .to_diag(self.name, &self.rt, faults, node.counters());
        d.header.seq = self.diag_seq;
        d.header.tick = tick;
        d.header.stamp_ns = now;
        d.header.source_id = self.source as u32;
        let _ = ipc::send(&self.diag, d);
        if let Some((topic, err)) = self.inputs.take_last_error() {
            eprintln!(
                "{}: refused input on {}: {err}",
                self.name,
                topic.service_name()
            );
        }
    }
}

fn wait_event(listener: &IpcListener, timeout: Duration) -> bool {
    listener
        .timed_wait(|_| {}, timeout)
        .map(|n| n > 0)
        .unwrap_or(false)
}

/// Runs a non-HAL node until SIGINT/SIGTERM, the node finishes, or the HAL is lost.
pub fn run_node(node: &mut dyn Node, args: &CommonArgs) -> Exit {
    match run_node_inner(node, args) {
        Ok(exit) => exit,
        Err(e) => Exit::Failed(e),
    }
}

fn run_node_inner(node: &mut dyn Node, args: &CommonArgs) -> Result<Exit, String> {
    // Every node sees the platform state: it carries the tick.
    let mut c = Common::new(node, args, TopicSet::of(&[Topic::platform_state]))?;
    let tick_listener = ipc::listener(&c.node, HAL_TICK_EVENT)?;
    let period = node.period_ticks().max(1);
    let stall_ns = (args.stall_timeout_s * 1e9) as u64;
    let mut bus = Bus::default();
    let mut out = Outbox::default();
    let mut last_tick: Option<u64> = None;
    let mut last_progress = monotonic_ns();
    let mut hello_sent_ns = 0u64;
    let mut next_release = monotonic_ns();

    let exit = loop {
        if c.shutdown.requested() || node.finished() {
            break Exit::Clean;
        }
        let now = monotonic_ns();
        if now.saturating_sub(last_progress) > stall_ns {
            break Exit::Failed(format!(
                "no HAL tick for {:.0} s (last tick {last_tick:?}): is the HAL running?",
                args.stall_timeout_s
            ));
        }
        match (args.clock, node.side()) {
            (ClockMode::Lockstep, _) => {
                if last_tick.is_none() && now.saturating_sub(hello_sent_ns) > 100_000_000 {
                    // Repeated until the first tick: the HAL may subscribe after us.
                    c.send_ack(HELLO, period)?;
                    hello_sent_ns = now;
                }
                let due = match last_tick {
                    None => 0,
                    Some(t) => (t / period + 1) * period,
                };
                c.inputs.drain(&mut bus, Visibility::Lockstep(due));
                let seen = bus.platform_state.map(|s| s.header.tick);
                if seen != Some(due) {
                    wait_event(&tick_listener, WAIT_SLICE);
                    continue;
                }
                let ctx = StepContext {
                    tick: due,
                    now_ns: due * TICK_NS,
                    clock: ClockMode::Lockstep,
                };
                let t0 = monotonic_ns();
                node.step(&ctx, &bus, &mut out);
                let compute = monotonic_ns() - t0;
                let stamp = Stamp::lockstep(due, c.source, &bus);
                c.publish_step(&mut out, &stamp)?;
                c.send_ack(due, period)?;
                c.stats.record_cycle(None, compute, period * TICK_NS);
                last_tick = Some(due);
                last_progress = monotonic_ns();
                c.maybe_publish_diag(node, due, false);
            }
            (ClockMode::Realtime, Side::Rtc) | (ClockMode::Realtime, Side::Hal) => {
                if !wait_event(&tick_listener, WAIT_SLICE) {
                    continue;
                }
                let wake = monotonic_ns();
                let updated = c.inputs.drain(&mut bus, Visibility::Newest);
                let Some(state) = bus.platform_state else {
                    continue;
                };
                if !updated.contains(Topic::platform_state) || Some(state.header.tick) == last_tick
                {
                    continue;
                }
                let tick = state.header.tick;
                if !is_due(tick, period) {
                    last_tick = Some(tick);
                    continue;
                }
                let ctx = StepContext {
                    tick,
                    now_ns: wake,
                    clock: ClockMode::Realtime,
                };
                let t0 = monotonic_ns();
                node.step(&ctx, &bus, &mut out);
                let compute = monotonic_ns() - t0;
                let stamp = realtime_stamp(tick, c.source, &bus);
                c.publish_step(&mut out, &stamp)?;
                // Wakes the HAL so it measures command arrival, not its next tick.
                let _ = c.ack_event.notify();
                let lateness = wake.saturating_sub(state.header.stamp_ns);
                c.stats.record_cycle(Some(lateness), compute, TICK_NS);
                last_tick = Some(tick);
                last_progress = monotonic_ns();
                c.maybe_publish_diag(node, tick, false);
            }
            (ClockMode::Realtime, Side::Obc) => {
                sleep_until_ns(next_release.min(monotonic_ns() + WAIT_SLICE.as_nanos() as u64));
                let wake = monotonic_ns();
                if wake < next_release {
                    continue;
                }
                let lateness = wake - next_release;
                next_release += period * TICK_NS;
                if next_release < wake {
                    // Fell behind by more than a period: skip, don't burst.
                    next_release = wake + period * TICK_NS;
                }
                c.inputs.drain(&mut bus, Visibility::Newest);
                let tick = bus.platform_state.map(|s| s.header.tick).unwrap_or(0);
                if bus.platform_state.is_some() {
                    last_progress = wake;
                    last_tick = Some(tick);
                }
                let ctx = StepContext {
                    tick,
                    now_ns: wake,
                    clock: ClockMode::Realtime,
                };
                let t0 = monotonic_ns();
                node.step(&ctx, &bus, &mut out);
                let compute = monotonic_ns() - t0;
                let stamp = realtime_stamp(tick, c.source, &bus);
                c.publish_step(&mut out, &stamp)?;
                c.stats
                    .record_cycle(Some(lateness), compute, period * TICK_NS);
                c.maybe_publish_diag(node, tick, false);
            }
        }
    };
    // Safe outputs once (zero torque / hold), stamped after the last tick.
    let tick = last_tick.map(|t| t + 1).unwrap_or(0);
    let ctx = StepContext {
        tick,
        now_ns: tick * TICK_NS,
        clock: args.clock,
    };
    node.safe_outputs(&ctx, &bus, &mut out);
    let stamp = match args.clock {
        ClockMode::Lockstep => Stamp::lockstep(tick, c.source, &bus),
        ClockMode::Realtime => realtime_stamp(tick, c.source, &bus),
    };
    let _ = c.publish_step(&mut out, &stamp);
    c.maybe_publish_diag(node, tick, true);
    Ok(exit)
}

fn realtime_stamp(tick: u64, source: SourceId, bus: &Bus) -> Stamp {
    Stamp {
        tick,
        stamp_ns: monotonic_ns(),
        input_stamp_ns: bus.platform_state.map(|s| s.header.stamp_ns).unwrap_or(0),
        source,
        extra_flags: 0,
    }
}

/// Options of the HAL shell beyond [`CommonArgs`].
#[derive(Debug, Clone)]
pub struct HalOptions {
    /// Ticks to run (duration × 1000).
    pub ticks: u64,
    /// Lockstep: number of participants that must announce themselves before tick 0.
    pub participants: usize,
    /// Lockstep: seconds to wait for the participants to announce themselves.
    pub startup_timeout_s: f64,
}

/// Progress of the lockstep participants, known to the HAL.
struct Participants {
    ids: Vec<u32>,
    periods: Vec<u64>,
    completed: Vec<Option<u64>>,
}

impl Participants {
    fn absorb(&mut self, sub: &ipc::Sub<LockstepAck>) {
        while let Ok(Some(s)) = sub.receive() {
            let a = *s.payload();
            if a.validate().is_err() {
                continue;
            }
            let idx = match self.ids.iter().position(|&id| id == a.participant) {
                Some(i) => i,
                None => {
                    self.ids.push(a.participant);
                    self.periods.push(u64::from(a.period_ticks.max(1)));
                    self.completed.push(None);
                    self.ids.len() - 1
                }
            };
            if a.completed_tick != HELLO {
                self.completed[idx] = Some(a.completed_tick);
            }
        }
    }

    /// Participants due at `tick` that have not completed it.
    fn missing(&self, tick: u64) -> Vec<u32> {
        self.ids
            .iter()
            .zip(&self.periods)
            .zip(&self.completed)
            .filter(|((_, &p), &done)| is_due(tick, p) && done.is_none_or(|d| d < tick))
            .map(|((&id, _), _)| id)
            .collect()
    }
}

fn names(ids: &[u32]) -> String {
    ids.iter()
        .map(|&id| {
            SourceId::from_u32(id)
                .map(|s| s.process_name().to_string())
                .unwrap_or(id.to_string())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Poll interval of the HAL for the commands of its tick (realtime), ns.
const COMMAND_POLL_NS: u64 = 20_000;

/// Runs the HAL node as the clock master until its duration, a signal or a stall.
pub fn run_hal(node: &mut dyn Node, args: &CommonArgs, opts: &HalOptions) -> Exit {
    match run_hal_inner(node, args, opts) {
        Ok(exit) => exit,
        Err(e) => Exit::Failed(e),
    }
}

fn run_hal_inner(
    node: &mut dyn Node,
    args: &CommonArgs,
    opts: &HalOptions,
) -> Result<Exit, String> {
    let mut c = Common::new(node, args, TopicSet::EMPTY)?;
    let tick_notifier = ipc::notifier(&c.node, HAL_TICK_EVENT)?;
    let ack_listener = ipc::listener(&c.node, LOCKSTEP_ACK_EVENT)?;
    let ack_sub = ipc::subscriber::<LockstepAck>(&c.node, LOCKSTEP_ACK)?;
    let mut participants = Participants {
        ids: Vec::new(),
        periods: Vec::new(),
        completed: Vec::new(),
    };
    let mut bus = Bus::default();
    let mut out = Outbox::default();
    let stall_ns = (args.stall_timeout_s * 1e9) as u64;
    let command_topics = TopicSet::of(&[Topic::steering_cmd, Topic::wheel_cmd, Topic::arm_cmd]);

    if args.clock == ClockMode::Lockstep {
        let deadline = monotonic_ns() + (opts.startup_timeout_s * 1e9) as u64;
        loop {
            participants.absorb(&ack_sub);
            if participants.ids.len() >= opts.participants {
                break;
            }
            if c.shutdown.requested() {
                return Ok(Exit::Clean);
            }
            if monotonic_ns() > deadline {
                return Err(format!(
                    "lockstep: {} of {} participants announced themselves within {} s ({})",
                    participants.ids.len(),
                    opts.participants,
                    opts.startup_timeout_s,
                    names(&participants.ids)
                ));
            }
            wait_event(&ack_listener, WAIT_SLICE);
        }
        eprintln!(
            "hal: lockstep with {} participants: {}",
            participants.ids.len(),
            names(&participants.ids)
        );
    }

    let start = monotonic_ns();
    let mut exit = Exit::Clean;
    for tick in 0..=opts.ticks {
        if c.shutdown.requested() {
            break;
        }
        let release = start + tick * TICK_NS;
        let (ctx, lateness) = match args.clock {
            ClockMode::Lockstep => {
                if tick > 0 {
                    let mut last_progress = monotonic_ns();
                    let mut missing = participants.missing(tick - 1);
                    while !missing.is_empty() {
                        if c.shutdown.requested() {
                            break;
                        }
                        wait_event(&ack_listener, WAIT_SLICE);
                        let before = missing.len();
                        participants.absorb(&ack_sub);
                        missing = participants.missing(tick - 1);
                        if missing.len() < before {
                            last_progress = monotonic_ns();
                        } else if monotonic_ns() - last_progress > stall_ns {
                            exit = Exit::Failed(format!(
                                "lockstep: tick {} not completed by {} within {:.0} s",
                                tick - 1,
                                names(&missing),
                                args.stall_timeout_s
                            ));
                            break;
                        }
                    }
                    if exit != Exit::Clean || c.shutdown.requested() {
                        break;
                    }
                }
                c.inputs.drain(&mut bus, Visibility::Lockstep(tick));
                (
                    StepContext {
                        tick,
                        now_ns: tick * TICK_NS,
                        clock: ClockMode::Lockstep,
                    },
                    None,
                )
            }
            ClockMode::Realtime => {
                sleep_until_ns(release);
                let wake = monotonic_ns();
                c.inputs.drain(&mut bus, Visibility::Newest);
                (
                    StepContext {
                        tick,
                        now_ns: wake,
                        clock: ClockMode::Realtime,
                    },
                    Some(wake - release),
                )
            }
        };
        let t0 = monotonic_ns();
        node.step(&ctx, &bus, &mut out);
        let compute = monotonic_ns() - t0;
        let stamp = match args.clock {
            ClockMode::Lockstep => Stamp {
                input_stamp_ns: 0,
                ..Stamp::lockstep(tick, c.source, &bus)
            },
            ClockMode::Realtime => Stamp {
                tick,
                stamp_ns: monotonic_ns(),
                input_stamp_ns: 0,
                source: c.source,
                extra_flags: 0,
            },
        };
        c.publish_step(&mut out, &stamp)?;
        let _ = tick_notifier.notify();
        c.stats.record_cycle(lateness, compute, TICK_NS);

        if args.clock == ClockMode::Realtime {
            // Until the next release, collect the commands computed from this
            // state and measure state stamp → command arrival.
            let next = release + TICK_NS;
            let mut pending = TopicSet::EMPTY;
            let mut seen_any = false;
            for t in command_topics.iter() {
                if bus.header(t).is_some() {
                    pending = pending.with(t);
                }
            }
            // Poll with short absolute sleeps instead of a timed wait on the
            // event: the listener's timeout overshoots to the kernel tick
            // (measured: 4 ms late wake-ups when a command does not come),
            // which made the next release late. clock_nanosleep is precise.
            while !pending.is_empty() {
                let now = monotonic_ns();
                if now + 20_000 >= next {
                    break;
                }
                sleep_until_ns((now + COMMAND_POLL_NS).min(next - 20_000));
                let _ = ack_listener.try_wait(|_| {});
                let updated = c.inputs.drain(&mut bus, Visibility::Newest);
                let arrival = monotonic_ns();
                let mut all = !pending.is_empty();
                for t in pending.iter() {
                    let answered = updated.contains(t)
                        && bus.header(t).map(|h| h.input_stamp_ns) == Some(stamp.stamp_ns);
                    seen_any |= answered;
                    if !answered && bus.header(t).map(|h| h.input_stamp_ns) != Some(stamp.stamp_ns)
                    {
                        all = false;
                    }
                }
                if all && seen_any {
                    c.stats.e2e.record(arrival - stamp.stamp_ns);
                    break;
                }
            }
        }
        c.maybe_publish_diag(node, tick, false);
        if node.finished() {
            break;
        }
    }
    if args.clock == ClockMode::Lockstep && exit == Exit::Clean && !c.shutdown.requested() {
        // Let the participants finish the final tick so its outputs are recorded.
        let deadline = monotonic_ns() + 2_000_000_000;
        while !participants.missing(opts.ticks).is_empty() && monotonic_ns() < deadline {
            wait_event(&ack_listener, WAIT_SLICE);
            participants.absorb(&ack_sub);
        }
    }
    let ctx = StepContext {
        tick: opts.ticks + 1,
        now_ns: monotonic_ns(),
        clock: args.clock,
    };
    node.safe_outputs(&ctx, &bus, &mut out);
    out.clear();
    c.maybe_publish_diag(node, opts.ticks, true);
    Ok(exit)
}

/// Maps a run's end to the process exit code (0 clean, 1 failed), printing why.
pub fn exit_code(process: &str, exit: Exit) -> std::process::ExitCode {
    match exit {
        Exit::Clean => std::process::ExitCode::SUCCESS,
        Exit::Failed(reason) => {
            eprintln!("{process}: error: {reason}");
            std::process::ExitCode::FAILURE
        }
    }
}
