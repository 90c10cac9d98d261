//! Removal of the iceoryx2 files of one prefix (`ETNA_IPC_PREFIX`): what a
//! test, a benchmark or a crashed child left in `/dev/shm` and under
//! iceoryx2's root `/tmp/iceoryx2`, including the per-prefix management
//! segment. One implementation for every test and benchmark that runs
//! under a prefix of its own.

use std::path::Path;

/// Where iceoryx2 keeps its files: shared memory, and its root of service
/// and node records (nested a few levels deep).
const ROOTS: [(&str, u32); 2] = [("/dev/shm", 0), ("/tmp/iceoryx2", 4)];

/// Removes the files and directories whose name starts with `prefix`;
/// returns how many entries were removed.
pub fn remove_prefixed(prefix: &str) -> usize {
    ROOTS
        .iter()
        .map(|(root, depth)| remove_under(Path::new(root), prefix, *depth))
        .sum()
}

/// [`remove_prefixed`] below `dir`, descending `depth` levels.
pub fn remove_under(dir: &Path, prefix: &str, depth: u32) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let path = e.path();
        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
        if e.file_name().to_string_lossy().starts_with(prefix) {
            let ok = if is_dir {
                std::fs::remove_dir_all(&path).is_ok()
            } else {
                std::fs::remove_file(&path).is_ok()
            };
            removed += usize::from(ok);
        } else if is_dir && depth > 0 {
            removed += remove_under(&path, prefix, depth - 1);
        }
    }
    removed
}

/// Removes the files of its prefix when dropped. Declared before a test's
/// nodes and ports it is dropped after them, also when an assertion
/// unwinds, so that a failing test leaves nothing behind either.
pub struct PrefixFiles(String);

impl PrefixFiles {
    /// A guard of `prefix`'s files.
    pub fn new(prefix: impl Into<String>) -> Self {
        Self(prefix.into())
    }
}

impl Drop for PrefixFiles {
    fn drop(&mut self) {
        remove_prefixed(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_only_prefixed_entries_down_to_its_depth() {
        let dir = std::env::temp_dir().join(format!("etna_ipc_files_test_{}", std::process::id()));
        let sub = dir.join("nested");
        let deep = sub.join("deeper");
        std::fs::create_dir_all(&deep).unwrap();
        std::fs::write(sub.join("abc_1"), b"x").unwrap();
        std::fs::write(sub.join("keep"), b"x").unwrap();
        std::fs::write(deep.join("abc_2"), b"x").unwrap();
        std::fs::create_dir_all(dir.join("abc_dir/inside")).unwrap();
        // Depth 1 reaches `nested/` but not `nested/deeper/`.
        assert_eq!(remove_under(&dir, "abc_", 1), 2);
        assert!(sub.join("keep").exists());
        assert!(!sub.join("abc_1").exists() && !dir.join("abc_dir").exists());
        assert!(deep.join("abc_2").exists());
        assert_eq!(remove_under(&dir, "abc_", 2), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_guard_removes_its_prefix_when_dropped() {
        let prefix = format!("etna_ipc_files_guard_{}_", std::process::id());
        let file = Path::new("/dev/shm").join(format!("{prefix}segment"));
        if std::fs::write(&file, b"x").is_err() {
            eprintln!("no writable /dev/shm here: guard not checked");
            return;
        }
        drop(PrefixFiles::new(prefix.clone()));
        assert!(!file.exists());
    }
}
