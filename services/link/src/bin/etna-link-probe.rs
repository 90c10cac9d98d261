//! etna-link-probe: one end of a measurement across the link. `pub`
//! publishes `etna.PlatformState` samples (the RTC → OBC stream of every
//! tick) on a service at a fixed period, each stamped with its sequence
//! number and CLOCK_MONOTONIC; `sub` receives them and prints, as one JSON
//! line, how many came, how many sequence numbers are missing, how many
//! were corrupt (not what `pub` sent), and the one-way latency (receive −
//! stamp: meaningful where both ends share a clock, as two network
//! namespaces of one machine do).

use clap::{Parser, Subcommand};
use etna_contracts::{flags, PlatformState, Sample, SourceId};
use etna_runtime::ipc::{self, create_node};
use etna_runtime::monotonic_ns;
use iceoryx2::prelude::PortFactory;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Debug, Parser)]
#[command(name = "etna-link-probe")]
struct Args {
    #[command(subcommand)]
    role: Role,
}

#[derive(Debug, Subcommand)]
enum Role {
    /// Publish `--count` samples, one every `--period-us`.
    Pub {
        #[arg(long)]
        service: String,
        #[arg(long)]
        count: u64,
        #[arg(long, default_value_t = 1000)]
        period_us: u64,
        /// Wait this long for a subscriber (the link's mirror) first, s.
        #[arg(long, default_value_t = 10.0)]
        wait_s: f64,
    },
    /// Receive until `--count` samples came or `--timeout-s` passed.
    Sub {
        #[arg(long)]
        service: String,
        #[arg(long)]
        count: u64,
        #[arg(long, default_value_t = 30.0)]
        timeout_s: f64,
    },
}

/// What `pub` puts into sample `seq`, so that `sub` can check it.
fn payload(seq: u64) -> PlatformState {
    let mut s = PlatformState::zeroed();
    s.header.seq = seq;
    s.header.tick = seq;
    s.header.source_id = SourceId::Hal as u32;
    s.header.flags = flags::VALID;
    let x = seq as f64;
    s.wheel_speed = [x, -x, 0.5 * x, 1e-3 * x];
    s.steering_angle = [1.0, 2.0, 3.0, 4.0];
    s
}

fn publish(service: &str, count: u64, period_us: u64, wait_s: f64) -> Result<(), String> {
    let node = create_node("etna_link_probe_pub")?;
    let factory = ipc::open_pubsub::<PlatformState>(&node, service)?;
    let port = factory
        .publisher_builder()
        .create()
        .map_err(|e| format!("cannot create publisher on `{service}`: {e:?}"))?;
    let wait_until = Instant::now() + Duration::from_secs_f64(wait_s);
    while factory.dynamic_config().number_of_subscribers() == 0 && Instant::now() < wait_until {
        std::thread::sleep(Duration::from_millis(10));
    }
    let period = Duration::from_micros(period_us);
    let start = Instant::now();
    for seq in 1..=count {
        let mut s = payload(seq);
        s.header.stamp_ns = monotonic_ns();
        ipc::send(&port, s)?;
        // Absolute release times: no drift over a long run.
        let next = start + period * seq as u32;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    // The last samples still in flight to the link.
    std::thread::sleep(Duration::from_millis(500));
    println!("{{\"published\":{count}}}");
    Ok(())
}

fn percentile(sorted: &[u64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i] as f64 / 1000.0
}

fn subscribe(service: &str, count: u64, timeout_s: f64) -> Result<(), String> {
    let node = create_node("etna_link_probe_sub")?;
    let port = ipc::subscriber::<PlatformState>(&node, service)?;
    let end = Instant::now() + Duration::from_secs_f64(timeout_s);
    let (mut received, mut corrupt, mut last_seq) = (0u64, 0u64, 0u64);
    let mut latency_ns = Vec::with_capacity(count as usize);
    while received < count && Instant::now() < end {
        match port.receive() {
            Ok(Some(sample)) => {
                let now = monotonic_ns();
                let s: PlatformState = *sample.payload();
                let mut expected = payload(s.header.seq);
                expected.header.stamp_ns = s.header.stamp_ns;
                if s != expected || s.validate().is_err() {
                    corrupt += 1;
                    continue;
                }
                received += 1;
                last_seq = last_seq.max(s.header.seq);
                latency_ns.push(now.saturating_sub(s.header.stamp_ns));
            }
            Ok(None) => std::thread::sleep(Duration::from_micros(100)),
            Err(e) => return Err(format!("receive on `{service}`: {e:?}")),
        }
    }
    latency_ns.sort_unstable();
    // Missing: sequence numbers up to the last one received that never came.
    let lost = last_seq.saturating_sub(received);
    println!(
        "{{\"received\":{received},\"lost\":{lost},\"corrupt\":{corrupt},\"last_seq\":{last_seq},\
         \"p50_us\":{:.1},\"p99_us\":{:.1},\"max_us\":{:.1}}}",
        percentile(&latency_ns, 0.5),
        percentile(&latency_ns, 0.99),
        percentile(&latency_ns, 1.0)
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    let r = match args.role {
        Role::Pub {
            service,
            count,
            period_us,
            wait_s,
        } => publish(&service, count, period_us, wait_s),
        Role::Sub {
            service,
            count,
            timeout_s,
        } => subscribe(&service, count, timeout_s),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("etna-link-probe: {e}");
            ExitCode::FAILURE
        }
    }
}
