//! Fuzzing the trajectory CSV reader (issue 16, Build item 6): mutations of
//! the shipped trajectories (rows dropped, repeated, swapped, cells
//! replaced by hostile values, the file cut) never panic it; a refusal
//! names the file and the line or the column; an accepted trajectory is
//! finite everywhere. `PROPTEST_CASES=N` for a longer run.

use etna_control::trajectory::{CsvLimits, CsvTrajectory, PlatformTrajectory};
use proptest::prelude::*;
use std::path::Path;

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn a_mutated_trajectory_is_refused_naming_where_or_is_finite(
        text in proptest::sample::select(etna_fuzz_support::shipped_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy/trajectories"), "csv", 20_000))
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
