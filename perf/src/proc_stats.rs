//! CPU time and peak resident memory of processes, read from `/proc`.

/// What `/proc/<pid>/stat` and `/proc/<pid>/status` say about a process.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcSnapshot {
    /// Process id.
    pub pid: i32,
    /// Parent process id.
    pub ppid: i32,
    /// Command name (`comm`, at most 15 characters).
    pub comm: String,
    /// User + system CPU time, clock ticks.
    pub cpu_ticks: u64,
    /// Start time after boot, clock ticks.
    pub start_ticks: u64,
    /// Peak resident set size (`VmHWM`), KiB.
    pub peak_rss_kib: u64,
}

/// Parses a `/proc/<pid>/stat` line: `pid (comm) state ppid …`; the comm
/// may contain spaces and parentheses, so the fields after it are found
/// from the last `)`. Returns (pid, ppid, comm, utime+stime, starttime).
pub fn parse_stat(text: &str) -> Option<(i32, i32, String, u64, u64)> {
    let open = text.find('(')?;
    let close = text.rfind(')')?;
    let pid = text[..open].trim().parse().ok()?;
    let comm = text[open + 1..close].to_string();
    // Fields after the comm, numbered from 3 (state) as in proc(5).
    let rest: Vec<&str> = text[close + 1..].split_whitespace().collect();
    let field = |n: usize| rest.get(n - 3).and_then(|s| s.parse::<u64>().ok());
    let ppid = rest.get(1)?.parse().ok()?;
    let cpu = field(14)? + field(15)?;
    let start = field(22)?;
    Some((pid, ppid, comm, cpu, start))
}

/// `VmHWM` of a `/proc/<pid>/status` text, KiB.
pub fn parse_peak_rss_kib(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// `VmRSS` (resident now) of a `/proc/<pid>/status` text, KiB.
pub fn parse_rss_kib(status: &str) -> Option<u64> {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// The resident memory of `pid` now, KiB; `None` if it is gone.
pub fn rss_kib(pid: i32) -> Option<u64> {
    parse_rss_kib(&std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?)
}

/// Reads one process; `None` if it is gone.
pub fn snapshot(pid: i32) -> Option<ProcSnapshot> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let (pid, ppid, comm, cpu_ticks, start_ticks) = parse_stat(&stat)?;
    Some(ProcSnapshot {
        pid,
        ppid,
        comm,
        cpu_ticks,
        start_ticks,
        peak_rss_kib: parse_peak_rss_kib(&status).unwrap_or(0),
    })
}

/// Every live child process of `parent`.
pub fn children_of(parent: i32) -> Vec<ProcSnapshot> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter_map(snapshot)
        .filter(|s| s.ppid == parent)
        .collect()
}

/// Seconds since boot (`/proc/uptime`).
pub fn uptime_s() -> Option<f64> {
    std::fs::read_to_string("/proc/uptime")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// Clock ticks per second of `/proc` times: USER_HZ, 100 on every Linux
/// architecture etna runs on (x86_64, aarch64).
pub fn ticks_per_second() -> f64 {
    100.0
}

/// The last snapshot of every process seen, and its CPU share over its
/// lifetime up to that snapshot.
#[derive(Debug, Default, Clone)]
pub struct ProcTracker {
    /// (snapshot, uptime at the snapshot in s), per pid.
    pub seen: std::collections::BTreeMap<i32, (ProcSnapshot, f64)>,
}

impl ProcTracker {
    /// Records the current state of every child of `parent`.
    pub fn sample_children(&mut self, parent: i32) {
        let now = uptime_s().unwrap_or(0.0);
        for s in children_of(parent) {
            self.seen.insert(s.pid, (s, now));
        }
    }

    /// (comm, CPU share of one core, peak RSS KiB, CPU seconds) per process seen.
    pub fn usage(&self) -> Vec<(String, f64, u64, f64)> {
        let hz = ticks_per_second();
        self.seen
            .values()
            .map(|(s, at)| {
                let cpu_s = s.cpu_ticks as f64 / hz;
                let alive = (at - s.start_ticks as f64 / hz).max(1e-3);
                (s.comm.clone(), cpu_s / alive, s.peak_rss_kib, cpu_s)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resident_and_peak_memory_are_read_from_their_own_lines() {
        let status = "Name:\tlbmpc\nVmHWM:\t   20480 kB\nVmRSS:\t   18432 kB\n";
        assert_eq!(parse_rss_kib(status), Some(18432));
        assert_eq!(parse_peak_rss_kib(status), Some(20480));
        assert_eq!(parse_rss_kib("Name:\tx\n"), None);
    }

    #[test]
    fn stat_line_with_a_parenthesised_comm() {
        // Fields 14/15 (utime/stime) = 11, 7; field 22 (starttime) = 4242.
        let line = "1234 (my (odd) prog) S 99 1234 1234 0 -1 4194560 10 0 0 0 11 7 0 0 20 0 1 0 4242 1000 200";
        let (pid, ppid, comm, cpu, start) = parse_stat(line).unwrap();
        assert_eq!((pid, ppid), (1234, 99));
        assert_eq!(comm, "my (odd) prog");
        assert_eq!(cpu, 18);
        assert_eq!(start, 4242);
        assert_eq!(parse_stat("garbage"), None);
    }

    #[test]
    fn peak_rss_from_status_and_from_this_process() {
        let status = "Name:\tx\nVmPeak:\t  9000 kB\nVmHWM:\t    5120 kB\nVmRSS:\t 4000 kB\n";
        assert_eq!(parse_peak_rss_kib(status), Some(5120));
        let me = snapshot(std::process::id() as i32).expect("own /proc entry");
        assert!(me.peak_rss_kib > 0);
        assert_eq!(me.pid, std::process::id() as i32);
    }
}
