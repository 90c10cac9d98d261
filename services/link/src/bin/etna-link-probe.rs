//! etna-link-probe: one end of a measurement across the link. `pub`
//! publishes `etna.PlatformState` samples (the RTC → OBC stream of every
//! tick) on a service at a fixed period, each stamped with its sequence
//! number and CLOCK_MONOTONIC; `sub` receives them and prints, as one JSON
//! line, how many came, how many sequence numbers are missing, the first
//! and the last that came, how many were corrupt (not what `pub` sent),
//! and the one-way latency (receive − stamp: meaningful where both ends
//! share a clock, as two network namespaces of one machine do). `ping`
//! and `echo` measure round trips through two links
//! (perf/src/bin/link_bench.rs), where no shared clock is needed; with
//! `--embed-listen` each holds its host's link itself, the benchmark's
//! reference path with no etna-link process.

use clap::{Parser, Subcommand};
use etna_contracts::{flags, PlatformState, Sample, SourceId};
use etna_link::{all_bridged, bridge_hashes, open_link, ZenohLink};
use etna_runtime::cli::{non_negative_seconds, positive_seconds};
use etna_runtime::ipc::{self, create_node};
use etna_runtime::monotonic_ns;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::PortFactory;
use iceoryx2::prelude::ServiceName;
use iceoryx2::service::service_hash::ServiceHash;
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
        /// Wait this long for a subscriber (the link's mirror) first, s
        /// (0: publish at once).
        #[arg(long, default_value_t = 10.0, value_parser = non_negative_seconds)]
        wait_s: f64,
    },
    /// Round trips: publish on `--out`, wait for the echo on `--in`, `--count`
    /// times, one every `--period-us`; prints the round-trip percentiles.
    Ping {
        #[arg(long)]
        out: String,
        #[arg(long = "in")]
        input: String,
        #[arg(long)]
        count: u64,
        #[arg(long, default_value_t = 1000)]
        period_us: u64,
        /// Give up on one echo after this long, ms (counted as lost).
        #[arg(long, default_value_t = 100)]
        echo_timeout_ms: u64,
        #[command(flatten)]
        ends: Ends,
    },
    /// Republish every sample of `--in` on `--out` until `--timeout-s`.
    Echo {
        #[arg(long = "in")]
        input: String,
        #[arg(long)]
        out: String,
        #[arg(long, default_value_t = 30.0, value_parser = positive_seconds)]
        timeout_s: f64,
        #[command(flatten)]
        ends: Ends,
    },
    /// Receive until sample `--count` came or `--timeout-s` passed.
    Sub {
        #[arg(long)]
        service: String,
        #[arg(long)]
        count: u64,
        #[arg(long, default_value_t = 30.0, value_parser = positive_seconds)]
        timeout_s: f64,
        #[command(flatten)]
        arrivals: Arrivals,
    },
}

/// The host's link held in this process (the benchmark's embedded
/// variant): no etna-link process on this host; the probe propagates
/// right after it publishes and when the link's wake fires, on its own
/// thread, so that no other thread is woken between the probe and zenoh.
#[derive(Debug, clap::Args)]
struct Embed {
    /// Zenoh endpoint of this process's own link (with `--embed-connect`).
    #[arg(long, requires = "embed_connect")]
    embed_listen: Option<String>,
    /// Zenoh endpoint of the far host's link.
    #[arg(long, requires = "embed_listen")]
    embed_connect: Option<String>,
}

/// How a round-trip probe meets its host's link: the event it notifies
/// after each publish, how it learns that the far side's samples came, or
/// the link in its own process.
#[derive(Debug, clap::Args)]
struct Ends {
    /// Notify this event service after each publish (the link's wake).
    #[arg(long)]
    notify: Option<String>,
    #[command(flatten)]
    arrivals: Arrivals,
    #[command(flatten)]
    embed: Embed,
}

/// How the probe learns that the far side's samples came, when the link
/// is not in its process.
#[derive(Debug, clap::Args)]
struct Arrivals {
    /// Wait on this event service, which the host's etna-link notifies once
    /// it has published what the peers sent (its `--notify-arrivals`);
    /// without it, poll every 20 µs.
    #[arg(long)]
    wait_on: Option<String>,
}

/// What the probe blocks on between two looks at its subscriber.
enum Waiting {
    /// Sleep 20 µs.
    Poll,
    /// The host's etna-link's arrival notifications.
    Arrivals(Box<ipc::IpcListener>),
    /// The link in this process: its wake, then a propagation.
    Embedded(Box<EmbeddedLink>),
}

impl Waiting {
    fn new(
        node: &ipc::IpcNode,
        arrivals: &Arrivals,
        embedded: Option<EmbeddedLink>,
    ) -> Result<Self, String> {
        Ok(match (embedded, &arrivals.wait_on) {
            (Some(_), Some(name)) => {
                return Err(format!(
                    "--wait-on {name} and --embed-listen: the link in this process wakes it"
                ))
            }
            (Some(e), None) => Self::Embedded(Box::new(e)),
            (None, Some(name)) => Self::Arrivals(Box::new(ipc::listener(node, name)?)),
            (None, None) => Self::Poll,
        })
    }

    /// Blocks at most `timeout` (10 ms at most: the caller checks its
    /// deadline); whether it waited for arrival notifications and none came
    /// within it (false when polling or with the link in this process).
    fn wait(&mut self, timeout: Duration) -> bool {
        let timeout = timeout.min(Duration::from_millis(10));
        match self {
            Self::Poll => {
                std::thread::sleep(timeout.min(Duration::from_micros(20)));
                false
            }
            // A `timed_wait` empties the event and re-arms it each call. It
            // can also return at once with nothing (a notification that
            // landed while the last one emptied it): not a timeout.
            Self::Arrivals(l) => {
                let (start, mut notified) = (Instant::now(), false);
                let _ = l.timed_wait(|_| notified = true, timeout);
                !notified && start.elapsed() >= timeout
            }
            Self::Embedded(e) => {
                e.wait(timeout);
                false
            }
        }
    }

    /// The link in this process, if it is.
    fn embedded(&mut self) -> Option<&mut EmbeddedLink> {
        match self {
            Self::Embedded(e) => Some(e),
            _ => None,
        }
    }
}

/// A link held in the probe's process, with its wake.
struct EmbeddedLink {
    link: ZenohLink,
    /// The two services, as the bridges know them.
    wanted: Vec<[ServiceHash; 2]>,
    wake: Listener<iceoryx2::service::local_threadsafe::Service>,
    last_discovery: Instant,
}

impl EmbeddedLink {
    /// The link forwarding `services`, or none without `--embed-listen`.
    fn open(embed: &Embed, host: &str, services: [&str; 2]) -> Result<Option<Self>, String> {
        let (Some(listen), Some(connect)) = (&embed.embed_listen, &embed.embed_connect) else {
            return Ok(None);
        };
        let allowed = services.iter().map(|s| s.to_string()).collect();
        let wanted = services
            .iter()
            .map(|s| {
                ServiceName::new(s)
                    .map(|n| bridge_hashes(&n))
                    .map_err(|e| format!("`{s}` is not a service name: {e:?}"))
            })
            .collect::<Result<_, _>>()?;
        let mut link = open_link(host, listen, std::slice::from_ref(connect), allowed)?;
        let wake = link
            .listener()
            .map_err(|e| format!("the embedded link's wake: {e:?}"))?;
        let _ = link.discover();
        Ok(Some(Self {
            link,
            wanted,
            wake,
            last_discovery: Instant::now(),
        }))
    }

    /// Moves what is pending both ways; until both services are bridged
    /// (the far side offers what it publishes), also discovers every
    /// 100 ms. Never after: a discovery holds the thread for ms.
    fn propagate(&mut self) {
        if !all_bridged(&self.link, &self.wanted)
            && self.last_discovery.elapsed() >= Duration::from_millis(100)
        {
            let _ = self.link.discover();
            self.last_discovery = Instant::now();
        }
        let _ = self.link.propagate();
    }

    /// Waits at most `timeout` for the far side to send, then propagates.
    fn wait(&mut self, timeout: Duration) {
        // A `timed_wait` empties the wake and re-arms it each call (the
        // stuck wake of etna-link's loop is a wait set's).
        let _ = self.wake.timed_wait(|_| {}, timeout);
        self.propagate();
    }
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

fn notifier(
    node: &etna_runtime::ipc::IpcNode,
    name: Option<&str>,
) -> Result<Option<etna_runtime::ipc::IpcNotifier>, String> {
    name.map(|n| ipc::notifier(node, n)).transpose()
}

/// Waits (at most `timeout`) for the next sample on `sub`, blocking as
/// `waiting` says between looks.
fn next_sample(
    sub: &etna_runtime::ipc::Sub<PlatformState>,
    timeout: Duration,
    waiting: &mut Waiting,
) -> Result<Option<PlatformState>, String> {
    let end = Instant::now() + timeout;
    loop {
        match sub.receive() {
            Ok(Some(s)) => return Ok(Some(*s.payload())),
            Ok(None) => {
                let left = end.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return Ok(None);
                }
                waiting.wait(left);
            }
            Err(e) => return Err(format!("receive: {e:?}")),
        }
    }
}

fn ping(
    out: &str,
    input: &str,
    count: u64,
    period_us: u64,
    echo_timeout_ms: u64,
    ends: &Ends,
) -> Result<(), String> {
    let embedded = EmbeddedLink::open(&ends.embed, "rtc", [out, input])?;
    let node = create_node("etna_link_probe_ping")?;
    let mut waiting = Waiting::new(&node, &ends.arrivals, embedded)?;
    let port = ipc::publisher::<PlatformState>(&node, out)?;
    let sub = ipc::subscriber::<PlatformState>(&node, input)?;
    let wake = notifier(&node, ends.notify.as_deref())?;
    // Until the far end echoes: the links have mirrored both services.
    let ready_until = Instant::now() + Duration::from_secs(15);
    let mut ready = false;
    while !ready && Instant::now() < ready_until {
        ipc::send(&port, payload(0))?;
        if let Some(w) = &wake {
            let _ = w.notify();
        }
        if let Some(e) = waiting.embedded() {
            e.propagate();
        }
        ready = next_sample(&sub, Duration::from_millis(100), &mut waiting)?.is_some();
    }
    if !ready {
        return Err(format!("no echo on `{input}` within 15 s"));
    }
    while next_sample(&sub, Duration::from_millis(50), &mut waiting)?.is_some() {}
    let period = Duration::from_micros(period_us);
    let (mut rtt_ns, mut lost, mut corrupt) = (Vec::with_capacity(count as usize), 0u64, 0u64);
    // With the link in this process: how long its propagation after each
    // publish (through zenoh's put) held this thread, as it would hold a
    // HAL's cycle with the link inside it.
    let mut propagate_ns = Vec::with_capacity(count as usize);
    let start = Instant::now();
    for seq in 1..=count {
        let sent = payload(seq);
        let t0 = monotonic_ns();
        ipc::send(&port, sent)?;
        if let Some(w) = &wake {
            let _ = w.notify();
        }
        if let Some(e) = waiting.embedded() {
            let t = monotonic_ns();
            e.propagate();
            propagate_ns.push(monotonic_ns() - t);
        }
        let deadline = Instant::now() + Duration::from_millis(echo_timeout_ms);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match next_sample(&sub, left, &mut waiting)? {
                Some(s) if s.header.seq == seq => {
                    rtt_ns.push(monotonic_ns() - t0);
                    if s != sent {
                        corrupt += 1;
                    }
                    break;
                }
                // A late echo of an earlier round trip.
                Some(_) => continue,
                None => {
                    lost += 1;
                    break;
                }
            }
        }
        let next = start + period * seq as u32;
        if let Some(d) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
    }
    rtt_ns.sort_unstable();
    propagate_ns.sort_unstable();
    let propagation = if propagate_ns.is_empty() {
        String::new()
    } else {
        format!(
            ",\"propagate_p50_us\":{:.1},\"propagate_p99_us\":{:.1},\"propagate_max_us\":{:.1}",
            percentile(&propagate_ns, 0.5),
            percentile(&propagate_ns, 0.99),
            percentile(&propagate_ns, 1.0)
        )
    };
    println!(
        "{{\"round_trips\":{},\"lost\":{lost},\"corrupt\":{corrupt},\"p50_us\":{:.1},\"p99_us\":{:.1},\"max_us\":{:.1}{propagation}}}",
        rtt_ns.len(),
        percentile(&rtt_ns, 0.5),
        percentile(&rtt_ns, 0.99),
        percentile(&rtt_ns, 1.0)
    );
    Ok(())
}

fn echo(input: &str, out: &str, timeout_s: f64, ends: &Ends) -> Result<(), String> {
    let embedded = EmbeddedLink::open(&ends.embed, "obc", [input, out])?;
    let node = create_node("etna_link_probe_echo")?;
    let mut waiting = Waiting::new(&node, &ends.arrivals, embedded)?;
    let sub = ipc::subscriber::<PlatformState>(&node, input)?;
    let port = ipc::publisher::<PlatformState>(&node, out)?;
    let wake = notifier(&node, ends.notify.as_deref())?;
    let end = Instant::now() + Duration::from_secs_f64(timeout_s);
    let mut echoed = 0u64;
    while Instant::now() < end {
        if let Some(s) = next_sample(&sub, Duration::from_millis(100), &mut waiting)? {
            ipc::send(&port, s)?;
            if let Some(w) = &wake {
                let _ = w.notify();
            }
            if let Some(e) = waiting.embedded() {
                e.propagate();
            }
            echoed += 1;
        }
    }
    println!("{{\"echoed\":{echoed}}}");
    Ok(())
}

/// The nearest-rank q-quantile of ascending `sorted` ns, in µs: the
/// ⌈q·N⌉-th value (the first for q = 0), the project's one convention
/// (`etna_runtime::percentile`); 0 of nothing.
fn percentile(sorted: &[u64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1] as f64 / 1000.0
}

fn subscribe(service: &str, count: u64, timeout_s: f64, arrivals: &Arrivals) -> Result<(), String> {
    let node = create_node("etna_link_probe_sub")?;
    let port = ipc::subscriber::<PlatformState>(&node, service)?;
    let mut waiting = Waiting::new(&node, arrivals, None)?;
    let end = Instant::now() + Duration::from_secs_f64(timeout_s);
    let (mut received, mut corrupt, mut last_seq) = (0u64, 0u64, 0u64);
    // The first sequence number that came (0: none yet).
    let mut first_seq = 0u64;
    // Waits for an arrival notification that ended on their timeout while
    // the stream ran (from its first sample on): with `--wait-on`, the
    // samples that came without one.
    let mut waits_timed_out = 0u64;
    let mut latency_ns = Vec::with_capacity(count as usize);
    // Until the last sample came (one publisher: nothing comes after it).
    while last_seq < count && Instant::now() < end {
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
                if first_seq == 0 {
                    first_seq = s.header.seq;
                }
                last_seq = last_seq.max(s.header.seq);
                latency_ns.push(now.saturating_sub(s.header.stamp_ns));
            }
            Ok(None) => match &mut waiting {
                Waiting::Poll => std::thread::sleep(Duration::from_micros(100)),
                w => {
                    let left = end.saturating_duration_since(Instant::now());
                    if w.wait(left) && first_seq != 0 {
                        waits_timed_out += 1;
                    }
                }
            },
            Err(e) => return Err(format!("receive on `{service}`: {e:?}")),
        }
    }
    latency_ns.sort_unstable();
    // Missing: sequence numbers up to the last one received that never came.
    let lost = last_seq.saturating_sub(received);
    println!(
        "{{\"received\":{received},\"lost\":{lost},\"corrupt\":{corrupt},\"first_seq\":{first_seq},\"last_seq\":{last_seq},\"waits_timed_out\":{waits_timed_out},\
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
            arrivals,
        } => subscribe(&service, count, timeout_s, &arrivals),
        Role::Ping {
            out,
            input,
            count,
            period_us,
            echo_timeout_ms,
            ends,
        } => ping(&out, &input, count, period_us, echo_timeout_ms, &ends),
        Role::Echo {
            input,
            out,
            timeout_s,
            ends,
        } => echo(&input, &out, timeout_s, &ends),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("etna-link-probe: {e}");
            ExitCode::FAILURE
        }
    }
}
