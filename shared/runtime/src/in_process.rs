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
//! - outputs are stamped as the hosts stamp them (the HAL without an input stamp);
//! - a command reaches its consumers only from its service's producer: here,
//!   without iceoryx2 publishers, by the source in its header
//!   ([`etna_contracts::services::command_producers`]).
//!
//! Every output is also handed to a [`SampleVisitor`] (the recording), in
//! the order HAL first, then the nodes in the given order.

use crate::bus::{Bus, Outbox, SampleVisitor, Sequences, Stamp, Topic, TopicSet};
use crate::clock::ClockMode;
use crate::ipc::Sources;
use crate::lockstep::is_due;
use crate::node::{Node, StepContext};
use crate::node_host::HOST_INPUTS;
use etna_contracts::{for_each_topic, Sample, TICK_NS};

/// Per topic, the sources its consumers accept: the contract's producers
/// ([`etna_contracts::services::command_producers`]); in process there is no graph to narrow them.
type Producers = [Sources; 32];

fn producers() -> Producers {
    let mut p = [Sources::ANY; 32];
    for t in Topic::ALL {
        p[*t as usize] = Sources::for_service(t.service_name(), None)
            .expect("the contract's producers are accepted");
    }
    p
}

macro_rules! define_deliver {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        /// Copies every output of `out` on a topic in `topics` into `bus`
        /// (newest wins), but a command whose header names a source that
        /// does not produce its service ([`etna_contracts::services::command_producers`]): that one is
        /// dropped and counted in `foreign`, as a process' input port does.
        fn deliver(out: &Outbox, topics: TopicSet, producers: &Producers, bus: &mut Bus, foreign: &mut u64) {
            $(
                if let Some(s) = out.$field {
                    if topics.contains(Topic::$field) {
                        if producers[Topic::$field as usize].accepts(Sample::header(&s).source_id) {
                            bus.$field = Some(s);
                        } else {
                            *foreign += 1;
                        }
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
    producers: Producers,
    foreign: u64,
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
            producers: producers(),
            foreign: 0,
        }
    }

    /// Commands dropped because their source does not produce their service
    /// (one count per consumer that would have received it).
    pub fn foreign_samples(&self) -> u64 {
        self.foreign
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
        self.publish(&mut out);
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
            self.publish(&mut out);
            // Hand the (now empty) outbox back so that its storage is reused.
            self.nodes[i].out = out;
        }
    }

    /// `true` once the HAL has finished its run.
    pub fn finished(&self) -> bool {
        self.hal.node.finished()
    }

    /// Delivers `out` to every member subscribed to its topics, then clears it.
    fn publish(&mut self, out: &mut Outbox) {
        let (p, f) = (&self.producers, &mut self.foreign);
        deliver(out, self.hal.subscribed, p, &mut self.hal.bus, f);
        for n in self.nodes.iter_mut() {
            deliver(out, n.subscribed, p, &mut n.bus, f);
        }
        out.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::Side;
    use etna_contracts::{SourceId, WheelCmd};

    /// A HAL that records the wheel speed command it sees at each tick.
    struct Hal {
        seen: Vec<Option<f64>>,
    }

    impl Node for Hal {
        fn name(&self) -> &'static str {
            "toy_hal"
        }
        fn source(&self) -> SourceId {
            SourceId::Hal
        }
        fn side(&self) -> Side {
            Side::Hal
        }
        fn inputs(&self) -> TopicSet {
            TopicSet::of(&[Topic::wheel_cmd])
        }
        fn outputs(&self) -> TopicSet {
            TopicSet::EMPTY
        }
        fn period_ticks(&self) -> u64 {
            1
        }
        fn step(&mut self, _ctx: &StepContext, bus: &Bus, _out: &mut Outbox) {
            self.seen.push(bus.wheel_cmd.map(|c| c.speed[0]));
        }
    }

    /// Publishes a wheel command of speed `speed` as `source`.
    struct Commander {
        source: SourceId,
        speed: f64,
    }

    impl Node for Commander {
        fn name(&self) -> &'static str {
            "toy_commander"
        }
        fn source(&self) -> SourceId {
            self.source
        }
        fn side(&self) -> Side {
            Side::Rtc
        }
        fn inputs(&self) -> TopicSet {
            TopicSet::EMPTY
        }
        fn outputs(&self) -> TopicSet {
            TopicSet::of(&[Topic::wheel_cmd])
        }
        fn period_ticks(&self) -> u64 {
            1
        }
        fn step(&mut self, _ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
            let mut c = WheelCmd::zeroed();
            c.speed = [self.speed; etna_contracts::N_WHEELS];
            out.wheel_cmd = Some(c);
        }
    }

    struct Discard;
    impl SampleVisitor for Discard {
        fn visit<T: Sample>(&mut self, _topic: Topic, _sample: &T) {}
    }

    #[test]
    fn in_process_a_command_reaches_its_consumer_only_from_its_producer() {
        let mut hal = Hal { seen: Vec::new() };
        let mut producer = Commander {
            source: SourceId::WheelTorqueInterface,
            speed: 1.0,
        };
        // Stepped after the producer: without the rule its command would win.
        let mut other = Commander {
            source: SourceId::Planner,
            speed: 9.0,
        };
        let mut graph = InProcessGraph::new(&mut hal, vec![&mut producer, &mut other]);
        for tick in 0..3 {
            graph.step(tick, &mut Discard);
        }
        assert_eq!(graph.foreign_samples(), 3);
        drop(graph);
        assert_eq!(hal.seen, [None, Some(1.0), Some(1.0)]);
    }
}
