//! The machine floor: `cyclictest` (rt-tests) run beside the graph for the
//! same duration. Its wake-up latency distribution is what no loop on this
//! machine can beat; the report compares the RTC loops' lateness against it
//! (architecture brief: "p99 within 1.5× of cyclictest").

use etna_runtime::percentile;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The line printed when cyclictest is not on `PATH`.
pub const NOT_INSTALLED_LINE: &str =
    "cyclictest not installed (apt-get install rt-tests): machine floor omitted from the report";

/// Latency distribution measured by cyclictest, in microseconds.
#[derive(Debug, Clone, PartialEq)]
pub struct CyclictestResult {
    /// Smallest wake-up latency.
    pub min_us: u64,
    /// Mean wake-up latency (cyclictest rounds it to whole µs).
    pub avg_us: u64,
    /// Largest wake-up latency.
    pub max_us: u64,
    /// Median, from the histogram.
    pub p50_us: u64,
    /// 99th percentile, from the histogram.
    pub p99_us: u64,
    /// 99.9th percentile, from the histogram.
    pub p99_9_us: u64,
    /// Samples counted (histogram buckets plus overflows).
    pub samples: u64,
    /// Samples at or above the histogram limit (`-h MAXUS`); a percentile
    /// that falls among them is reported as `max_us`.
    pub overflows: u64,
    /// `histogram[us]` = samples with that latency, `0 ≤ us < -h MAXUS`.
    pub histogram: Vec<u64>,
    /// Settings of the run.
    pub settings: CyclictestSettings,
}

/// How cyclictest is run: `cyclictest -m -p PRIORITY -i INTERVAL -D DURATION -q -h MAXUS`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CyclictestSettings {
    /// SCHED_FIFO priority of the measuring thread (the RTC loops' priority).
    pub priority: u8,
    /// Wake-up interval in µs (1000 = the 1 kHz RTC cycle).
    pub interval_us: u32,
    /// Run time in whole seconds.
    pub duration_s: u64,
    /// Histogram limit in µs.
    pub histogram_max_us: u32,
}

/// What the report gets about the machine floor.
#[derive(Debug, Clone, PartialEq)]
pub enum MachineFloor {
    /// cyclictest is not on `PATH`.
    NotInstalled,
    /// Not run (disabled by the caller).
    Skipped,
    /// Not run because it would measure nothing the run is judged by.
    NotApplicable(&'static str),
    /// It ran but gave no usable result (e.g. no permission for SCHED_FIFO).
    Failed(String),
    /// The measured distribution.
    Measured(CyclictestResult),
}

impl MachineFloor {
    /// The measured result, if any.
    pub fn result(&self) -> Option<&CyclictestResult> {
        match self {
            MachineFloor::Measured(r) => Some(r),
            _ => None,
        }
    }

    /// One line for the run summary.
    pub fn summary_line(&self) -> String {
        match self {
            MachineFloor::NotInstalled => NOT_INSTALLED_LINE.to_string(),
            MachineFloor::Skipped => "cyclictest: not run".to_string(),
            MachineFloor::NotApplicable(why) => format!("cyclictest: not run ({why})"),
            MachineFloor::Failed(reason) => format!("cyclictest failed: {reason}"),
            MachineFloor::Measured(r) => format!(
                "cyclictest (prio {}, {} µs interval, {} samples): min {} / avg {} / p50 {} / p99 {} / p99.9 {} / max {} µs{}",
                r.settings.priority,
                r.settings.interval_us,
                r.samples,
                r.min_us,
                r.avg_us,
                r.p50_us,
                r.p99_us,
                r.p99_9_us,
                r.max_us,
                if r.overflows > 0 {
                    format!(" ({} samples ≥ {} µs)", r.overflows, r.settings.histogram_max_us)
                } else {
                    String::new()
                }
            ),
        }
    }
}

/// Why cyclictest does not run beside a lockstep graph.
pub const LOCKSTEP_REASON: &str =
    "lockstep clock: the graph runs on simulated time, so no wake-up latency is measured against the machine floor";

/// `cyclictest` on `PATH`, if any.
pub fn find_on_path() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join("cyclictest"))
        .find(|p| p.is_file())
}

/// A cyclictest run in progress; its output goes to a log file that is parsed
/// when it ends.
#[derive(Debug)]
pub struct CyclictestRun {
    child: Option<Child>,
    log: PathBuf,
    settings: CyclictestSettings,
}

impl CyclictestRun {
    /// Starts `binary` with `settings`, writing its output to `log`.
    pub fn start(binary: &Path, settings: CyclictestSettings, log: &Path) -> std::io::Result<Self> {
        let out = File::create(log)?;
        let err = out.try_clone()?;
        let child = Command::new(binary)
            .args(["-m", "-p"])
            .arg(settings.priority.to_string())
            .arg("-i")
            .arg(settings.interval_us.to_string())
            .arg("-D")
            .arg(settings.duration_s.to_string())
            .arg("-q")
            .arg("-h")
            .arg(settings.histogram_max_us.to_string())
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0)
            .spawn()?;
        Ok(Self {
            child: Some(child),
            log: log.to_path_buf(),
            settings,
        })
    }

    /// Lets it finish (it stops itself after `-D`); if it is still running
    /// after `grace`, interrupts it (cyclictest prints its summary on SIGINT)
    /// and finally kills it. Parses the log.
    pub fn finish(mut self, grace: Duration) -> MachineFloor {
        let Some(mut child) = self.child.take() else {
            return MachineFloor::Failed("not running".into());
        };
        let pid = Pid::from_raw(child.id() as i32);
        let mut status = wait_bounded(&mut child, grace);
        if status.is_none() {
            let _ = kill(pid, Signal::SIGINT);
            status = wait_bounded(&mut child, Duration::from_secs(2));
        }
        if status.is_none() {
            let _ = child.kill();
            status = wait_bounded(&mut child, Duration::from_secs(2));
        }
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        match parse(&text, self.settings) {
            Ok(r) => MachineFloor::Measured(r),
            Err(reason) => {
                let last = text
                    .lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .unwrap_or("(no output)");
                let st = status.map_or("did not exit".to_string(), |s| s.to_string());
                MachineFloor::Failed(format!("{reason}; cyclictest {st}; last output: {last}"))
            }
        }
    }
}

impl Drop for CyclictestRun {
    fn drop(&mut self) {
        if let Some(child) = self.child.as_mut() {
            let _ = child.kill();
            let _ = wait_bounded(child, Duration::from_secs(2));
        }
    }
}

fn wait_bounded(child: &mut Child, timeout: Duration) -> Option<std::process::ExitStatus> {
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Some(s),
            Ok(None) if start.elapsed() < timeout => std::thread::sleep(Duration::from_millis(20)),
            _ => return None,
        }
    }
}

/// Parses cyclictest's `-q -h` output: the histogram lines
/// `LATENCY COUNT [COUNT…]` (one count column per measuring thread, summed
/// here), then `# Min Latencies:`, `# Avg Latencies:`, `# Max Latencies:`
/// and `# Histogram Overflows:` (one value per thread).
///
/// Percentiles follow the project's convention ([`etna_runtime::percentile`]):
/// the smallest latency `v` with at least `⌈q·N⌉` of the `N` samples at or
/// below `v`; the overflows count as the max.
pub fn parse(text: &str, settings: CyclictestSettings) -> Result<CyclictestResult, String> {
    let mut histogram = vec![0u64; settings.histogram_max_us as usize];
    let mut min: Option<u64> = None;
    let mut avg: Option<u64> = None;
    let mut max: Option<u64> = None;
    let mut overflows: u64 = 0;
    let mut bucket_lines = 0usize;
    for line in text.lines() {
        let line = line.trim();
        if let Some(rest) = line.strip_prefix('#') {
            let rest = rest.trim();
            let values = |prefix: &str| -> Option<Vec<u64>> {
                rest.strip_prefix(prefix).map(|v| {
                    v.split_whitespace()
                        .filter_map(|x| x.parse::<u64>().ok())
                        .collect()
                })
            };
            if let Some(v) = values("Min Latencies:") {
                min = v.into_iter().min();
            } else if let Some(v) = values("Avg Latencies:") {
                // One average per thread; threads measure equally often.
                if !v.is_empty() {
                    avg = Some(v.iter().sum::<u64>() / v.len() as u64);
                }
            } else if let Some(v) = values("Max Latencies:") {
                max = v.into_iter().max();
            } else if let Some(v) = values("Histogram Overflows:") {
                overflows = v.iter().sum();
            }
            continue;
        }
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.len() < 2 || !fields.iter().all(|f| f.bytes().all(|b| b.is_ascii_digit())) {
            continue;
        }
        let Ok(latency) = fields[0].parse::<usize>() else {
            continue;
        };
        let count: u64 = fields[1..]
            .iter()
            .filter_map(|f| f.parse::<u64>().ok())
            .sum();
        if latency < histogram.len() {
            histogram[latency] += count;
            bucket_lines += 1;
        }
    }
    if bucket_lines == 0 {
        return Err("no histogram in cyclictest output".into());
    }
    let (Some(min_us), Some(avg_us), Some(max_us)) = (min, avg, max) else {
        return Err("no `# Min/Avg/Max Latencies` lines in cyclictest output".into());
    };
    let in_histogram: u64 = histogram.iter().sum();
    let samples = in_histogram + overflows;
    if samples == 0 {
        return Err("cyclictest recorded no samples".into());
    }
    let mut distribution = percentile::new_histogram();
    for (us, &n) in histogram.iter().enumerate() {
        if n > 0 {
            distribution
                .record_n(us as u64, n)
                .map_err(|e| format!("histogram bucket {us} µs: {e}"))?;
        }
    }
    if overflows > 0 {
        distribution
            .record_n(max_us.max(u64::from(settings.histogram_max_us)), overflows)
            .map_err(|e| format!("{overflows} overflows at {max_us} µs: {e}"))?;
    }
    let [p50_us, p99_us, p99_9_us, _] = percentile::summary(&distribution);
    Ok(CyclictestResult {
        min_us,
        avg_us,
        max_us,
        p50_us,
        p99_us,
        p99_9_us,
        samples,
        overflows,
        histogram,
        settings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(max: u32) -> CyclictestSettings {
        CyclictestSettings {
            priority: 80,
            interval_us: 1000,
            duration_s: 10,
            histogram_max_us: max,
        }
    }

    /// A histogram with 1000 samples: 600 at 3 µs, 390 at 5 µs, 9 at 20 µs,
    /// 1 at 40 µs. Ranks: p50 → 500th (3 µs), p99 → 990th (5 µs),
    /// p99.9 → 999th (20 µs).
    fn sample_output() -> String {
        let mut s = String::from("# /dev/cpu_dma_latency set to 0us\n# Histogram\n");
        for us in 0..50u32 {
            let n = match us {
                3 => 600,
                5 => 390,
                20 => 9,
                40 => 1,
                _ => 0,
            };
            s.push_str(&format!("{us:06} {n:06}\n"));
        }
        s.push_str("# Total: 000001000\n# Min Latencies: 00003\n# Avg Latencies: 00004\n");
        s.push_str("# Max Latencies: 00040\n# Histogram Overflows: 00000\n");
        s.push_str("# Histogram Overflow at cycle number:\n# Thread 0:\n");
        s
    }

    #[test]
    fn percentiles_follow_the_rank_definition() {
        let r = parse(&sample_output(), settings(50)).unwrap();
        assert_eq!((r.min_us, r.avg_us, r.max_us), (3, 4, 40));
        assert_eq!(r.samples, 1000);
        assert_eq!((r.p50_us, r.p99_us, r.p99_9_us), (3, 5, 20));
        assert_eq!(r.histogram[5], 390);
    }

    #[test]
    fn thread_columns_are_summed_and_overflows_saturate_to_max() {
        // Two threads; 10 samples in buckets, 2 overflows of 10 µs limit.
        let text = "# Histogram\n000001 000004 000004\n000002 000001 000001\n\
                    # Min Latencies: 00001 00001\n# Avg Latencies: 00002 00004\n\
                    # Max Latencies: 00150 00012\n# Histogram Overflows: 00001 00001\n";
        let r = parse(text, settings(10)).unwrap();
        assert_eq!(r.samples, 12);
        assert_eq!(r.overflows, 2);
        assert_eq!(r.avg_us, 3);
        assert_eq!(r.max_us, 150);
        // rank 6 of 12 → bucket 1 (8 samples ≤ 1 µs); rank 12 → overflow → max.
        assert_eq!(r.p50_us, 1);
        assert_eq!(r.p99_us, 150);
    }

    #[test]
    fn output_without_histogram_is_refused_with_a_reason() {
        let err = parse("Unable to change scheduling policy!\n", settings(10)).unwrap_err();
        assert!(err.contains("no histogram"), "{err}");
    }
}
