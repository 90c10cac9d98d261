//! Fuzzing the graph loader (issue 16, Build item 6): mutations of every
//! shipped graph file never panic the loader, and each refusal names the
//! file and the line or key. `PROPTEST_CASES=N` for a longer run.

use etna_deploy::graph::{self, LoadOptions};
use proptest::prelude::*;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;

proptest! {
    #![proptest_config(etna_fuzz_support::config())]

    #[test]
    fn a_mutated_graph_file_loads_or_is_refused_naming_where(
        (text, dir) in proptest::sample::select(etna_fuzz_support::shipped_files(&Path::new(env!("CARGO_MANIFEST_DIR")).join("graphs"), "toml", u64::MAX))
            .prop_flat_map(|g| etna_fuzz_support::mutated_text(&g))
            .prop_map(|t| (t, tempfile::tempdir().unwrap()))
    ) {
        // Every binary a line names exists, so that the refusals are about the graph.
        for line in text.lines() {
            if let Some(v) = line.strip_prefix("binary = ") {
                let name = v.trim().trim_matches('"');
                if !name.is_empty() && !name.contains('/') && !name.contains('\0') {
                    let p = dir.path().join(name);
                    if std::fs::write(&p, "#!/bin/sh\n").is_ok() {
                        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
                    }
                }
            }
        }
        // Relative scenario paths resolve against the shipped graphs' folder.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("graphs").join("fuzzed.toml");
        let options = LoadOptions { bin_dir: dir.path().to_path_buf(), cpu_count: 2 };
        if let Err(e) = graph::parse(&path, &text, &options) {
            prop_assert!(!e.errors.is_empty());
            for error in &e.errors {
                etna_fuzz_support::assert_names_where(&error.to_string(), "fuzzed.toml");
            }
        }
    }
}
