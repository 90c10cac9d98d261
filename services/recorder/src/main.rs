//! recorder: subscribes to every etna service and writes one MCAP file.
//! In lockstep it is a participant (period 1) so that the HAL cannot outrun
//! it; after SIGINT/SIGTERM it drains what is queued and writes the footer.

use clap::Parser;
use etna_contracts::samples::diag::HELLO;
use etna_contracts::services::{DIAG_PREFIX, HAL_TICK_EVENT, LOCKSTEP_ACK, LOCKSTEP_ACK_EVENT};
use etna_contracts::{flags, Diag, LockstepAck, Sample, SourceId};
use etna_recorder::RecordingSink;
use etna_runtime::clock::monotonic_ns;
use etna_runtime::ipc::{self, RecordingPorts, Sub};
use etna_runtime::shutdown::ShutdownFlag;
use etna_runtime::{ClockMode, SampleVisitor, Topic};
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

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
    #[arg(long, default_value_t = 0.0)]
    stall_timeout_s: f64,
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

fn discover_diag(node: &ipc::IpcNode, subs: &mut BTreeMap<String, Sub<Diag>>) {
    let mut names = Vec::new();
    let _ = <ipc::IpcService as iceoryx2::prelude::Service>::list(node.config(), |s| {
        let name = s.static_details.name().to_string();
        if name.starts_with(DIAG_PREFIX) {
            names.push(name);
        }
        CallbackProgression::Continue
    });
    for name in names {
        if subs.contains_key(&name) {
            continue;
        }
        if let Ok(sub) = ipc::subscriber::<Diag>(node, &name) {
            subs.insert(name, sub);
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let shutdown = ShutdownFlag::install().map_err(|e| format!("signal handlers: {e}"))?;
    let rt = etna_runtime::realtime_setup::RtRequest {
        priority: args.priority,
        cpu: args.cpu,
        mlock: !args.no_mlock,
    };
    etna_runtime::realtime_setup::apply("recorder", &rt);
    let node = ipc::create_node("recorder")?;
    let mut ports = RecordingPorts::new(&node)?;
    let tick_listener = ipc::listener(&node, HAL_TICK_EVENT)?;
    let ack = ipc::publisher::<LockstepAck>(&node, LOCKSTEP_ACK)?;
    let ack_event = ipc::notifier(&node, LOCKSTEP_ACK_EVENT)?;
    let diag_pub =
        ipc::publisher::<Diag>(&node, &etna_contracts::services::diag_service("recorder"))?;
    let mut sink = RecordingSink::create(&args.out).map_err(|e| e.to_string())?;
    let mut diag_subs: BTreeMap<String, Sub<Diag>> = BTreeMap::new();
    eprintln!("recorder: writing {}", args.out.display());

    let send_ack = |tick: u64| -> Result<(), String> {
        let mut a = LockstepAck::zeroed();
        a.header.flags = flags::VALID | flags::LOCKSTEP;
        a.header.source_id = SourceId::Recorder as u32;
        a.participant = SourceId::Recorder as u32;
        a.period_ticks = 1;
        a.completed_tick = tick;
        ipc::send(&ack, a)?;
        let _ = ack_event.notify();
        Ok(())
    };

    let mut last_discovery = 0u64;
    let mut last_hello = 0u64;
    let mut acked: Option<u64> = None;
    let mut last_sample = monotonic_ns();
    let mut diag_seq = 0u64;
    loop {
        let stopping = shutdown.requested();
        let now = monotonic_ns();
        if now - last_discovery > 1_000_000_000 || stopping {
            discover_diag(&node, &mut diag_subs);
            last_discovery = now;
            diag_seq += 1;
            let mut d = Diag::zeroed();
            d.header = etna_contracts::Header {
                seq: diag_seq,
                stamp_ns: now,
                source_id: SourceId::Recorder as u32,
                flags: flags::VALID,
                ..Default::default()
            };
            d.process = etna_contracts::FixedName::new("recorder");
            d.counters[0] = sink.stats().values().map(|s| s.messages).sum();
            d.counters[1] = sink.total_lost();
            let _ = ipc::send(&diag_pub, d);
        }
        if args.clock == ClockMode::Lockstep && acked.is_none() && now - last_hello > 100_000_000 {
            send_ack(HELLO)?;
            last_hello = now;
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
        if args.clock == ClockMode::Lockstep {
            if let Some(t) = newest {
                send_ack(t)?;
                acked = Some(t);
            }
        }
        let (errors, err) = sink.take_write_error();
        if let Some(e) = err {
            eprintln!("recorder: {errors} write errors, last: {e}");
        }
        sink.poll(monotonic_ns()).map_err(|e| e.to_string())?;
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
    let stats = sink.finish().map_err(|e| e.to_string())?;
    let total: u64 = stats.values().map(|s| s.messages).sum();
    let lost: u64 = stats.values().map(|s| s.lost).sum();
    eprintln!(
        "recorder: {} written: {total} messages on {} channels, {lost} lost",
        args.out.display(),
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
