//! recorder: subscribes to every etna service and writes one MCAP file.
//! In lockstep it is a participant (period 1) so that the HAL cannot outrun
//! it; after SIGINT/SIGTERM it drains what is queued and writes the footer.
//! In realtime a message's log time is when the recorder received it, its
//! publish time the sample's stamp ([`LogTime`]).

mod diag_discovery;

use clap::Parser;
use diag_discovery::{diag_services, DiagDiscovery};
use etna_contracts::services::{DIAG_PREFIX, HAL_TICK_EVENT};
use etna_contracts::{Diag, Sample, SourceId};
use etna_recorder::{LogTime, RecordingSink};
use etna_runtime::clock::monotonic_ns;
use etna_runtime::diagnostics::DiagPublisher;
use etna_runtime::ipc::{self, RecordingPorts, Sub};
use etna_runtime::lockstep::Acknowledger;
use etna_runtime::loop_stats::LoopStats;
use etna_runtime::shutdown::ShutdownFlag;
use etna_runtime::{ClockMode, SampleVisitor, Topic};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// Set by etna-deploy: 0 at the first start, n at the n-th restart.
const RESTART_ENV: &str = "ETNA_RESTART";

/// Command line of the recorder.
#[derive(Debug, Parser)]
#[command(
    name = "recorder",
    about = "Record every etna service into one MCAP file"
)]
struct Args {
    /// Output file.
    #[arg(long, default_value = "out/recording.mcap")]
    out: PathBuf,
    /// Clock of the graph.
    #[arg(long, default_value = "realtime")]
    clock: ClockMode,
    /// CPU to pin to.
    #[arg(long)]
    cpu: Option<usize>,
    /// SCHED_FIFO priority (1–99).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// Do not lock memory with mlockall.
    #[arg(long)]
    no_mlock: bool,
    /// Seconds without any sample before giving up (0 = never).
    #[arg(long, default_value_t = 0.0, value_parser = stall_timeout_or_never)]
    stall_timeout_s: f64,
}

/// `--stall-timeout-s`: 0 (never) or a finite timeout up to a day
/// ([`etna_runtime::cli::MAX_STALL_TIMEOUT_S`]); a negative or NaN value
/// would be taken for "never" (or for 0 s once converted to ns) instead of
/// being refused.
fn stall_timeout_or_never(s: &str) -> Result<f64, String> {
    etna_runtime::cli::seconds_in(s, false, etna_runtime::cli::MAX_STALL_TIMEOUT_S)
}

etna_runtime::named_counters! {
    /// Counters of the recorder's diagnostics.
    pub struct RecorderCounters {
        /// Messages written to the MCAP file.
        messages,
        /// Samples lost (sequence gaps per channel).
        lost,
        /// Samples received but not written (write errors: disk full, file-size limit).
        unwritten,
    }
}

/// Tracks the newest HAL tick seen while draining.
struct TickWatch<'a> {
    sink: &'a mut RecordingSink,
    newest_tick: Option<u64>,
}

impl SampleVisitor for TickWatch<'_> {
    fn visit<T: Sample>(&mut self, topic: Topic, sample: &T) {
        if topic == Topic::platform_state {
            self.newest_tick = Some(sample.header().tick);
        }
        self.sink.visit(topic, sample);
    }
}

/// Subscribes to the diagnostics service `name` unless it already is.
fn subscribe_diag(node: &ipc::IpcNode, subs: &mut BTreeMap<String, Sub<Diag>>, name: String) {
    if subs.contains_key(&name) {
        return;
    }
    if let Ok(sub) = ipc::subscriber::<Diag>(node, &name) {
        subs.insert(name, sub);
    }
}

/// Write failures as the log shows them: the first clearly, once (the
/// graph runs on, and every sample not written is counted), then a count
/// each time it has doubled.
struct WriteFailures {
    reported: u64,
}

impl WriteFailures {
    fn report(&mut self, out: &std::path::Path, errors: u64, e: Option<&dyn std::fmt::Display>) {
        match e {
            Some(e) if self.reported == 0 => {
                eprintln!(
                    "recorder: error: cannot write {}: {e} (disk full or file-size limit?); \
                     the control loops run on, every sample not written is counted as \
                     `unwritten`, and the file stays readable up to its last complete chunk",
                    out.display()
                );
                self.reported = errors.max(1);
            }
            _ if self.reported > 0 && errors >= 2 * self.reported => {
                eprintln!("recorder: {errors} samples not written so far");
                self.reported = errors;
            }
            _ => {}
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    // Beyond a file-size limit the kernel sends SIGXFSZ, whose default
    // action kills the process: blocked, the write fails with EFBIG
    // instead and is counted like a full disk.
    let mut xfsz = nix::sys::signal::SigSet::empty();
    xfsz.add(nix::sys::signal::Signal::SIGXFSZ);
    xfsz.thread_block()
        .map_err(|e| format!("cannot block SIGXFSZ: {e}"))?;
    let shutdown = ShutdownFlag::install().map_err(|e| format!("signal handlers: {e}"))?;
    let rt = etna_runtime::realtime_setup::RtRequest {
        priority: args.priority,
        cpu: args.cpu,
        mlock: !args.no_mlock,
    };
    let granted = etna_runtime::realtime_setup::apply("recorder", &rt);
    let node = ipc::create_node("recorder")?;
    let mut ports = RecordingPorts::new(&node)?;
    let tick_listener = ipc::listener(&node, HAL_TICK_EVENT)?;
    // In lockstep a participant with period 1, so the HAL cannot outrun it.
    let mut ack = Acknowledger::new(&node, SourceId::Recorder, 1)?;
    let mut diag = DiagPublisher::new(&node, "recorder", SourceId::Recorder, granted)?;
    let mut stats = LoopStats::default();
    // A restart (after a crash) records into the next segment: the file of
    // the crashed run stays readable up to its last chunk.
    let out = match std::env::var(RESTART_ENV)
        .ok()
        .and_then(|r| r.parse::<u32>().ok())
    {
        Some(n) if n > 0 => etna_telemetry::segment_path(&args.out, n),
        _ => {
            // Segments of an earlier run into the same folder would be read
            // as the continuation of this one.
            for n in 1.. {
                let stale = etna_telemetry::segment_path(&args.out, n);
                if std::fs::remove_file(&stale).is_err() {
                    break;
                }
            }
            args.out.clone()
        }
    };
    // Realtime: log time = when the sample was taken off the bus, so that
    // the recording holds each sample's publish → record latency. Lockstep:
    // = its stamp, simulated time, so that every run writes the same file.
    let log_time = match args.clock {
        ClockMode::Realtime => LogTime::Receive,
        ClockMode::Lockstep => LogTime::Stamp,
    };
    let mut sink = RecordingSink::create_with(&out, log_time).map_err(|e| e.to_string())?;
    let mut diag_subs: BTreeMap<String, Sub<Diag>> = BTreeMap::new();
    let discovery = DiagDiscovery::spawn(node.config().clone(), Duration::from_secs(1))?;
    eprintln!("recorder: writing {}", out.display());

    let mut failures = WriteFailures { reported: 0 };
    let mut last_discovery = 0u64;
    let mut last_sample = monotonic_ns();
    let mut last_tick = 0u64;
    loop {
        let stopping = shutdown.requested();
        let now = monotonic_ns();
        while let Some(name) = discovery.next() {
            subscribe_diag(&node, &mut diag_subs, name);
        }
        if stopping {
            // What started since the thread's last look.
            for name in diag_services(node.config()) {
                subscribe_diag(&node, &mut diag_subs, name);
            }
        }
        if now - last_discovery > 1_000_000_000 || stopping {
            last_discovery = now;
            let counters = RecorderCounters {
                messages: sink.stats().values().map(|s| s.messages).sum(),
                lost: sink.total_lost(),
                unwritten: sink.write_errors(),
            };
            diag.maybe_publish(&stats, sink.faults(), &counters.named(), last_tick, true);
        }
        if args.clock == ClockMode::Lockstep {
            ack.hello_if_due(now)?;
        }
        let mut watch = TickWatch {
            sink: &mut sink,
            newest_tick: None,
        };
        let n = ports.drain(&mut watch);
        let newest = watch.newest_tick;
        for (name, sub) in diag_subs.iter() {
            while let Ok(Some(s)) = sub.receive() {
                let d: Diag = *s.payload();
                let process = name.trim_start_matches(DIAG_PREFIX);
                if let Err(e) = sink.record_diag(process, &d) {
                    eprintln!("recorder: {e}");
                }
            }
        }
        if n > 0 {
            last_sample = monotonic_ns();
        }
        if let Some(t) = newest {
            last_tick = t;
            if args.clock == ClockMode::Lockstep {
                ack.completed(t)?;
            }
        }
        let (errors, err) = sink.take_write_error();
        failures.report(
            &out,
            errors,
            err.as_ref().map(|e| e as &dyn std::fmt::Display),
        );
        if let Err(e) = sink.poll(monotonic_ns()) {
            failures.report(&out, errors, Some(&e));
        }
        if n > 0 {
            // One cycle per wake-up with work: draining, writing, acknowledging.
            stats.record_cycle(None, monotonic_ns() - now, u64::MAX);
        }
        if stopping {
            break;
        }
        if args.stall_timeout_s > 0.0
            && monotonic_ns() - last_sample > (args.stall_timeout_s * 1e9) as u64
        {
            eprintln!(
                "recorder: no sample for {} s, stopping",
                args.stall_timeout_s
            );
            break;
        }
        let _ = tick_listener.timed_wait(|_| {}, Duration::from_millis(20));
    }
    let unwritten = sink.write_errors();
    let stats = sink.finish().map_err(|e| {
        format!(
            "{} could not be finished: {e}; it is readable up to its last complete chunk \
             ({unwritten} samples not written)",
            out.display()
        )
    })?;
    if unwritten > 0 {
        return Err(format!(
            "{unwritten} samples could not be written to {}",
            out.display()
        ));
    }
    let total: u64 = stats.values().map(|s| s.messages).sum();
    let lost: u64 = stats.values().map(|s| s.lost).sum();
    eprintln!(
        "recorder: {} written: {total} messages on {} channels, {lost} lost",
        out.display(),
        stats.len()
    );
    for (name, s) in &stats {
        if s.lost > 0 || s.invalid > 0 {
            eprintln!(
                "recorder:   {name}: {} messages, {} lost, {} invalid",
                s.messages, s.lost, s.invalid
            );
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("recorder: error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stall(value: &str) -> Result<f64, String> {
        let arg = format!("--stall-timeout-s={value}");
        Args::try_parse_from(["recorder", arg.as_str()])
            .map(|a| a.stall_timeout_s)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn the_stall_timeout_is_never_by_default_and_0_keeps_that_meaning() {
        let a = Args::try_parse_from(["recorder"]).unwrap();
        assert_eq!(a.stall_timeout_s, 0.0);
        assert_eq!(stall("0"), Ok(0.0));
        assert_eq!(stall("2.5"), Ok(2.5));
    }

    #[test]
    fn a_negative_nan_or_huge_stall_timeout_is_refused_naming_the_flag() {
        for bad in ["-1", "NaN", "inf", "1e30", "never"] {
            let e = stall(bad).unwrap_err();
            assert!(e.contains("--stall-timeout-s"), "{bad}: {e}");
        }
    }
}
