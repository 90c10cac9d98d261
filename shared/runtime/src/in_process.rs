//! The in-process runner: the HAL node and the other nodes composed in one
//! process on lockstep time, as fast as the machine allows, with exactly the
//! process graph's rules:
//!
//! - HAL samples of tick k are visible at k, node samples from k + 1
//!   ([`crate::lockstep`]);
//! - a node is stepped at the ticks it is due ([`is_due`]);
//! - every node has its own [`Bus`] and receives only the topics it declares
//!   plus `platform_state` ([`HOST_INPUTS`]), as a node host subscribes; the
//!   HAL receives only the topics it declares;
//! - outputs are stamped as the hosts stamp them (the HAL without an input stamp).
//!
//! Every output is also handed to a [`SampleVisitor`] (the recording), in
//! the order HAL first, then the nodes in the given order.

use crate::bus::{Bus, Outbox, SampleVisitor, Sequences, Stamp, TopicSet};
use crate::clock::ClockMode;
use crate::lockstep::is_due;
use crate::node::{Node, StepContext};
use crate::node_host::HOST_INPUTS;
use etna_contracts::{for_each_topic, TICK_NS};

macro_rules! define_deliver {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        /// Copies every output of `out` on a topic in `topics` into `bus` (newest wins).
        fn deliver(out: &Outbox, topics: TopicSet, bus: &mut Bus) {
            $(
                if let Some(s) = out.$field {
                    if topics.contains(crate::bus::Topic::$field) {
                        bus.$field = Some(s);
                    }
                }
            )*
        }
    };
}

for_each_topic!(define_deliver);

/// One node of the composition with what its host would own.
struct Hosted<'a> {
    node: &'a mut dyn Node,
    /// The topics its host subscribes to.
    subscribed: TopicSet,
    bus: Bus,
    out: Outbox,
    sequences: Sequences,
}

impl<'a> Hosted<'a> {
    fn new(node: &'a mut dyn Node, extra_inputs: TopicSet) -> Self {
        let mut subscribed = node.inputs();
        for t in extra_inputs.iter() {
            subscribed = subscribed.with(t);
        }
        Self {
            node,
            subscribed,
            bus: Bus::default(),
            out: Outbox::default(),
            sequences: Sequences::default(),
        }
    }
}

/// A HAL and its nodes composed in one process (see the module docs).
pub struct InProcessGraph<'a> {
    hal: Hosted<'a>,
    nodes: Vec<Hosted<'a>>,
}

impl<'a> InProcessGraph<'a> {
    /// The HAL (clock master) and the nodes, stepped in the given order.
    pub fn new(hal: &'a mut dyn Node, nodes: Vec<&'a mut dyn Node>) -> Self {
        Self {
            hal: Hosted::new(hal, TopicSet::EMPTY),
            nodes: nodes
                .into_iter()
                .map(|n| Hosted::new(n, HOST_INPUTS))
                .collect(),
        }
    }

    /// Runs ticks `0..=ticks`, or until the HAL has finished; `after_tick` is
    /// called after every tick with the sink (e.g. to check it for write
    /// errors) and stops the run with its error.
    pub fn run<V: SampleVisitor>(
        &mut self,
        ticks: u64,
        sink: &mut V,
        mut after_tick: impl FnMut(&mut V) -> Result<(), String>,
    ) -> Result<(), String> {
        for tick in 0..=ticks {
            self.step(tick, sink);
            after_tick(sink)?;
            if self.hal.node.finished() {
                break;
            }
        }
        Ok(())
    }

    /// One tick: the HAL steps and its outputs are delivered at once; then
    /// every due node steps on its own bus; then the nodes' outputs are
    /// delivered, visible from the next tick.
    pub fn step<V: SampleVisitor>(&mut self, tick: u64, sink: &mut V) {
        let ctx = StepContext {
            tick,
            now_ns: tick * TICK_NS,
            clock: ClockMode::Lockstep,
        };
        let hal = &mut self.hal;
        hal.node.step(&ctx, &hal.bus, &mut hal.out);
        let stamp = Stamp {
            input_stamp_ns: 0,
            ..Stamp::lockstep(tick, hal.node.source(), &hal.bus)
        };
        hal.out.stamp(&stamp, &mut hal.sequences);
        let mut out = std::mem::take(&mut hal.out);
        out.visit(sink);
        Self::publish(&mut out, &mut self.hal, &mut self.nodes);
        self.hal.out = out;

        for n in self.nodes.iter_mut() {
            if is_due(tick, n.node.period_ticks()) {
                n.node.step(&ctx, &n.bus, &mut n.out);
                let stamp = Stamp::lockstep(tick, n.node.source(), &n.bus);
                n.out.stamp(&stamp, &mut n.sequences);
            }
        }
        for i in 0..self.nodes.len() {
            let mut out = std::mem::take(&mut self.nodes[i].out);
            out.visit(sink);
            Self::publish(&mut out, &mut self.hal, &mut self.nodes);
            // Hand the (now empty) outbox back so that its storage is reused.
            self.nodes[i].out = out;
        }
    }

    /// `true` once the HAL has finished its run.
    pub fn finished(&self) -> bool {
        self.hal.node.finished()
    }

    /// Delivers `out` to every member subscribed to its topics, then clears it.
    fn publish(out: &mut Outbox, hal: &mut Hosted<'_>, nodes: &mut [Hosted<'_>]) {
        deliver(out, hal.subscribed, &mut hal.bus);
        for n in nodes.iter_mut() {
            deliver(out, n.subscribed, &mut n.bus);
        }
        out.clear();
    }
}
