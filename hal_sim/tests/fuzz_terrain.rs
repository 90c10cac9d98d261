//! Fuzzing the terrain files (issue 16, Build item 6): mutations of every
//! shipped terrain (soils, patches, slopes, bounds) never panic the
//! reader; a refusal names the file and the line or key; an accepted
//! terrain answers finite heights and normals over its bounds.
//! `PROPTEST_CASES=N` for a longer run.

use etna_hal_sim::physics::terrain_file::parse_terrain;
use proptest::prelude::*;
use std::path::Path;

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn a_mutated_terrain_is_refused_naming_where_or_is_finite(
        text in proptest::sample::select(etna_fuzz_support::shipped_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/terrain"), "toml", u64::MAX))
            .prop_flat_map(|t| etna_fuzz_support::mutated_text(&t))
    ) {
        match parse_terrain(Path::new("fuzzed.toml"), &text) {
            Err(e) => etna_fuzz_support::assert_names_where(&e.to_string(), "fuzzed.toml"),
            Ok(terrain) => {
                for p in [[0.0, 0.0], [1.0, -2.0], [-3.5, 4.25], [20.0, 30.0]] {
                    let s = terrain.sample(p);
                    let n = s.normal();
                    prop_assert!(s.height.is_finite(), "height {} at {p:?}", s.height);
                    prop_assert!(n.iter().all(|v| v.is_finite()), "normal {n:?} at {p:?}");
                }
            }
        }
    }
}
