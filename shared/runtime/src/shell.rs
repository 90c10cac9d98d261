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

/// What a process sets up once, whatever number of nodes it hosts.
struct ProcessSetup {
    rt: RtGranted,
    shutdown: ShutdownFlag,
}

impl ProcessSetup {
    fn new(process: &str, args: &CommonArgs) -> Result<Self, String> {
        let shutdown =
            ShutdownFlag::install().map_err(|e| format!("cannot install signal handlers: {e}"))?;
        let rt = realtime_setup::apply(process, &args.rt_request());
        Ok(Self { rt, shutdown })
    }
}

impl Common {
    fn new(
        node: &dyn Node,
        extra_inputs: TopicSet,
        process: &ProcessSetup,
    ) -> Result<Self, String> {
        let rt = process.rt;
        let shutdown = process.shutdown.clone();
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
    run_nodes(&mut [node], args)
}

/// Runs several RTC nodes in one process, on one thread, woken once per HAL
/// tick: each node keeps its own ports, diagnostics (`etna/diag/<name>`) and
/// lockstep participation, and they step in the given order.
///
/// Why: on a 2-core machine every extra RTC process costs one more wake-up
/// per tick, and the wake-ups run one after another. Hosting the steering,
/// wheel and arm loops together replaces three wake-ups by one, as
/// ros2_control's controller manager does. The nodes' semantics do not
/// change: within a tick none sees another's outputs (those are visible from
/// the next tick), exactly as in separate processes. `nodes` must be RTC
/// nodes unless there is only one.
pub fn run_nodes(nodes: &mut [&mut dyn Node], args: &CommonArgs) -> Exit {
    match run_nodes_inner(nodes, args) {
        Ok(exit) => exit,
        Err(e) => Exit::Failed(e),
    }
}

/// One hosted node with its ports, statistics and loop state.
struct Member<'a> {
    node: &'a mut dyn Node,
    c: Common,
    period: u64,
    bus: Bus,
    out: Outbox,
    last_tick: Option<u64>,
    last_progress: u64,
    hello_sent_ns: u64,
    next_release: u64,
}

impl<'a> Member<'a> {
    fn new(node: &'a mut dyn Node, process: &ProcessSetup) -> Result<Self, String> {
        // Every node sees the platform state: it carries the tick.
        let c = Common::new(&*node, TopicSet::of(&[Topic::platform_state]), process)?;
        let period = node.period_ticks().max(1);
        Ok(Self {
            node,
            c,
            period,
            bus: Bus::default(),
            out: Outbox::default(),
            last_tick: None,
            last_progress: monotonic_ns(),
            hello_sent_ns: 0,
            next_release: monotonic_ns(),
        })
    }

    /// Lockstep: steps the node's next due tick if the HAL has published it.
    /// Returns whether it stepped.
    fn lockstep_turn(&mut self, now: u64) -> Result<bool, String> {
        let period = self.period;
        if self.last_tick.is_none() && now.saturating_sub(self.hello_sent_ns) > 100_000_000 {
            // Repeated until the first tick: the HAL may subscribe after us.
            self.c.send_ack(HELLO, period)?;
            self.hello_sent_ns = now;
        }
        let due = match self.last_tick {
            None => 0,
            Some(t) => (t / period + 1) * period,
        };
        self.c
            .inputs
            .drain(&mut self.bus, Visibility::Lockstep(due));
        if self.bus.platform_state.map(|s| s.header.tick) != Some(due) {
            return Ok(false);
        }
        let ctx = StepContext {
            tick: due,
            now_ns: due * TICK_NS,
            clock: ClockMode::Lockstep,
        };
        let t0 = monotonic_ns();
        self.node.step(&ctx, &self.bus, &mut self.out);
        let compute = monotonic_ns() - t0;
        let stamp = Stamp::lockstep(due, self.c.source, &self.bus);
        self.c.publish_step(&mut self.out, &stamp)?;
        self.c.send_ack(due, period)?;
        self.c.stats.record_cycle(None, compute, period * TICK_NS);
        self.last_tick = Some(due);
        self.last_progress = monotonic_ns();
        self.c.maybe_publish_diag(&*self.node, due, false);
        Ok(true)
    }

    /// Realtime RTC, after the HAL's tick event: steps on a new platform state.
    fn realtime_rtc_turn(&mut self) -> Result<(), String> {
        let wake = monotonic_ns();
        let updated = self.c.inputs.drain(&mut self.bus, Visibility::Newest);
        let Some(state) = self.bus.platform_state else {
            return Ok(());
        };
        if !updated.contains(Topic::platform_state) || Some(state.header.tick) == self.last_tick {
            return Ok(());
        }
        let tick = state.header.tick;
        if !is_due(tick, self.period) {
            self.last_tick = Some(tick);
            return Ok(());
        }
        // No event back to the HAL: it reads the commands at its next
        // release and times them by their stamps (`commands_latency`).
        let lateness = wake.saturating_sub(state.header.stamp_ns);
        self.step_realtime(tick, wake, lateness, TICK_NS)?;
        self.last_tick = Some(tick);
        self.last_progress = monotonic_ns();
        Ok(())
    }

    /// One realtime cycle: step, publish, record, diagnostics.
    fn step_realtime(
        &mut self,
        tick: u64,
        wake: u64,
        lateness: u64,
        deadline_ns: u64,
    ) -> Result<(), String> {
        let ctx = StepContext {
            tick,
            now_ns: wake,
            clock: ClockMode::Realtime,
        };
        let t0 = monotonic_ns();
        self.node.step(&ctx, &self.bus, &mut self.out);
        let compute = monotonic_ns() - t0;
        let stamp = realtime_stamp(tick, self.c.source, &self.bus);
        self.c.publish_step(&mut self.out, &stamp)?;
        self.c
            .stats
            .record_cycle(Some(lateness), compute, deadline_ns);
        self.c.maybe_publish_diag(&*self.node, tick, false);
        Ok(())
    }

    /// Realtime OBC: sleeps to the node's own next release and steps.
    fn realtime_obc_turn(&mut self) -> Result<(), String> {
        let period = self.period;
        sleep_until_ns(
            self.next_release
                .min(monotonic_ns() + WAIT_SLICE.as_nanos() as u64),
        );
        let wake = monotonic_ns();
        if wake < self.next_release {
            return Ok(());
        }
        let lateness = wake - self.next_release;
        self.next_release += period * TICK_NS;
        if self.next_release < wake {
            // Fell behind by more than a period: skip, don't burst.
            self.next_release = wake + period * TICK_NS;
        }
        self.c.inputs.drain(&mut self.bus, Visibility::Newest);
        let tick = self.bus.platform_state.map(|s| s.header.tick).unwrap_or(0);
        if self.bus.platform_state.is_some() {
            self.last_progress = wake;
            self.last_tick = Some(tick);
        }
        self.step_realtime(tick, wake, lateness, period * TICK_NS)
    }

    /// Safe outputs once (zero torque / hold), stamped after the last tick.
    fn finish(&mut self, clock: ClockMode) {
        let tick = self.last_tick.map(|t| t + 1).unwrap_or(0);
        let ctx = StepContext {
            tick,
            now_ns: tick * TICK_NS,
            clock,
        };
        self.node.safe_outputs(&ctx, &self.bus, &mut self.out);
        let stamp = match clock {
            ClockMode::Lockstep => Stamp::lockstep(tick, self.c.source, &self.bus),
            ClockMode::Realtime => realtime_stamp(tick, self.c.source, &self.bus),
        };
        let _ = self.c.publish_step(&mut self.out, &stamp);
        self.c.maybe_publish_diag(&*self.node, tick, true);
    }
}

fn run_nodes_inner(nodes: &mut [&mut dyn Node], args: &CommonArgs) -> Result<Exit, String> {
    let Some(first) = nodes.first() else {
        return Err("no node to run".to_string());
    };
    let side = first.side();
    if nodes.len() > 1 {
        if let Some(n) = nodes.iter().find(|n| n.side() != Side::Rtc) {
            return Err(format!(
                "only RTC nodes share a process; `{}` is {:?}",
                n.name(),
                n.side()
            ));
        }
    }
    let process_name = nodes.iter().map(|n| n.name()).collect::<Vec<_>>().join("+");
    let process = ProcessSetup::new(&process_name, args)?;
    let mut members = Vec::with_capacity(nodes.len());
    for node in nodes.iter_mut() {
        members.push(Member::new(&mut **node, &process)?);
    }
    let tick_listener = ipc::listener(&members[0].c.node, HAL_TICK_EVENT)?;
    let stall_ns = (args.stall_timeout_s * 1e9) as u64;

    let exit = loop {
        if process.shutdown.requested() || members.iter().any(|m| m.node.finished()) {
            break Exit::Clean;
        }
        let now = monotonic_ns();
        if let Some(m) = members
            .iter()
            .find(|m| now.saturating_sub(m.last_progress) > stall_ns)
        {
            break Exit::Failed(format!(
                "no HAL tick for {:.0} s (last tick {:?}): is the HAL running?",
                args.stall_timeout_s, m.last_tick
            ));
        }
        match (args.clock, side) {
            (ClockMode::Lockstep, _) => {
                let mut stepped = false;
                for m in &mut members {
                    stepped |= m.lockstep_turn(now)?;
                }
                // Wait only when no member had work: the tick event was
                // consumed once for all of them.
                if !stepped {
                    wait_event(&tick_listener, WAIT_SLICE);
                }
            }
            (ClockMode::Realtime, Side::Rtc) | (ClockMode::Realtime, Side::Hal) => {
                if !wait_event(&tick_listener, WAIT_SLICE) {
                    continue;
                }
                for m in &mut members {
                    m.realtime_rtc_turn()?;
                }
            }
            (ClockMode::Realtime, Side::Obc) => members[0].realtime_obc_turn()?,
        }
    };
    for m in &mut members {
        m.finish(args.clock);
    }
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

/// End-to-end latency of one HAL cycle (realtime): from the stamp of the state
/// the HAL published to the publication of the last RTC command computed from
/// it, as seen at the next release, when the HAL applies the commands.
///
/// `None` when a command the HAL has seen before did not answer that state in
/// time (it missed the cycle), or when no command came at all. The HAL does not
/// wake up to watch the commands arrive: an earlier version polled every 20 µs
/// at FIFO 80 and thereby preempted the very RTC loops it was timing (p50 296
/// µs), and a timed wait on the event overshot to the kernel tick (4 ms). The
/// commands' own publication stamps (CLOCK_MONOTONIC, shared by all processes)
/// give the same instant without disturbing the loops; the shared-memory hop
/// after publication is the one-way half of `perf/` IPC (a), about 1.5 µs.
fn commands_latency(bus: &Bus, commands: TopicSet, state_stamp_ns: u64) -> Option<u64> {
    let mut latest: Option<u64> = None;
    for topic in commands.iter() {
        let Some(header) = bus.header(topic) else {
            continue;
        };
        if header.input_stamp_ns != state_stamp_ns {
            return None;
        }
        let published = header.stamp_ns.saturating_sub(state_stamp_ns);
        latest = Some(latest.map_or(published, |l| l.max(published)));
    }
    latest
}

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
    let process = ProcessSetup::new(node.name(), args)?;
    let mut c = Common::new(node, TopicSet::EMPTY, &process)?;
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
    let mut previous_state_stamp: Option<u64> = None;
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
                if let Some(previous) = previous_state_stamp {
                    if let Some(latency) = commands_latency(&bus, command_topics, previous) {
                        c.stats.e2e.record(latency);
                    }
                }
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
        previous_state_stamp = Some(stamp.stamp_ns);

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

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::{ArmCmd, SteeringCmd, WheelCmd};

    fn answered<T: Sample>(input_stamp_ns: u64, stamp_ns: u64) -> Option<T> {
        let mut s = T::zeroed();
        s.header_mut().input_stamp_ns = input_stamp_ns;
        s.header_mut().stamp_ns = stamp_ns;
        Some(s)
    }

    const COMMANDS: [Topic; 3] = [Topic::steering_cmd, Topic::wheel_cmd, Topic::arm_cmd];

    #[test]
    fn the_cycle_latency_is_the_last_command_published_from_that_state() {
        let bus = Bus {
            steering_cmd: answered::<SteeringCmd>(1_000, 1_080),
            wheel_cmd: answered::<WheelCmd>(1_000, 1_250),
            arm_cmd: answered::<ArmCmd>(1_000, 1_170),
            ..Default::default()
        };
        assert_eq!(
            commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000),
            Some(250)
        );
    }

    #[test]
    fn a_command_from_an_older_state_means_the_cycle_was_missed() {
        let bus = Bus {
            steering_cmd: answered::<SteeringCmd>(1_000, 1_080),
            wheel_cmd: answered::<WheelCmd>(0, 300),
            ..Default::default()
        };
        assert_eq!(commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000), None);
    }

    #[test]
    fn commands_never_seen_are_not_waited_for() {
        let mut bus = Bus::default();
        assert_eq!(commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000), None);
        bus.steering_cmd = answered::<SteeringCmd>(1_000, 1_040);
        assert_eq!(
            commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000),
            Some(40)
        );
    }
}
