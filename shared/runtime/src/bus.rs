//! The data-flow bus: the newest sample of every topic, as one process (or
//! the in-process runner) sees it at a tick. Nodes read a [`Bus`] and write an
//! [`Outbox`]; the IPC shell and the in-process runner move samples between
//! them with the same rules, which is what makes a lockstep process-graph
//! run and an in-process run give identical results.

use etna_contracts::{flags, for_each_topic, Sample, SourceId, TICK_NS};

/// Who publishes a topic, which decides what a consumer at tick k may see.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Producer {
    /// Published by the HAL at tick k: visible to consumers at tick k.
    Hal,
    /// Published by a node at tick k: visible to consumers from tick k + 1.
    Node,
}

macro_rules! define_bus {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        /// Every topic of the bus.
        #[allow(non_camel_case_types)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum Topic {
            $(
                #[doc = concat!("`", $service, "`")]
                $field,
            )*
        }

        impl Topic {
            /// Every topic, in declaration order.
            pub const ALL: &'static [Topic] = &[$(Topic::$field),*];

            /// The iceoryx2 service name.
            pub fn service_name(self) -> &'static str {
                match self { $(Topic::$field => $service,)* }
            }

            /// Field name of the topic in [`Bus`].
            pub fn field_name(self) -> &'static str {
                match self { $(Topic::$field => stringify!($field),)* }
            }

            /// Schema name of the sample type.
            pub fn type_name(self) -> &'static str {
                match self { $(Topic::$field => <$ty as Sample>::TYPE_NAME,)* }
            }

            /// JSON schema of the sample type.
            pub fn json_schema(self) -> serde_json::Value {
                match self { $(Topic::$field => <$ty as Sample>::json_schema(),)* }
            }

            /// Who publishes it.
            pub fn producer(self) -> Producer {
                match self { $(Topic::$field => Producer::$producer,)* }
            }

            /// The topic with service name `name`.
            pub fn from_service_name(name: &str) -> Option<Topic> {
                Topic::ALL.iter().copied().find(|t| t.service_name() == name)
            }
        }

        /// The newest sample of every topic (None until the first one arrived).
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct Bus {
            $(
                #[doc = concat!("Newest `", $service, "`.")]
                pub $field: Option<$ty>,
            )*
        }

        /// What a node publishes in one step (None = nothing on that topic).
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct Outbox {
            $(
                #[doc = concat!("Output on `", $service, "`.")]
                pub $field: Option<$ty>,
            )*
        }

        impl Outbox {
            /// Clears every output.
            pub fn clear(&mut self) {
                $( self.$field = None; )*
            }

            /// Topics with an output in this step.
            pub fn topics(&self) -> TopicSet {
                let mut set = TopicSet::EMPTY;
                $( if self.$field.is_some() { set = set.with(Topic::$field); } )*
                set
            }

            /// Fills the header of every output (sequence, stamps, tick, source)
            /// the same way in every composition; `sequences` holds the
            /// per-topic publisher sequence counters of the producing node.
            pub fn stamp(&mut self, stamp: &Stamp, sequences: &mut Sequences) {
                $(
                    if let Some(s) = self.$field.as_mut() {
                        sequences.0[Topic::$field as usize] += 1;
                        stamp.apply(s.header_mut(), sequences.0[Topic::$field as usize]);
                    }
                )*
            }

            /// Hands every output to `visitor`, in topic declaration order.
            pub fn visit<V: SampleVisitor>(&self, visitor: &mut V) {
                $( if let Some(s) = self.$field.as_ref() { visitor.visit(Topic::$field, s); } )*
            }

            /// Moves every output into `bus` (newest wins).
            pub fn merge_into(&mut self, bus: &mut Bus) {
                $( if let Some(s) = self.$field.take() { bus.$field = Some(s); } )*
            }
        }

        impl Bus {
            /// Header of the newest sample on `topic`.
            pub fn header(&self, topic: Topic) -> Option<&etna_contracts::Header> {
                match topic { $(Topic::$field => self.$field.as_ref().map(|s| s.header()),)* }
            }
        }
    };
}

for_each_topic!(define_bus);

/// Receives samples of any topic (recording, inspection).
pub trait SampleVisitor {
    /// Called once per sample.
    fn visit<T: Sample>(&mut self, topic: Topic, sample: &T);
}

/// A set of topics (bit set over [`Topic`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TopicSet(u32);

impl TopicSet {
    /// No topic.
    pub const EMPTY: TopicSet = TopicSet(0);

    /// The set of `topics`.
    pub fn of(topics: &[Topic]) -> Self {
        topics.iter().fold(Self::EMPTY, |s, t| s.with(*t))
    }

    /// Every topic.
    pub fn all() -> Self {
        Self::of(Topic::ALL)
    }

    /// This set plus `topic`.
    pub const fn with(self, topic: Topic) -> Self {
        TopicSet(self.0 | (1 << topic as u32))
    }

    /// `true` if `topic` is in the set.
    pub fn contains(self, topic: Topic) -> bool {
        self.0 & (1 << topic as u32) != 0
    }

    /// The topics in the set, in declaration order.
    pub fn iter(self) -> impl Iterator<Item = Topic> {
        Topic::ALL
            .iter()
            .copied()
            .filter(move |t| self.contains(*t))
    }

    /// `true` if no topic is in the set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
}

/// Per-topic publisher sequence counters of one node.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Sequences(pub [u64; 32]);

/// How the outputs of one step are stamped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// The tick of the step.
    pub tick: u64,
    /// Stamp in ns: simulated (tick × 1 ms) in lockstep, CLOCK_MONOTONIC in realtime.
    pub stamp_ns: u64,
    /// Stamp of the newest HAL platform state the step used (0 if none).
    pub input_stamp_ns: u64,
    /// The producing process.
    pub source: SourceId,
    /// Flags every output gets in addition to its own (SIMULATED, LOCKSTEP).
    pub extra_flags: u32,
}

impl Stamp {
    /// Stamp for a lockstep step at `tick`.
    pub fn lockstep(tick: u64, source: SourceId, bus: &Bus) -> Self {
        Self {
            tick,
            stamp_ns: tick * TICK_NS,
            input_stamp_ns: bus.platform_state.map(|s| s.header.stamp_ns).unwrap_or(0),
            source,
            extra_flags: flags::LOCKSTEP,
        }
    }

    /// Fills `header` as [`Outbox::stamp`] does for every output, with
    /// publisher sequence number `seq` (for sample types outside the bus).
    pub fn apply(&self, header: &mut etna_contracts::Header, seq: u64) {
        header.seq = seq;
        header.tick = self.tick;
        header.stamp_ns = self.stamp_ns;
        if header.input_stamp_ns == 0 {
            header.input_stamp_ns = self.input_stamp_ns;
        }
        header.source_id = self.source as u32;
        header.flags |= self.extra_flags;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::VelocityCmd;

    #[test]
    fn topic_names_are_unique_and_resolvable() {
        for t in Topic::ALL {
            assert_eq!(Topic::from_service_name(t.service_name()), Some(*t));
        }
        assert!(Topic::ALL.len() <= 32, "TopicSet is a u32");
    }

    #[test]
    fn stamping_numbers_each_topic_separately() {
        let mut seqs = Sequences::default();
        let bus = Bus::default();
        let stamp = Stamp::lockstep(7, SourceId::Lbmpc, &bus);
        for expected in 1..=3 {
            let mut out = Outbox {
                velocity_cmd: Some(VelocityCmd::default()),
                ..Default::default()
            };
            out.stamp(&stamp, &mut seqs);
            let h = out.velocity_cmd.unwrap().header;
            assert_eq!(h.seq, expected);
            assert_eq!(h.tick, 7);
            assert_eq!(h.stamp_ns, 7 * TICK_NS);
            assert_eq!(h.source_id, SourceId::Lbmpc as u32);
            assert!(h.flags & flags::LOCKSTEP != 0);
        }
        assert_eq!(seqs.0[Topic::pose as usize], 0);
    }

    #[test]
    fn merge_moves_outputs_into_the_bus() {
        let mut bus = Bus::default();
        let mut out = Outbox {
            velocity_cmd: Some(VelocityCmd {
                velocity: [0.3, 0.0, 0.1],
                ..Default::default()
            }),
            ..Default::default()
        };
        assert_eq!(out.topics(), TopicSet::of(&[Topic::velocity_cmd]));
        out.merge_into(&mut bus);
        assert_eq!(bus.velocity_cmd.unwrap().velocity, [0.3, 0.0, 0.1]);
        assert!(out.velocity_cmd.is_none());
    }
}
