//! A unique iceoryx2 file prefix per benchmark run, and removal of whatever
//! files a run with that prefix left behind (a crashed or killed child).

/// A prefix no other graph or benchmark on this machine uses:
/// `etna_perf_<what>_<pid>_`.
pub fn unique_prefix(what: &str) -> String {
    format!("etna_perf_{what}_{}_", std::process::id())
}

/// Removes files and directories whose name starts with `prefix` under
/// `/dev/shm` and iceoryx2's root `/tmp/iceoryx2`; how many were removed.
pub use etna_runtime::ipc_files::remove_prefixed;
