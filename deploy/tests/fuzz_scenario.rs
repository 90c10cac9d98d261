//! Fuzzing the scenario files (issue 16, Build item 6): mutations of every
//! shipped scenario, through the scenario parser and then every node that
//! configures itself from it (the HAL with its terrain, the RTC loops, the
//! OBC services). Nothing panics; each refusal names the file and the line
//! or key. `PROPTEST_CASES=N` for a longer run.

use etna_deploy::sim;
use etna_scenario::Scenario;
use proptest::prelude::*;
use std::path::Path;

fn scenario_dir() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn a_mutated_scenario_configures_every_node_or_is_refused_naming_where(
        text in proptest::sample::select(etna_fuzz_support::shipped_files(&scenario_dir(), "toml", u64::MAX))
            .prop_flat_map(|s| etna_fuzz_support::mutated_text(&s))
    ) {
        // Next to the shipped ones: relative terrain and trajectory paths resolve.
        let path = scenario_dir().join("fuzzed.toml");
        match Scenario::parse(&path, &text) {
            Err(e) => etna_fuzz_support::assert_names_where(&e.to_string(), "fuzzed.toml"),
            Ok(scenario) => {
                for name in sim::NODE_NAMES.iter().chain(["hal_sim"].iter()) {
                    let built = sim::build_node(name, &scenario).expect("a node of etna");
                    if let Err(e) = built {
                        etna_fuzz_support::assert_names_where(&e, "fuzzed.toml");
                    }
                }
            }
        }
    }
}

/// The seeds themselves: every shipped scenario configures every node
/// (a check that refused everything would pass the property above).
#[test]
fn every_shipped_scenario_configures_every_node() {
    let dir = scenario_dir();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        // The calibration campaign lives beside the scenarios.
        .filter(|p| std::fs::read_to_string(p).unwrap().contains("\n[scenario]"))
        .collect();
    files.sort();
    for path in &files {
        let scenario = Scenario::load(path).unwrap_or_else(|e| panic!("{e}"));
        for name in sim::NODE_NAMES.iter().chain(["hal_sim"].iter()) {
            if let Err(e) = sim::build_node(name, &scenario).expect("a node of etna") {
                panic!("{}: node `{name}`: {e}", path.display());
            }
        }
        // Its watchdogs fit the rates of its producers (issue 16).
        let nodes = sim::build_nodes(&scenario).unwrap();
        let composed: Vec<&dyn etna_runtime::Node> = nodes.iter().map(|n| &**n).collect();
        let refusals = etna_runtime::watchdog::check_nodes(&composed);
        assert!(refusals.is_empty(), "{}: {refusals:?}", path.display());
    }
    assert!(files.len() >= 30, "{} scenarios", files.len());
}
