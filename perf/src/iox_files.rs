//! A unique iceoryx2 file prefix per benchmark run, and removal of whatever
//! files a run with that prefix left behind (a crashed or killed child).

use std::path::Path;

/// A prefix no other graph or benchmark on this machine uses:
/// `etna_perf_<what>_<pid>_`.
pub fn unique_prefix(what: &str) -> String {
    format!("etna_perf_{what}_{}_", std::process::id())
}

/// Removes files and directories whose name starts with `prefix` under
/// `/dev/shm` and (recursively) under iceoryx2's root `/tmp/iceoryx2`.
/// Returns how many entries were removed.
pub fn remove_prefixed(prefix: &str) -> usize {
    let mut removed = 0;
    for root in [Path::new("/dev/shm"), Path::new("/tmp/iceoryx2")] {
        removed += remove_under(root, prefix, 4);
    }
    removed
}

fn remove_under(dir: &Path, prefix: &str, depth: u32) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for e in entries.flatten() {
        let path = e.path();
        let name = e.file_name();
        let is_dir = e.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if name.to_string_lossy().starts_with(prefix) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn removes_only_prefixed_entries() {
        let dir = std::env::temp_dir().join(format!("etna_perf_iox_test_{}", std::process::id()));
        let sub = dir.join("nested");
        std::fs::create_dir_all(&sub).unwrap();
        std::fs::write(sub.join("abc_1"), b"x").unwrap();
        std::fs::write(sub.join("keep"), b"x").unwrap();
        std::fs::create_dir_all(dir.join("abc_dir")).unwrap();
        assert_eq!(remove_under(&dir, "abc_", 3), 2);
        assert!(sub.join("keep").exists());
        assert!(!sub.join("abc_1").exists());
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(unique_prefix("ipc").starts_with("etna_perf_ipc_"));
    }
}
