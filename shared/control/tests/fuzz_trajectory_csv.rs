//! Fuzzing the trajectory CSV reader (issue 16, Build item 6): mutations of
//! the shipped trajectories (rows dropped, repeated, swapped, cells
//! replaced by hostile values, the file cut) never panic it; a refusal
//! names the file and the line or the column; an accepted trajectory is
//! finite everywhere. `PROPTEST_CASES=N` for a longer run.

use etna_control::trajectory::{CsvLimits, CsvTrajectory, PlatformTrajectory};
use proptest::prelude::*;
use std::path::Path;

/// The shipped CSV trajectories small enough to mutate quickly.
fn shipped_trajectories() -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/trajectories");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .filter(|p| std::fs::metadata(p).unwrap().len() < 20_000)
        .collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    files
        .iter()
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect()
}

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn a_mutated_trajectory_is_refused_naming_where_or_is_finite(
        text in proptest::sample::select(shipped_trajectories())
            .prop_flat_map(|t| etna_fuzz_support::mutated_text(&t))
    ) {
        match CsvTrajectory::parse(Path::new("fuzzed.csv"), &text, &CsvLimits::default()) {
            Err(e) => etna_fuzz_support::assert_names_where_or_whole_file(
                &e.to_string(),
                "fuzzed.csv",
                &["a trajectory needs at least 2 points"],
            ),
            Ok(t) => {
                let d = t.duration();
                prop_assert!(d.is_finite() && d >= 0.0, "duration {d}");
                for k in 0..=20 {
                    let r = t.sample(d * f64::from(k) / 20.0);
                    prop_assert!(
                        [r.x, r.y, r.theta, r.v, r.omega].iter().all(|v| v.is_finite()),
                        "{r:?}"
                    );
                }
            }
        }
    }
}
