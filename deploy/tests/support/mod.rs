//! What the graph-file tests share: a temporary folder with executables
//! for the `binary` entries, and the check that a refusal sits at a line.

use etna_deploy::graph::{self, GraphError, LoadOptions};
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;

/// A folder holding `graph.toml` and the executables it names (`svc`).
pub struct Fixture {
    pub dir: tempfile::TempDir,
}

impl Fixture {
    pub fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let f = Self { dir };
        f.executable("svc");
        f
    }

    /// An executable shell script `name` in the folder.
    pub fn executable(&self, name: &str) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, "#!/bin/sh\n").unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
        p
    }

    /// Binaries next to the graph, a 2-CPU machine.
    pub fn options(&self) -> LoadOptions {
        LoadOptions {
            bin_dir: self.dir.path().to_path_buf(),
            cpu_count: 2,
        }
    }

    /// Writes `text` as graph.toml and loads it.
    pub fn load(&self, text: &str) -> Result<graph::Graph, GraphError> {
        let path = self.dir.path().join("graph.toml");
        std::fs::write(&path, text).unwrap();
        graph::load(&path, &self.options())
    }

    /// The refusal of `text`; panics if it is accepted.
    pub fn refuse(&self, text: &str) -> String {
        match self.load(text) {
            Ok(g) => panic!("graph accepted: {g:?}"),
            Err(e) => e.to_string(),
        }
    }
}

/// Asserts one error line names graph.toml, `line` and contains `reason`.
pub fn assert_error(errors: &str, line: usize, reason: &str) {
    let prefix = format!("graph.toml:{line}:");
    assert!(
        errors
            .lines()
            .any(|l| l.contains(&prefix) && l.contains(reason)),
        "expected an error at line {line} containing {reason:?}, got:\n{errors}"
    );
}
