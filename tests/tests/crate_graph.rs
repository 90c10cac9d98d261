//! The crate graph drawn in `docs/architecture.md` is the one cargo builds,
//! no controller or estimator binary links the simulator (issue #10:
//! "`cargo tree` shows that no controller or estimator binary depends on
//! `hal_sim`"), and a target built without a test harness holds no tests.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

type Graph = BTreeMap<String, BTreeSet<String>>;

fn workspace_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace")
}

/// `cargo metadata` of the workspace's own packages.
fn metadata() -> serde_json::Value {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(workspace_root())
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("metadata is JSON")
}

/// Normal (not dev, not build) dependencies between workspace crates.
fn cargo_graph() -> Graph {
    let meta = metadata();
    let packages = meta["packages"].as_array().expect("packages");
    let names: BTreeSet<String> = packages
        .iter()
        .map(|p| p["name"].as_str().expect("name").to_string())
        .collect();
    packages
        .iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter(|d| d["kind"].is_null())
                .map(|d| d["name"].as_str().expect("dep name").to_string())
                .filter(|d| names.contains(d))
                .collect();
            (p["name"].as_str().expect("name").to_string(), deps)
        })
        .collect()
}

/// The `crate -> a, b` lines between the crate-graph markers of the doc.
fn documented_graph() -> Graph {
    let path = workspace_root().join("docs/architecture.md");
    let text = std::fs::read_to_string(&path).expect("docs/architecture.md");
    const BEGIN: &str = "<!-- crate-graph:begin -->";
    let begin = text.find(BEGIN).expect("crate-graph:begin marker") + BEGIN.len();
    let end = text
        .find("<!-- crate-graph:end -->")
        .expect("crate-graph:end marker");
    text[begin..end]
        .lines()
        .filter_map(|line| line.split_once("->"))
        .map(|(name, deps)| {
            let deps = deps
                .split(',')
                .map(str::trim)
                .filter(|d| !d.is_empty())
                .map(String::from)
                .collect();
            (name.trim().to_string(), deps)
        })
        .collect()
}

fn reaches(graph: &Graph, from: &str, target: &str) -> bool {
    let mut stack = vec![from.to_string()];
    let mut seen = BTreeSet::new();
    while let Some(c) = stack.pop() {
        if c == target {
            return true;
        }
        if seen.insert(c.clone()) {
            stack.extend(graph.get(&c).into_iter().flatten().cloned());
        }
    }
    false
}

#[test]
fn the_documented_crate_graph_is_the_one_cargo_builds() {
    let cargo = cargo_graph();
    let documented = documented_graph();
    for (name, deps) in &cargo {
        assert_eq!(
            documented.get(name),
            Some(deps),
            "docs/architecture.md: the edges of `{name}` differ from cargo metadata"
        );
    }
    let extra: Vec<_> = documented
        .keys()
        .filter(|k| !cargo.contains_key(*k))
        .collect();
    assert!(
        extra.is_empty(),
        "documented crates cargo does not know: {extra:?}"
    );
}

#[test]
fn no_controller_or_estimator_links_the_simulator() {
    let cargo = cargo_graph();
    for binary in [
        "steering_position_loop",
        "wheel_torque_interface",
        "arm_torque_loop",
        "rtc_loops",
        "planner",
        "lbmpc",
        "ekf",
        "etna-scenario",
        "etna-control",
        "etna-estimation",
        "etna-runtime",
        "etna-hal",
    ] {
        assert!(cargo.contains_key(binary), "{binary} is a workspace crate");
        assert!(
            !reaches(&cargo, binary, "etna-hal-sim"),
            "{binary} depends on etna-hal-sim"
        );
    }
    assert!(
        reaches(&cargo, "hal_sim", "etna-hal"),
        "the simulator process runs the generic HAL"
    );
}

/// The Rust files a target compiles from its own directory: a library's
/// whole `src/` but its binaries, a binary's own file.
fn target_files(kind: &str, src_path: &Path) -> Vec<std::path::PathBuf> {
    if kind != "lib" {
        return vec![src_path.to_path_buf()];
    }
    let root = src_path.parent().expect("src/");
    let mut files = Vec::new();
    let mut dirs = vec![root.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).expect("readable src dir") {
            let path = entry.expect("dir entry").path();
            if path.is_dir() {
                if path != root.join("bin") {
                    dirs.push(path);
                }
            } else if path.extension().is_some_and(|e| e == "rs") && path != root.join("main.rs") {
                files.push(path);
            }
        }
    }
    files
}

/// `test = false` keeps cargo from building a test harness for a target
/// with no unit tests (41 of them, mostly benchmark and process binaries,
/// were built and run empty in every CI run). A unit test added to such a
/// target later would never run, silently: this finds it.
#[test]
fn targets_built_without_a_test_harness_hold_no_unit_tests() {
    let meta = metadata();
    let mut untested = 0;
    for package in meta["packages"].as_array().expect("packages") {
        for target in package["targets"].as_array().expect("targets") {
            let kind = target["kind"][0].as_str().expect("kind");
            if target["test"].as_bool() != Some(false) || !matches!(kind, "lib" | "bin") {
                continue;
            }
            untested += 1;
            let src = Path::new(target["src_path"].as_str().expect("src_path"));
            for file in target_files(kind, src) {
                let text = std::fs::read_to_string(&file).expect("readable source");
                assert!(
                    !text.contains("#[test]") && !text.contains("#[cfg(test)]"),
                    "{}: holds unit tests, but its target `{}` of {} has `test = false` \
                     (remove that line from the package's Cargo.toml)",
                    file.display(),
                    target["name"].as_str().unwrap_or("?"),
                    package["name"].as_str().unwrap_or("?"),
                );
            }
        }
    }
    assert!(
        untested > 0,
        "no target with test = false found: is the check still needed?"
    );
}
