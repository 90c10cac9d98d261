//! Every bus sample reads back from its recorded JSON bit for bit
//! (`Sample::from_json` ∘ `Sample::write_json` = identity), which is what
//! makes a replay of a recording reproduce the recorded outputs exactly.

use etna_contracts::json_read::JsonValue;
use etna_contracts::{for_each_topic, BogieAngle, Diag, LockstepAck, Sample};

/// A xorshift stream of finite floats of every magnitude and small integers.
struct Values(u64);

impl Values {
    fn next_bits(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn float(&mut self) -> f64 {
        loop {
            let f = f64::from_bits(self.next_bits());
            if f.is_finite() {
                return f;
            }
        }
    }
}

/// Replaces every number of `v` (the JSON of a zeroed sample): `0.0` (a
/// float) by an arbitrary float, `0` (an integer) by a value below 200.
fn fill(v: &JsonValue<'_>, values: &mut Values, out: &mut String) {
    match v {
        JsonValue::Number("0.0") => out.push_str(&format!("{:?}", values.float())),
        JsonValue::Number(_) => out.push_str(&(values.next_bits() % 200).to_string()),
        JsonValue::Array(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                fill(item, values, out);
            }
            out.push(']');
        }
        JsonValue::Object(members) => {
            out.push('{');
            for (i, (k, item)) in members.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                out.push_str(&format!("\"{k}\":"));
                fill(item, values, out);
            }
            out.push('}');
        }
        JsonValue::String(s) => out.push_str(&format!("\"{s}x\"")),
        other => panic!("unexpected {other:?}"),
    }
}

fn round_trips<T: Sample>(seed: u64) {
    let zero = T::zeroed().to_json();
    let shape = JsonValue::parse(&zero).unwrap();
    let mut values = Values(seed);
    for _ in 0..50 {
        let mut text = String::new();
        fill(&shape, &mut values, &mut text);
        let sample =
            T::from_json(&text).unwrap_or_else(|e| panic!("{}: {e}\n{text}", T::TYPE_NAME));
        assert_eq!(sample.to_json(), text, "{}", T::TYPE_NAME);
    }
}

macro_rules! every_topic {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        #[test]
        fn every_bus_sample_reads_back_bit_for_bit() {
            let mut seed = 0x9E37_79B9_7F4A_7C15u64;
            $(
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                round_trips::<$ty>(seed | 1);
            )*
            round_trips::<Diag>(seed ^ 0x55);
            round_trips::<LockstepAck>(seed ^ 0xAA);
            // Off the bus (`etna/sensors/bogie`, only the HAL reads it),
            // a sample type all the same.
            round_trips::<BogieAngle>(seed ^ 0x33);
        }
    };
}

for_each_topic!(every_topic);

#[test]
fn a_damaged_sample_is_refused_naming_type_and_field() {
    let mut text = etna_contracts::Pose::zeroed().to_json();
    text = text.replacen("\"pose\":[0.0,0.0,0.0]", "\"pose\":[0.0,0.0]", 1);
    let e = etna_contracts::Pose::from_json(&text)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("etna.Pose.pose") && e.contains("expected 3 elements"),
        "{e}"
    );
    let e = etna_contracts::Pose::from_json("{\"header\":1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("not JSON"), "{e}");
    let e = etna_contracts::Pose::from_json("{}")
        .unwrap_err()
        .to_string();
    assert!(e.contains("header") && e.contains("missing"), "{e}");
}

#[test]
fn a_non_finite_value_recorded_as_null_reads_back_as_nan() {
    let mut pose = etna_contracts::Pose::zeroed();
    pose.pose[1] = f64::INFINITY;
    let back = etna_contracts::Pose::from_json(&pose.to_json()).unwrap();
    assert!(back.pose[1].is_nan());
}
