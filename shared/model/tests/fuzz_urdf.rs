//! Fuzzing the URDF reader (issue 16, Build item 6): mutations of the
//! shipped Jaco2 description and the test arm (elements dropped or
//! repeated, attribute values replaced by hostile ones, the document cut)
//! never panic it; a refusal names the file and the element or line; an
//! accepted model has finite, positive masses. `PROPTEST_CASES=N` for a
//! longer run.

use etna_model::arm::ArmModel;
use proptest::prelude::*;
use std::path::Path;

fn shipped_urdfs() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    [
        root.join("../../config/robots/j2n6s300.urdf"),
        root.join("tests/urdf/ur_style_massless_links.urdf"),
    ]
    .iter()
    .map(|p| std::fs::read_to_string(p).unwrap())
    .collect()
}

/// URDF attributes are `name="value"`: replace one value by a hostile token.
fn hostile_attribute(text: &str, at: usize, token: &str) -> String {
    let quotes: Vec<usize> = text.match_indices('"').map(|(i, _)| i).collect();
    if quotes.len() < 2 {
        return text.to_string();
    }
    let k = (at % (quotes.len() / 2)) * 2;
    format!("{}{}{}", &text[..=quotes[k]], token, &text[quotes[k + 1]..])
}

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn a_mutated_urdf_is_refused_naming_where_or_builds_a_finite_model(
        text in proptest::sample::select(shipped_urdfs()).prop_flat_map(|u| prop_oneof![
            etna_fuzz_support::mutated_text(&u).boxed(),
            (any::<usize>(), proptest::sample::select(etna_fuzz_support::HOSTILE_TOKENS))
                .prop_map(move |(at, token)| hostile_attribute(&u, at, token))
                .boxed(),
        ])
    ) {
        match ArmModel::from_urdf_str(Path::new("fuzzed.urdf"), &text, None) {
            Err(e) => etna_fuzz_support::assert_names_where_or_whole_file(
                &e.to_string(),
                "fuzzed.urdf",
                &["not a valid URDF document"],
            ),
            Ok(model) => {
                prop_assert!(model.nq() >= 1);
                let m = model.moving_mass();
                prop_assert!(m.is_finite() && m >= 0.0, "mass {m}");
            }
        }
    }
}
