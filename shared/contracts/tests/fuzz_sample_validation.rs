//! Fuzzing the validation every sample passes when it crosses a process
//! boundary (issue 16, Build item 6): each bus sample type (and the
//! off-bus bogie sensor's, `etna/sensors/bogie`) with its
//! numbers replaced by hostile values (NaN as the recording writes it,
//! ±huge, denormal, out-of-range enums and counts). `validate` never
//! panics; a refusal names the type and a field of its schema; an accepted
//! sample holds only finite floats. `PROPTEST_CASES=N` for a longer run.

use etna_contracts::json_read::JsonValue;
use etna_contracts::{for_each_topic, BogieAngle, Sample};
use proptest::prelude::*;

/// A stream of hostile values, drawn by proptest.
struct Hostile<'a> {
    picks: &'a [(u8, u64)],
    next: usize,
}

impl Hostile<'_> {
    fn pick(&mut self) -> (u8, u64) {
        let p = self.picks[self.next % self.picks.len()];
        self.next += 1;
        p
    }
    fn float(&mut self) -> String {
        let (kind, bits) = self.pick();
        match kind % 8 {
            0 => "null".into(), // NaN / ±Inf, as recorded
            1 => format!("{:?}", f64::from_bits(bits))
                .replace("NaN", "0.0")
                .replace("inf", "1e308"),
            2 => "1e308".into(),
            3 => "-1e308".into(),
            4 => "5e-324".into(),
            5 => format!("{:?}", (bits % 2000) as f64 - 1000.0),
            _ => "0.0".into(),
        }
    }
    fn integer(&mut self) -> String {
        let (kind, bits) = self.pick();
        match kind % 4 {
            0 => bits.to_string(),
            1 => u32::MAX.to_string(),
            2 => (bits % 16).to_string(),
            _ => "0".into(),
        }
    }
}

/// The JSON of a zeroed sample (`shape`) with every number replaced.
fn fill(v: &JsonValue<'_>, h: &mut Hostile<'_>, out: &mut String) {
    match v {
        JsonValue::Number("0.0") => out.push_str(&h.float()),
        JsonValue::Number(_) => out.push_str(&h.integer()),
        JsonValue::Array(items) => {
            out.push('[');
            for (i, item) in items.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                fill(item, h, out);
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
                fill(item, h, out);
            }
            out.push('}');
        }
        JsonValue::String(s) => out.push_str(&format!("\"{s}\"")),
        other => out.push_str(&format!("{other:?}")),
    }
}

/// Checks one hostile sample of type `T`.
fn check<T: Sample>(picks: &[(u8, u64)]) -> Result<(), TestCaseError> {
    let zero = T::zeroed().to_json();
    let shape = JsonValue::parse(&zero).unwrap();
    let mut text = String::new();
    fill(&shape, &mut Hostile { picks, next: 0 }, &mut text);
    // An integer beyond the field's type is refused by the reader, naming it.
    let sample = match T::from_json(&text) {
        Ok(s) => s,
        Err(e) => {
            prop_assert!(!e.field.is_empty(), "{}: {e}", T::TYPE_NAME);
            return Ok(());
        }
    };
    let schema = T::json_schema().to_string();
    match sample.validate() {
        Err(e) => {
            prop_assert_eq!(e.type_name, T::TYPE_NAME);
            let last = e.field.rsplit('.').next().unwrap_or("");
            let last = last.split('[').next().unwrap_or("");
            prop_assert!(
                !last.is_empty() && schema.contains(&format!("\"{last}\"")),
                "{}: refusal names `{}`, not a field of the schema: {e}",
                T::TYPE_NAME,
                e.field
            );
        }
        Ok(()) => prop_assert!(
            sample.first_non_finite().is_none(),
            "{}: accepted with a non-finite float",
            T::TYPE_NAME
        ),
    }
    Ok(())
}

macro_rules! every_topic {
    ($( $field:ident : $ty:ty = $service:literal, $producer:ident; )*) => {
        proptest! {
            #![proptest_config(etna_fuzz_support::config())]

            #[test]
            fn a_hostile_sample_of_every_bus_type_is_refused_naming_its_field_or_is_finite(
                picks in proptest::collection::vec((any::<u8>(), any::<u64>()), 1..64)
            ) {
                $( check::<$ty>(&picks)?; )*
                // Not a bus topic, but validated where it crosses a
                // process boundary all the same (`etna/sensors/bogie`).
                check::<BogieAngle>(&picks)?;
            }
        }
    };
}

for_each_topic!(every_topic);
