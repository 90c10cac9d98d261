//! Replayed against recorded outputs, per output topic: samples compared
//! (matched by tick), how many are identical (the whole JSON, header
//! included, which is bit identity of every float), and per field the
//! largest absolute difference, the RMS difference and the number of samples
//! in which it differs, plus the first tick at which anything differs.

use etna_contracts::json_read::{number, JsonValue};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The differences of one field (top-level member of the sample, `header`
/// included) over every compared sample; arrays pool their elements.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldDifference {
    /// Field name.
    pub field: String,
    /// Samples in which any element of the field differs.
    pub differing_samples: usize,
    /// Largest |replayed − recorded| (∞ where exactly one is non-finite).
    pub max_abs: f64,
    /// √(mean of (replayed − recorded)²) over every element and sample.
    pub rms: f64,
}

/// One output topic.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TopicComparison {
    /// Service name.
    pub topic: String,
    /// Samples in the source recording.
    pub recorded: usize,
    /// Samples the replay produced.
    pub replayed: usize,
    /// Ticks with a sample in both.
    pub compared: usize,
    /// Compared samples whose JSON is identical.
    pub identical: usize,
    /// The first tick with a differing sample, or a sample in only one of them.
    pub first_differing_tick: Option<u64>,
    /// Fields with differences (every field when all are identical: zeros).
    pub fields: Vec<FieldDifference>,
}

impl TopicComparison {
    /// `true` if both hold the same samples, all identical.
    pub fn all_identical(&self) -> bool {
        self.recorded == self.replayed
            && self.compared == self.recorded
            && self.identical == self.compared
    }
}

/// Every output topic of the replayed nodes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Comparison {
    /// The recording replayed.
    pub recording: String,
    /// The replayed nodes.
    pub nodes: Vec<String>,
    /// Per output topic, in topic order.
    pub topics: Vec<TopicComparison>,
}

impl Comparison {
    /// `true` if every output topic is identical.
    pub fn all_identical(&self) -> bool {
        self.topics.iter().all(TopicComparison::all_identical)
    }

    /// `comparison.md`.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "# Replay of `{}`\n", self.recording);
        let _ = writeln!(
            s,
            "Nodes replayed: {}. Verdict: **{}**.\n",
            self.nodes.join(", "),
            if self.all_identical() {
                "every output identical to the recording (bit for bit)"
            } else {
                "outputs differ from the recording"
            }
        );
        let _ = writeln!(
            s,
            "| topic | recorded | replayed | compared | identical | first differing tick |"
        );
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
        for t in &self.topics {
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} |",
                t.topic,
                t.recorded,
                t.replayed,
                t.compared,
                t.identical,
                t.first_differing_tick
                    .map_or("–".to_string(), |k| k.to_string())
            );
        }
        for t in &self.topics {
            let _ = writeln!(s, "\n## `{}`\n", t.topic);
            let _ = writeln!(
                s,
                "| field | differing samples | max abs difference | RMS |"
            );
            let _ = writeln!(s, "|---|---:|---:|---:|");
            for f in &t.fields {
                let _ = writeln!(
                    s,
                    "| `{}` | {} | {:.6e} | {:.6e} |",
                    f.field, f.differing_samples, f.max_abs, f.rms
                );
            }
        }
        s
    }
}

#[derive(Default)]
struct Accumulator {
    differing_samples: usize,
    max_abs: f64,
    sum_sq: f64,
    elements: usize,
}

fn flatten(v: &JsonValue<'_>, out: &mut Vec<f64>) {
    match v {
        JsonValue::Number(_) => out.push(number::<f64>(v).unwrap_or(f64::NAN)),
        JsonValue::Null => out.push(f64::NAN),
        JsonValue::Bool(b) => out.push(f64::from(u8::from(*b))),
        JsonValue::Array(items) => items.iter().for_each(|i| flatten(i, out)),
        JsonValue::Object(members) => members.iter().for_each(|(_, i)| flatten(i, out)),
        JsonValue::String(_) => out.push(0.0),
    }
}

/// Compares the samples of one topic, each given as (tick, JSON).
pub fn compare_topic(
    topic: &str,
    recorded: &[(u64, &str)],
    replayed: &[(u64, &str)],
) -> TopicComparison {
    let by_tick = |s: &[(u64, &str)]| -> BTreeMap<u64, String> {
        // The newest sample of a tick counts, as on the bus.
        s.iter().map(|(k, j)| (*k, j.to_string())).collect()
    };
    let rec = by_tick(recorded);
    let rep = by_tick(replayed);
    let mut fields: BTreeMap<String, (usize, Accumulator)> = BTreeMap::new();
    let mut compared = 0;
    let mut identical = 0;
    let mut first_differing_tick: Option<u64> = None;
    let mut note = |k: u64| {
        if first_differing_tick.is_none_or(|f| k < f) {
            first_differing_tick = Some(k);
        }
    };
    for k in rec.keys().chain(rep.keys()) {
        if !(rec.contains_key(k) && rep.contains_key(k)) {
            note(*k);
        }
    }
    let (mut a_values, mut b_values) = (Vec::new(), Vec::new());
    for (k, a_text) in &rec {
        let Some(b_text) = rep.get(k) else { continue };
        compared += 1;
        if a_text == b_text {
            identical += 1;
        } else {
            note(*k);
        }
        let (Ok(a), Ok(b)) = (JsonValue::parse(a_text), JsonValue::parse(b_text)) else {
            continue;
        };
        let (JsonValue::Object(am), JsonValue::Object(_)) = (&a, &b) else {
            continue;
        };
        for (order, (name, av)) in am.iter().enumerate() {
            let Some(bv) = b.get(name) else { continue };
            a_values.clear();
            b_values.clear();
            flatten(av, &mut a_values);
            flatten(bv, &mut b_values);
            let (_, acc) = fields
                .entry(name.clone())
                .or_insert((order, Accumulator::default()));
            let mut differs = a_values.len() != b_values.len();
            for (x, y) in a_values.iter().zip(&b_values) {
                if x.to_bits() != y.to_bits() {
                    differs = true;
                }
                let d = match (x.is_finite(), y.is_finite()) {
                    (true, true) => y - x,
                    (false, false) => 0.0,
                    _ => f64::INFINITY,
                };
                acc.max_abs = acc.max_abs.max(d.abs());
                acc.sum_sq += d * d;
                acc.elements += 1;
            }
            acc.differing_samples += usize::from(differs);
        }
    }
    let mut fields: Vec<(usize, FieldDifference)> = fields
        .into_iter()
        .map(|(field, (order, acc))| {
            (
                order,
                FieldDifference {
                    field,
                    differing_samples: acc.differing_samples,
                    max_abs: acc.max_abs,
                    rms: if acc.elements > 0 {
                        (acc.sum_sq / acc.elements as f64).sqrt()
                    } else {
                        0.0
                    },
                },
            )
        })
        .collect();
    fields.sort_by_key(|(order, _)| *order);
    TopicComparison {
        topic: topic.to_string(),
        recorded: recorded.len(),
        replayed: replayed.len(),
        compared,
        identical,
        first_differing_tick,
        fields: fields.into_iter().map(|(_, f)| f).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identical_samples_compare_identical_with_zero_differences() {
        let a = [
            (0, r#"{"header":{"tick":0},"v":[1.0,2.0]}"#),
            (10, r#"{"header":{"tick":10},"v":[3.0,4.0]}"#),
        ];
        let c = compare_topic("t", &a, &a);
        assert!(c.all_identical());
        assert_eq!(
            (c.compared, c.identical, c.first_differing_tick),
            (2, 2, None)
        );
        assert_eq!(c.fields[1].field, "v");
        assert_eq!(c.fields[1].max_abs, 0.0);
    }

    #[test]
    fn differences_give_max_rms_and_the_first_tick() {
        let rec = [
            (0, r#"{"header":{"tick":0},"v":[1.0,2.0]}"#),
            (10, r#"{"header":{"tick":10},"v":[3.0,4.0]}"#),
            (20, r#"{"header":{"tick":20},"v":[3.0,4.0]}"#),
        ];
        let rep = [
            (0, r#"{"header":{"tick":0},"v":[1.0,2.0]}"#),
            (10, r#"{"header":{"tick":10},"v":[3.0,1.0]}"#),
        ];
        let c = compare_topic("t", &rec, &rep);
        assert!(!c.all_identical());
        assert_eq!((c.compared, c.identical), (2, 1));
        assert_eq!(c.first_differing_tick, Some(10));
        let v = &c.fields[1];
        assert_eq!(v.differing_samples, 1);
        assert_eq!(v.max_abs, 3.0);
        // Elements: 0, 0, 0, −3 → RMS = √(9/4).
        assert!((v.rms - 1.5).abs() < 1e-15);
        assert_eq!(c.fields[0].differing_samples, 0);
    }

    #[test]
    fn a_sample_in_only_one_of_them_is_a_difference() {
        let rec = [(5, r#"{"header":{"tick":5}}"#)];
        let c = compare_topic("t", &rec, &[]);
        assert!(!c.all_identical());
        assert_eq!(c.first_differing_tick, Some(5));
        assert_eq!(c.compared, 0);
    }
}
