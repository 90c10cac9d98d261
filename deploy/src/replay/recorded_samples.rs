//! The samples of a recording, decoded back into their bus types bit for
//! bit ([`etna_contracts::Sample::from_json`]), per topic in (tick, sequence)
//! order, and handed out tick by tick with the lockstep visibility rules.

use etna_contracts::{for_each_topic, Sample};
use etna_runtime::{Bus, Producer, SampleVisitor, Topic, TopicSet};
use etna_telemetry::mcap_reader::Recording;

macro_rules! define_recorded_samples {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        /// Every recorded bus sample, per topic.
        #[derive(Debug, Default)]
        pub struct RecordedSamples {
            $(
                #[doc = concat!("`", $service, "` in (tick, sequence) order.")]
                pub $field: Vec<$ty>,
            )*
        }

        impl RecordedSamples {
            /// Decodes the messages of `recording` on the bus topics in
            /// `topics`; a message that does not decode is refused with its
            /// topic, log time and field.
            pub fn decode(recording: &Recording, topics: TopicSet) -> Result<Self, String> {
                let mut out = Self::default();
                for m in &recording.messages {
                    let Some(topic) = Topic::from_service_name(&m.topic) else {
                        continue;
                    };
                    if !topics.contains(topic) {
                        continue;
                    }
                    let text = std::str::from_utf8(&m.payload).map_err(|e| {
                        format!("{} at log time {} ns: not UTF-8: {e}", m.topic, m.log_time_ns)
                    })?;
                    let fail = |e: etna_contracts::SampleError| {
                        format!("{} at log time {} ns: {e}", m.topic, m.log_time_ns)
                    };
                    match topic {
                        $( Topic::$field => out.$field.push(<$ty>::from_json(text).map_err(fail)?), )*
                    }
                }
                $(
                    out.$field.sort_by_key(|s| (s.header.tick, s.header.seq));
                )*
                Ok(out)
            }

            /// Number of samples on `topic`.
            pub fn count(&self, topic: Topic) -> usize {
                match topic {
                    $( Topic::$field => self.$field.len(), )*
                }
            }

            /// The tick of the newest sample on `topic`.
            pub fn last_tick(&self, topic: Topic) -> Option<u64> {
                match topic {
                    $( Topic::$field => self.$field.last().map(|s| s.header.tick), )*
                }
            }

            /// Hands every not yet delivered sample of a topic in `topics`
            /// published by `producer` at a tick ≤ `tick` to `visitor` and to
            /// every bus subscribed to its topic (newest wins), in topic order.
            pub fn deliver_until<V: SampleVisitor>(
                &self,
                cursors: &mut Cursors,
                tick: u64,
                producer: Producer,
                topics: TopicSet,
                buses: &mut [(TopicSet, &mut Bus)],
                visitor: &mut V,
            ) {
                $(
                    if Topic::$field.producer() == producer && topics.contains(Topic::$field) {
                        let cursor = &mut cursors.0[Topic::$field as usize];
                        while let Some(s) = self.$field.get(*cursor) {
                            if s.header.tick > tick {
                                break;
                            }
                            visitor.visit(Topic::$field, s);
                            for (subscribed, bus) in buses.iter_mut() {
                                if subscribed.contains(Topic::$field) {
                                    bus.$field = Some(*s);
                                }
                            }
                            *cursor += 1;
                        }
                    }
                )*
            }
        }
    };
}

for_each_topic!(define_recorded_samples);

/// How far each topic of a [`RecordedSamples`] has been delivered.
#[derive(Debug, Clone, Default)]
pub struct Cursors(pub [usize; 32]);

/// Keeps the JSON of every sample it visits, per topic in `topics`, with its
/// tick (what the comparison reads).
#[derive(Debug, Default)]
pub struct JsonCapture {
    topics: TopicSet,
    /// (topic, tick, JSON) in visiting order.
    pub samples: Vec<(Topic, u64, String)>,
}

impl JsonCapture {
    /// Captures the samples on `topics`.
    pub fn new(topics: TopicSet) -> Self {
        Self {
            topics,
            samples: Vec::new(),
        }
    }
}

impl SampleVisitor for JsonCapture {
    fn visit<T: Sample>(&mut self, topic: Topic, sample: &T) {
        if self.topics.contains(topic) {
            self.samples
                .push((topic, sample.header().tick, sample.to_json()));
        }
    }
}

/// Visits with both `a` and `b`.
pub struct Both<'a, A, B>(pub &'a mut A, pub &'a mut B);

impl<A: SampleVisitor, B: SampleVisitor> SampleVisitor for Both<'_, A, B> {
    fn visit<T: Sample>(&mut self, topic: Topic, sample: &T) {
        self.0.visit(topic, sample);
        self.1.visit(topic, sample);
    }
}
