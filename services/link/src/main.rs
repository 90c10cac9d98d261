//! etna-link: the link between the RTC and the OBC host (§2.1.3: the LRU's
//! real-time computer and on-board computer), iceoryx2's own cross-host
//! link — the tunnel of `iceoryx2-link` over the zenoh carrier — between
//! this host's iceoryx2 domain and the other hosts'.
//!
//! It forwards exactly the services named by `--allow` (the graph's
//! `[[host]] exports`, which etna-deploy passes), both ways: a service
//! published here is offered to the peers, one published there is mirrored
//! here. Samples cross as the bytes iceoryx2 holds, with no re-encoding.
//!
//! The loop wakes on the tunnel's own wake (the peers have data), on each
//! `--wake-on` event service (the HAL's tick on the RTC host, so that its
//! state leaves at once), and after `--poll-us` without either; each wake
//! propagates, and every `--discover-ms` it also discovers (services
//! appearing or going) until every `--allow` service is bridged, then every
//! `--settled-discover-ms`: a discovery lists every service of the domain,
//! and while it runs nothing is propagated (at 100 ms it was 1 % of the
//! round trips of a 1 kHz stream, and the link's whole p99). With
//! `--notify-arrivals` it notifies an event of this host once what the
//! peers sent is in the mirrors, so that a consumer here can wait for the
//! far side instead of polling. After handing on (zenoh's put, that
//! notification) it yields, so that the thread it woke runs before the rest
//! of its pass where both share a CPU and a priority. It ends on
//! SIGINT / SIGTERM, or after `--duration-s`, and prints what it carried.

use clap::Parser;
use etna_contracts::services::DIAG_PREFIX;
use etna_link::{all_bridged, bridge_hashes, open_link};
use etna_runtime::shutdown::ShutdownFlag;
use iceoryx2::prelude::*;
use iceoryx2::service::service_hash::ServiceHash;
use std::collections::BTreeSet;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Command line of etna-link.
#[derive(Debug, Parser)]
#[command(
    name = "etna-link",
    about = "Forward the graph's exported iceoryx2 services between hosts over zenoh"
)]
struct Args {
    /// This host's name (for its readiness service `etna/diag/link_<host>`).
    #[arg(long)]
    host: String,
    /// Zenoh endpoint to listen on, e.g. tcp/10.23.0.1:7447.
    #[arg(long)]
    listen: String,
    /// Zenoh endpoints of the other hosts' links (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// A service to forward (repeatable; at least one).
    #[arg(long, required = true)]
    allow: Vec<String>,
    /// An event service whose notifications wake the link (repeatable).
    #[arg(long)]
    wake_on: Vec<String>,
    /// An event service the link notifies once it has published what the
    /// peers sent into this host's mirrors (after each wake by the peers),
    /// for a process here that waits for the far side's samples instead of
    /// polling for them.
    #[arg(long)]
    notify_arrivals: Option<String>,
    /// Wake after this long with nothing else waking it, µs, and move
    /// what was published here without a `--wake-on` notification
    /// (iceoryx2's wait set waits in whole ms: at 100 µs the link still woke
    /// about once a ms). A timeout rather than an interval timer: one file
    /// descriptor and deadline fewer on every wake (traced, the median
    /// from the link's wake-up to zenoh's put went 14 → 13 µs).
    #[arg(long, default_value_t = 1000)]
    poll_us: u64,
    /// Discover services this often while an `--allow` service has no
    /// bridge yet, ms.
    #[arg(long, default_value_t = 100)]
    discover_ms: u64,
    /// Discover services this often once every `--allow` service is
    /// bridged, ms: a service that goes and comes back (its process
    /// restarted after the others left it) is bridged again within this.
    /// A discovery holds propagation while it lists the domain (15-24 ms
    /// with a whole graph's services, debug build): at 1 s, that delayed a
    /// 50 Hz command past its 40 ms watchdog up to four times in 10 s.
    #[arg(long, default_value_t = 30000)]
    settled_discover_ms: u64,
    /// SCHED_FIFO priority (best effort): a link starved of its CPU drops
    /// what arrives meanwhile (the zenoh carrier's inbox holds 64 samples
    /// per service, 64 ms of a 1 kHz stream).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// CPU to pin to (best effort).
    #[arg(long)]
    cpu: Option<usize>,
    /// Stop after this many seconds (0: until SIGINT / SIGTERM).
    #[arg(long, default_value_t = 0.0)]
    duration_s: f64,
}

/// `--wake-on` events the loop tells apart (which of them woke it).
const MAX_WAKE_ON: usize = 8;

fn run(args: &Args) -> Result<(), String> {
    for s in args
        .allow
        .iter()
        .chain(&args.wake_on)
        .chain(&args.notify_arrivals)
    {
        ServiceName::new(s).map_err(|e| format!("`{s}` is not a service name: {e:?}"))?;
    }
    if args.wake_on.len() > MAX_WAKE_ON {
        return Err(format!(
            "{} --wake-on events; at most {MAX_WAKE_ON}",
            args.wake_on.len()
        ));
    }
    if let Some(a) = &args.notify_arrivals {
        // Forwarded, its notifications would reach the other hosts; woken
        // by it, the link would wake itself on every arrival.
        if args.allow.contains(a) || args.wake_on.contains(a) {
            return Err(format!(
                "--notify-arrivals {a} is also an --allow or --wake-on service: it must be \
                 this host's own event"
            ));
        }
    }
    let stop = ShutdownFlag::install().map_err(|e| format!("signal handlers: {e}"))?;
    etna_runtime::realtime_setup::apply(
        &format!("etna-link {}", args.host),
        &etna_runtime::realtime_setup::RtRequest {
            priority: args.priority,
            cpu: args.cpu,
            mlock: true,
        },
    );
    let allowed: BTreeSet<String> = args.allow.iter().cloned().collect();
    let mut link = open_link(&args.host, &args.listen, &args.connect, allowed)?;
    let tunnel_wake = link
        .listener()
        .map_err(|e| format!("cannot create the link's wake listener: {e:?}"))?;
    let node = link.node();
    let mut wake_on = Vec::with_capacity(args.wake_on.len());
    for name in &args.wake_on {
        let service = node
            .service_builder(&ServiceName::new(name).map_err(|e| format!("{e:?}"))?)
            .event()
            .open_or_create()
            .map_err(|e| format!("cannot open event `{name}`: {e:?}"))?;
        wake_on.push(
            service
                .listener_builder()
                .create()
                .map_err(|e| format!("cannot listen on `{name}`: {e:?}"))?,
        );
    }
    let arrivals = args
        .notify_arrivals
        .as_deref()
        .map(|name| etna_runtime::ipc::notifier(node, name))
        .transpose()?;
    // Ready once it exists: what etna-deploy waits for before starting the
    // processes that read what the link brings.
    let ready_name = format!("{DIAG_PREFIX}link_{}", args.host);
    let _ready = node
        .service_builder(
            &ServiceName::new(&ready_name).map_err(|e| format!("`{ready_name}`: {e:?}"))?,
        )
        .event()
        .open_or_create()
        .map_err(|e| format!("cannot create `{ready_name}`: {e:?}"))?;
    // Signals are the shutdown flag's; iceoryx2's own handler would take
    // SIGTERM from it.
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("cannot create the wait set: {e:?}"))?;
    let tunnel_guard = waitset
        .attach_notification(&tunnel_wake)
        .map_err(|e| format!("wait set: {e:?}"))?;
    let mut guards = Vec::with_capacity(wake_on.len());
    for l in &wake_on {
        guards.push(
            waitset
                .attach_notification(l)
                .map_err(|e| format!("wait set: {e:?}"))?,
        );
    }
    println!(
        "etna-link {}: listening on {}, peers {:?}, forwarding {} services",
        args.host,
        args.listen,
        args.connect,
        args.allow.len()
    );
    let start = Instant::now();
    let wanted: Vec<[ServiceHash; 2]> = args
        .allow
        .iter()
        .map(|s| ServiceName::new(s).map(|n| bridge_hashes(&n)))
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{e:?}"))?;
    let (discover_every, settled_every) = (
        Duration::from_millis(args.discover_ms.max(1)),
        Duration::from_millis(args.settled_discover_ms.max(1)),
    );
    // Seconds since start when every allowed service was first bridged.
    let mut settled_at: Option<f64> = None;
    // Discoveries once settled, and the longest of them.
    let (mut settled_discoveries, mut settled_discover_max) = (0u64, Duration::ZERO);
    let mut last_discovery: Option<Instant> = None;
    let (mut wakes, mut discovery_errors, mut propagate_errors) = (0u64, 0u64, 0u64);
    // Wakes by what woke the link: the peers (the tunnel's wake), a
    // `--wake-on` event, or neither (the timeout).
    let (mut by_peers, mut by_events) = (0u64, 0u64);
    // The longest discovery and propagation: while either runs, arrivals
    // wait in the carrier's inbox (64 per service).
    let (mut discover_max, mut propagate_max) = (Duration::ZERO, Duration::ZERO);
    // Discoveries over 50 ms, and when the last one was (s since start).
    let (mut slow_discoveries, mut last_slow_s) = (0u64, 0.0f64);
    let poll = Duration::from_micros(args.poll_us.max(50));
    while !stop.requested() {
        if args.duration_s > 0.0 && start.elapsed().as_secs_f64() >= args.duration_s {
            break;
        }
        // Bounded: it wakes within poll_us (in whole ms) when nothing
        // woke it before.
        let (mut from_peers, mut fired) = (false, [false; MAX_WAKE_ON]);
        let _ = waitset.wait_and_process_once_with_timeout(
            |id| {
                from_peers |= id.has_event_from(&tunnel_guard);
                for (guard, f) in guards.iter().zip(fired.iter_mut()) {
                    *f |= id.has_event_from(guard);
                }
                CallbackProgression::Continue
            },
            poll,
        );
        let from_events = fired.iter().any(|f| *f);
        // An iceoryx2 event (iceoryx2-cal 0.10, `drain_events`) is left
        // "notified" with nothing to read when a notification lands while
        // its listener empties it: its file descriptor is then never ready
        // again, later notifications do not write, and only a `try_wait`
        // re-arms it. zenoh's threads notify the tunnel's wake
        // concurrently, and on the OBC it stuck within the first second
        // (14 of 9665 wakes by the peers in a 10 s run; the RTC's samples
        // waited for the next interval, p50 0.72 ms late at the recorder):
        // it is emptied on every wake. A `--wake-on` event, one notifier,
        // when it fired and on every wake nothing else caused (the
        // timeout: at most one per `--poll-us`; a listener's `try_wait`
        // costs 6-37 µs here, too much for every wake).
        //
        // What woke it goes out before the wakes are emptied: emptied
        // first, the RTC link's loop took 26 µs from its wake to zenoh's
        // put, 11 µs this way (perf sched, link_bench --smoke). A
        // propagation after the emptying moves what a notification landing
        // in between announced.
        if link.propagate().is_err() {
            propagate_errors += 1;
        }
        // The peers' samples are in the mirrors now (iceoryx2's publish
        // comes before this in the pass): a waiting consumer finds them.
        if from_peers {
            if let Some(n) = &arrivals {
                let _ = n.notify();
            }
        }
        // What it handed on (zenoh's transmit thread, a consumer here) runs
        // before the rest of this pass when it shares this CPU and this
        // priority: SCHED_FIFO would otherwise keep it waiting behind the
        // emptying and the second propagation (15-25 µs a hop, traced).
        std::thread::yield_now();
        // What a process here published while it yielded (the echo of what
        // this pass brought) goes out before the wakes are emptied: after
        // them, 23 µs from that publish to zenoh's transmit (traced).
        let t = Instant::now();
        if link.propagate().is_err() {
            propagate_errors += 1;
        }
        propagate_max = propagate_max.max(t.elapsed());
        std::thread::yield_now();
        // The peers' pushes since the wait set looked (the tunnel's wake
        // counts them): beyond the one that woke it, what landed after the
        // first pass (or with it: then one notification too many).
        let pushes = tunnel_wake.try_wait(|_| {}).unwrap_or(0);
        let landed_since = pushes > u64::from(from_peers);
        for (listener, f) in wake_on.iter().zip(fired) {
            if f || !(from_peers || from_events) {
                let _ = listener.try_wait(|_| {});
            }
        }
        wakes += 1;
        by_peers += u64::from(from_peers);
        by_events += u64::from(from_events);
        let every = if settled_at.is_some() && all_bridged(&link, &wanted) {
            settled_every
        } else {
            discover_every
        };
        if last_discovery.is_none_or(|t| t.elapsed() >= every) {
            // What arrived goes out first: a discovery that opens bridges
            // takes up to ~0.2 s (debug build), meanwhile arrivals queue.
            if link.propagate().is_err() {
                propagate_errors += 1;
            }
            let t = Instant::now();
            if link.discover().is_err() {
                discovery_errors += 1;
            }
            let took = t.elapsed();
            discover_max = discover_max.max(took);
            if settled_at.is_some() {
                settled_discoveries += 1;
                settled_discover_max = settled_discover_max.max(took);
            }
            if took > Duration::from_millis(50) {
                slow_discoveries += 1;
                last_slow_s = start.elapsed().as_secs_f64();
            }
            last_discovery = Some(Instant::now());
            if settled_at.is_none() && all_bridged(&link, &wanted) {
                settled_at = Some(start.elapsed().as_secs_f64());
            }
        }
        // What landed after the first pass and before the emptying.
        if landed_since {
            if link.propagate().is_err() {
                propagate_errors += 1;
            }
            if let Some(n) = &arrivals {
                let _ = n.notify();
            }
        }
    }
    let settled = match settled_at {
        Some(s) => format!(
            "all {} services bridged at {s:.2} s, then {settled_discoveries} discoveries \
             (longest {:.2} ms)",
            wanted.len(),
            settled_discover_max.as_secs_f64() * 1e3
        ),
        None => format!(
            "not all {} services bridged ({} are)",
            wanted.len(),
            wanted
                .iter()
                .filter(|h| h.iter().any(|h| link.bridges().contains(h)))
                .count()
        ),
    };
    println!(
        "etna-link {}: {wakes} wakes in {:.1} s ({by_peers} by the peers, {by_events} by events), {settled}; longest discovery {:.1} ms \
         ({slow_discoveries} over 50 ms, the last at {last_slow_s:.1} s), propagation {:.1} ms; errors: {discovery_errors} discovery, {propagate_errors} propagation",
        args.host,
        start.elapsed().as_secs_f64(),
        discover_max.as_secs_f64() * 1e3,
        propagate_max.as_secs_f64() * 1e3
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("etna-link {}: {e}", args.host);
            ExitCode::from(etna_runtime::service::BAD_INPUT)
        }
    }
}
