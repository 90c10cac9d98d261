//! The replay's lockstep loop: the chosen nodes step on the recorded inputs
//! with the rules of [`etna_runtime::in_process`] — a recorded HAL sample of
//! tick k is visible at k, a node sample of tick k (recorded or replayed)
//! from k + 1; a node is stepped at the ticks it is due, on its own bus
//! holding only the topics it declares plus `platform_state`; its outputs
//! are stamped as its host stamps them. So unchanged nodes on the inputs
//! they saw produce the outputs they produced.

use super::recorded_samples::{Cursors, RecordedSamples};
use etna_contracts::TICK_NS;
use etna_runtime::node_host::HOST_INPUTS;
use etna_runtime::{
    is_due, Bus, ClockMode, Node, Outbox, Producer, SampleVisitor, Sequences, Stamp, StepContext,
    Topic, TopicSet,
};

/// A replayed node with what its host would own.
pub struct ReplayedNode {
    node: Box<dyn Node>,
    subscribed: TopicSet,
    bus: Bus,
    out: Outbox,
    sequences: Sequences,
}

impl ReplayedNode {
    /// Hosts `node`: it receives its declared inputs plus `platform_state`.
    pub fn new(node: Box<dyn Node>) -> Self {
        let mut subscribed = node.inputs();
        for t in HOST_INPUTS.iter() {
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

    /// The topics it receives.
    pub fn subscribed(&self) -> TopicSet {
        self.subscribed
    }

    /// The hosted node.
    pub fn node(&self) -> &dyn Node {
        &*self.node
    }
}

macro_rules! define_deliver {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        /// Copies every output of `out` into the bus of every node subscribed to it.
        fn deliver(out: &Outbox, nodes: &mut [ReplayedNode]) {
            $(
                if let Some(s) = out.$field {
                    for n in nodes.iter_mut() {
                        if n.subscribed.contains(Topic::$field) {
                            n.bus.$field = Some(s);
                        }
                    }
                }
            )*
        }
    };
}

etna_contracts::for_each_topic!(define_deliver);

/// Runs ticks `0..=last_tick`: the recorded samples on `recorded_topics`
/// are delivered to the nodes (and handed to `sink`), the nodes step, their
/// outputs go to `sink` and to each other.
pub fn run<V: SampleVisitor>(
    recorded: &RecordedSamples,
    recorded_topics: TopicSet,
    nodes: &mut [ReplayedNode],
    last_tick: u64,
    sink: &mut V,
    mut after_tick: impl FnMut(u64, &mut V) -> Result<(), String>,
) -> Result<(), String> {
    let mut cursors = Cursors::default();
    for tick in 0..=last_tick {
        deliver_recorded(
            recorded,
            &mut cursors,
            tick,
            Producer::Hal,
            recorded_topics,
            nodes,
            sink,
        );
        let ctx = StepContext {
            tick,
            now_ns: tick * TICK_NS,
            clock: ClockMode::Lockstep,
        };
        for n in nodes.iter_mut() {
            if is_due(tick, n.node.period_ticks()) {
                n.node.step(&ctx, &n.bus, &mut n.out);
                let stamp = Stamp::lockstep(tick, n.node.source(), &n.bus);
                n.out.stamp(&stamp, &mut n.sequences);
            }
        }
        for i in 0..nodes.len() {
            let mut out = std::mem::take(&mut nodes[i].out);
            out.visit(sink);
            deliver(&out, nodes);
            out.clear();
            nodes[i].out = out;
        }
        deliver_recorded(
            recorded,
            &mut cursors,
            tick,
            Producer::Node,
            recorded_topics,
            nodes,
            sink,
        );
        after_tick(tick, sink)?;
    }
    Ok(())
}

fn deliver_recorded<V: SampleVisitor>(
    recorded: &RecordedSamples,
    cursors: &mut Cursors,
    tick: u64,
    producer: Producer,
    topics: TopicSet,
    nodes: &mut [ReplayedNode],
    sink: &mut V,
) {
    let mut buses: Vec<(TopicSet, &mut Bus)> = nodes
        .iter_mut()
        .map(|n| (n.subscribed, &mut n.bus))
        .collect();
    recorded.deliver_until(cursors, tick, producer, topics, &mut buses, sink);
}
