//! The node host: runs one or more non-HAL [`Node`]s as a process on either
//! clock. It owns every iceoryx2 port, validates inputs, stamps and publishes
//! outputs, records timing and publishes diagnostics; the nodes only compute.
//! Each node subscribes to its declared inputs plus `platform_state` (which
//! carries the tick) and nothing else.

use crate::bus::{Bus, Outbox, Stamp, Topic, TopicSet};
use crate::cli::CommonArgs;
use crate::clock::{monotonic_ns, sleep_until_ns, ClockMode};
use crate::ipc::{self, Visibility};
use crate::lockstep::{is_due, next_due_tick, Acknowledger};
use crate::node::{Node, Side, StepContext};
use crate::process::{wait_event, Exit, HostedPorts, ProcessSetup, WAIT_SLICE};
use etna_contracts::services::HAL_TICK_EVENT;
use etna_contracts::{SourceId, TICK_NS};

/// What every node host subscribes to beside a node's declared inputs: the
/// platform state carries the tick. The in-process runner delivers it the same way.
pub const HOST_INPUTS: TopicSet = TopicSet::EMPTY.with(Topic::platform_state);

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
    c: HostedPorts,
    ack: Acknowledger,
    period: u64,
    bus: Bus,
    out: Outbox,
    last_tick: Option<u64>,
    last_progress: u64,
    next_release: u64,
}

impl<'a> Member<'a> {
    fn new(
        node: &'a mut dyn Node,
        process: &ProcessSetup,
        clock: ClockMode,
    ) -> Result<Self, String> {
        let c = HostedPorts::new(&*node, HOST_INPUTS, process.rt, clock)?;
        let period = node.period_ticks().max(1);
        let ack = Acknowledger::new(&c.node, node.source(), period)?;
        Ok(Self {
            node,
            c,
            ack,
            period,
            bus: Bus::default(),
            out: Outbox::default(),
            last_tick: None,
            last_progress: monotonic_ns(),
            next_release: monotonic_ns(),
        })
    }

    /// Lockstep: steps the node's next due tick if the HAL has published it.
    /// Returns whether it stepped.
    fn lockstep_turn(&mut self, now: u64) -> Result<bool, String> {
        let period = self.period;
        self.ack.hello_if_due(now)?;
        let due = next_due_tick(self.last_tick, period);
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
        self.ack.completed(due)?;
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
        members.push(Member::new(&mut **node, &process, args.clock)?);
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
