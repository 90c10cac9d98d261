//! RTC ↔ OBC round trips on one veth link between two network namespaces
//! (`etna_netns::TwoHosts`, each "host" with a private /dev/shm), four
//! ways in the same run:
//!
//! 1. **etna-link**: a 256-byte `etna.PlatformState` published on the RTC,
//!    carried by the RTC's link to the OBC's, echoed there by a process on
//!    another service, carried back (`etna-link-probe ping` / `echo`; each
//!    wakes its host's link by an event, as the HAL's tick does, and waits
//!    on its link's arrival notification, as raw zenoh's probes wait on
//!    their subscriber's channel);
//! 2. **raw zenoh**: the same 256 bytes put and echoed by two zenoh peers
//!    (this binary's `zenoh-ping` / `zenoh-echo` roles), no iceoryx2;
//! 3. **UDP**: the same 256 bytes sent and echoed over a UDP socket
//!    (`udp-ping` / `udp-echo`);
//! 4. **the link inside the probes' processes** (a reference, not how etna
//!    deploys): each probe holds its host's link (`--embed-listen`) and
//!    propagates on its own thread right after it publishes and when the
//!    peers' data wakes it, so no etna-link process stands between the
//!    probe and zenoh. It separates what iceoryx2's link itself costs from
//!    what etna-link's process hop on each host adds (a wake-up of the
//!    link by the publisher, one of the subscriber by the link); etna keeps
//!    the hop because it keeps zenoh's threads, allocations and blocking
//!    puts out of the real-time processes (docs/architecture.md).
//!
//! One round trip per ms, every side at SCHED_FIFO 60 (the links'
//! priority), the RTC's processes on CPU 0 and the OBC's on CPU 1; rounds
//! of the four in turn: 5 × 2000 round trips (full), 3 × 1000
//! (`--quick`), 1 × 200 (`--smoke`). The budget: the link's p50 and p99 at
//! most 1.5 × raw zenoh's, the median of the rounds' ratios. Without
//! namespaces here (not root, no iproute2) it says why and reports nothing
//! measured.

use clap::{Parser, Subcommand};
use etna_netns::{TwoHosts, OBC_ADDRESS, RTC_ADDRESS};
use etna_perf::bench_line::{emit, last_json_line};
use serde_json::{json, Value};
use std::net::UdpSocket;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    about = "RTC↔OBC round trip through etna-link, against raw zenoh and UDP, on one veth link"
)]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    /// A side of one measurement, run inside a namespace (internal).
    #[command(subcommand)]
    role: Option<Role>,
}

#[derive(Subcommand, Debug)]
enum Role {
    ZenohPing {
        #[arg(long)]
        listen: String,
        #[arg(long)]
        connect: String,
        #[arg(long)]
        count: u64,
    },
    ZenohEcho {
        #[arg(long)]
        listen: String,
        #[arg(long)]
        connect: String,
        #[arg(long)]
        timeout_s: f64,
    },
    UdpPing {
        #[arg(long)]
        to: String,
        #[arg(long)]
        count: u64,
    },
    UdpEcho {
        #[arg(long)]
        bind: String,
        #[arg(long)]
        timeout_s: f64,
    },
}

const PAYLOAD: usize = 256;
const PERIOD: Duration = Duration::from_millis(1);

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let r = match &args.role {
        Some(role) => run_role(role),
        None => run(&args),
    };
    match r {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("link_bench: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn percentiles(mut ns: Vec<u64>, lost: u64) -> String {
    ns.sort_unstable();
    let sorted: Vec<f64> = ns.iter().map(|&x| x as f64).collect();
    let q = |q: f64| {
        if sorted.is_empty() {
            0.0
        } else {
            etna_perf::call_times::percentile(&sorted, q) / 1e3
        }
    };
    format!(
        "{{\"round_trips\":{},\"lost\":{lost},\"corrupt\":0,\"p50_us\":{:.1},\"p99_us\":{:.1},\"max_us\":{:.1}}}",
        ns.len(),
        q(0.5),
        q(0.99),
        q(1.0)
    )
}

fn zenoh_session(listen: &str, connect: &str) -> Result<zenoh::Session, String> {
    use zenoh::Wait;
    let mut c = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", format!("[{listen:?}]")),
        ("connect/endpoints", format!("[{connect:?}]")),
        ("scouting/multicast/enabled", "false".to_string()),
        // etna-link's own transmit queue (services/link/src/main.rs), so
        // that the two zenoh sessions differ in nothing but the link.
        ("transport/link/tx/queue/size/data", "16".to_string()),
        (
            "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
            "20000".to_string(),
        ),
    ] {
        c.insert_json5(k, &v)
            .map_err(|e| format!("zenoh config {k}: {e}"))?;
    }
    zenoh::open(c)
        .wait()
        .map_err(|e| format!("zenoh session: {e}"))
}

fn run_role(role: &Role) -> Result<(), String> {
    use zenoh::Wait;
    match role {
        Role::ZenohPing {
            listen,
            connect,
            count,
        } => {
            let s = zenoh_session(listen, connect)?;
            let publisher = s
                .declare_publisher("etna/bench/ping")
                .wait()
                .map_err(|e| e.to_string())?;
            let sub = s
                .declare_subscriber("etna/bench/pong")
                .wait()
                .map_err(|e| e.to_string())?;
            let mut buf = [0u8; PAYLOAD];
            // Until the echo answers.
            let ready = Instant::now() + Duration::from_secs(15);
            loop {
                publisher
                    .put(buf.to_vec())
                    .wait()
                    .map_err(|e| e.to_string())?;
                if sub
                    .recv_timeout(Duration::from_millis(100))
                    .ok()
                    .flatten()
                    .is_some()
                {
                    break;
                }
                if Instant::now() > ready {
                    return Err("no zenoh echo within 15 s".into());
                }
            }
            while sub.try_recv().ok().flatten().is_some() {}
            let (mut rtt, mut lost) = (Vec::with_capacity(*count as usize), 0u64);
            let start = Instant::now();
            for seq in 1..=*count {
                buf[..8].copy_from_slice(&seq.to_le_bytes());
                let t0 = Instant::now();
                publisher
                    .put(buf.to_vec())
                    .wait()
                    .map_err(|e| e.to_string())?;
                loop {
                    match sub.recv_timeout(Duration::from_millis(100)) {
                        Ok(Some(sample)) => {
                            let bytes = sample.payload().to_bytes();
                            if bytes.len() >= 8 && bytes[..8] == seq.to_le_bytes() {
                                rtt.push(t0.elapsed().as_nanos() as u64);
                                break;
                            }
                        }
                        _ => {
                            lost += 1;
                            break;
                        }
                    }
                }
                if let Some(d) =
                    (start + PERIOD * seq as u32).checked_duration_since(Instant::now())
                {
                    std::thread::sleep(d);
                }
            }
            println!("{}", percentiles(rtt, lost));
            Ok(())
        }
        Role::ZenohEcho {
            listen,
            connect,
            timeout_s,
        } => {
            let s = zenoh_session(listen, connect)?;
            let publisher = s
                .declare_publisher("etna/bench/pong")
                .wait()
                .map_err(|e| e.to_string())?;
            let sub = s
                .declare_subscriber("etna/bench/ping")
                .wait()
                .map_err(|e| e.to_string())?;
            let end = Instant::now() + Duration::from_secs_f64(*timeout_s);
            while Instant::now() < end {
                if let Ok(Some(sample)) = sub.recv_timeout(Duration::from_millis(100)) {
                    let bytes = sample.payload().to_bytes().into_owned();
                    publisher.put(bytes).wait().map_err(|e| e.to_string())?;
                }
            }
            Ok(())
        }
        Role::UdpPing { to, count } => {
            let socket = UdpSocket::bind(format!("{RTC_ADDRESS}:0")).map_err(|e| e.to_string())?;
            socket.connect(to).map_err(|e| e.to_string())?;
            socket
                .set_read_timeout(Some(Duration::from_millis(100)))
                .map_err(|e| e.to_string())?;
            let (mut buf, mut back) = ([0u8; PAYLOAD], [0u8; PAYLOAD]);
            let (mut rtt, mut lost) = (Vec::with_capacity(*count as usize), 0u64);
            let start = Instant::now();
            for seq in 1..=*count {
                buf[..8].copy_from_slice(&seq.to_le_bytes());
                let t0 = Instant::now();
                let _ = socket.send(&buf);
                match socket.recv(&mut back) {
                    Ok(n) if n >= 8 && back[..8] == seq.to_le_bytes() => {
                        rtt.push(t0.elapsed().as_nanos() as u64)
                    }
                    _ => lost += 1,
                }
                if let Some(d) =
                    (start + PERIOD * seq as u32).checked_duration_since(Instant::now())
                {
                    std::thread::sleep(d);
                }
            }
            println!("{}", percentiles(rtt, lost));
            Ok(())
        }
        Role::UdpEcho { bind, timeout_s } => {
            let socket = UdpSocket::bind(bind).map_err(|e| format!("bind {bind}: {e}"))?;
            socket
                .set_read_timeout(Some(Duration::from_millis(100)))
                .map_err(|e| e.to_string())?;
            let end = Instant::now() + Duration::from_secs_f64(*timeout_s);
            let mut buf = [0u8; 2048];
            while Instant::now() < end {
                if let Ok((n, from)) = socket.recv_from(&mut buf) {
                    let _ = socket.send_to(&buf[..n], from);
                }
            }
            Ok(())
        }
    }
}

/// Runs `ping` on the RTC and `echo` on the OBC (started first); the
/// ping's JSON line.
fn pair(hosts: &TwoHosts, echo: &str, ping: &str, what: &str) -> Result<Value, String> {
    let spawn = |ns: &str, script: &str| {
        // Each host on a CPU of its own, as two computers are: left to
        // float, the RTC's and the OBC's threads share both CPUs, and a
        // wake-up that crosses to the other CPU (tens of µs on this VM)
        // falls on every hop of the chain (link / zenoh p99 3.65 against
        // 1.84 pinned, in one session).
        let cpu = if ns == hosts.rtc { 0 } else { 1 };
        let script = format!("taskset -cp {cpu} $$ > /dev/null 2>&1; {script}");
        let mut c = hosts.on(ns, &script);
        // A group of its own: the host's link goes with it.
        c.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        c.spawn().map_err(|e| format!("{what}: {e}"))
    };
    let kill_group = |child: &std::process::Child| {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(-(child.id() as i32)),
            nix::sys::signal::Signal::SIGKILL,
        );
    };
    let mut echo = spawn(&hosts.obc, echo)?;
    std::thread::sleep(Duration::from_millis(500));
    let ping = spawn(&hosts.rtc, ping)?;
    let ping_id = ping.id();
    let out = ping
        .wait_with_output()
        .map_err(|e| format!("{what}: {e}"))?;
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(-(ping_id as i32)),
        nix::sys::signal::Signal::SIGKILL,
    );
    kill_group(&echo);
    let _ = echo.wait();
    let stdout = String::from_utf8_lossy(&out.stdout);
    last_json_line(&stdout).ok_or_else(|| {
        format!(
            "{what}: no result ({}):\n{stdout}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        )
    })
}

/// SCHED_FIFO priority of every side of every measurement: the links'
/// own (etna-deploy's `LINK_PRIORITY`), so that neither path competes with
/// the machine's other work and the comparison is between the paths only.
const BENCH_PRIORITY: u8 = 60;

/// The event each host's link notifies once the far side's samples are in
/// its mirrors (`etna-link --notify-arrivals`), on which the probes wait as
/// raw zenoh's wait on their subscriber's channel.
const ARRIVALS: &str = "etna/bench/arrivals";

/// The median of `v` (NaN for none).
fn median(v: Vec<f64>) -> f64 {
    etna_perf::jitter_rounds::median(v).unwrap_or(f64::NAN)
}

fn run(args: &Args) -> Result<(), String> {
    // Rounds of the four paths in turn, so that a slow phase of the
    // machine falls on all of them; the ratios are the rounds' median.
    let (rounds, count): (usize, u64) = args.mode.pick((5, 2000), (3, 1000), (1, 200));
    let timeout_s = count as f64 / 1000.0 + 25.0;
    let me = std::env::current_exe().map_err(|e| e.to_string())?;
    let sibling = |name: &str| -> PathBuf { me.with_file_name(name) };
    let (link, probe) = (sibling("etna-link"), sibling("etna-link-probe"));
    let hosts = match TwoHosts::new("lb") {
        Ok(h) => h,
        Err(why) => {
            let v = json!({
                "bench": "link",
                "title": "RTC↔OBC round trip: etna-link vs raw zenoh vs UDP",
                "markdown": format!("Not measured: no two network namespaces here ({why}).\n"),
                "skipped": format!("no two network namespaces here ({why})"),
            });
            emit(&v, args.mode.json);
            return Ok(());
        }
    };
    // The links hold it as SCHED_FIFO processes do; held here, it holds for
    // the zenoh and UDP rounds too (a halted CPU costs tens of µs a wake).
    let wake_latency = match etna_runtime::realtime_setup::hold_zero_wake_latency() {
        Ok(()) => {
            "CPUs kept out of deep idle states (/dev/cpu_dma_latency 0) throughout".to_string()
        }
        Err(e) => format!("CPUs' idle states not held: {e}"),
    };
    let fifo = format!("chrt -f {BENCH_PRIORITY}");
    let link_on = |host: &str, me_at: &str, peer: &str, wake: &str| {
        format!(
            "{} --host {host} --listen tcp/{me_at}:7447 --connect tcp/{peer}:7447 \
             --allow etna/bench/ping --allow etna/bench/pong --wake-on {wake} --notify-arrivals {ARRIVALS} --priority {BENCH_PRIORITY} \
             --duration-s {timeout_s} > /dev/null 2>&1 &",
            link.display()
        )
    };
    let one_round = || -> Result<[Value; 4], String> {
        let link_v = pair(
            &hosts,
            &format!(
                "{} sleep 1; exec {fifo} {} echo --in etna/bench/ping --out etna/bench/pong --notify etna/bench/wake --wait-on {ARRIVALS} --timeout-s {timeout_s}",
                link_on("obc", OBC_ADDRESS, RTC_ADDRESS, "etna/bench/wake"),
                probe.display()
            ),
            &format!(
                "{} sleep 1; {fifo} {} ping --out etna/bench/ping --in etna/bench/pong --notify etna/bench/wake --wait-on {ARRIVALS} --count {count}",
                link_on("rtc", RTC_ADDRESS, OBC_ADDRESS, "etna/bench/wake"),
                probe.display()
            ),
            "etna-link",
        )?;
        let zenoh_v = pair(
            &hosts,
            &format!(
                "exec {fifo} {} zenoh-echo --listen tcp/{OBC_ADDRESS}:7448 --connect tcp/{RTC_ADDRESS}:7448 --timeout-s {timeout_s}",
                me.display()
            ),
            &format!(
                "exec {fifo} {} zenoh-ping --listen tcp/{RTC_ADDRESS}:7448 --connect tcp/{OBC_ADDRESS}:7448 --count {count}",
                me.display()
            ),
            "raw zenoh",
        )?;
        let udp_v = pair(
            &hosts,
            &format!(
                "exec {fifo} {} udp-echo --bind {OBC_ADDRESS}:7449 --timeout-s {timeout_s}",
                me.display()
            ),
            &format!(
                "exec {fifo} {} udp-ping --to {OBC_ADDRESS}:7449 --count {count}",
                me.display()
            ),
            "UDP",
        )?;
        let embedded_v = pair(
            &hosts,
            &format!(
                "exec {fifo} {} echo --in etna/bench/ping --out etna/bench/pong --embed-listen tcp/{OBC_ADDRESS}:7450 --embed-connect tcp/{RTC_ADDRESS}:7450 --timeout-s {timeout_s}",
                probe.display()
            ),
            &format!(
                "exec {fifo} {} ping --out etna/bench/ping --in etna/bench/pong --embed-listen tcp/{RTC_ADDRESS}:7450 --embed-connect tcp/{OBC_ADDRESS}:7450 --count {count}",
                probe.display()
            ),
            "embedded link",
        )?;
        Ok([link_v, zenoh_v, udp_v, embedded_v])
    };
    let mut measured = Vec::with_capacity(rounds);
    for _ in 0..rounds {
        measured.push(one_round()?);
    }
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let mut md = format!(
        "Two network namespaces on one veth link, each host with a private /dev/shm; {rounds} round(s) of \
         link, raw zenoh, UDP and the link inside the probes' processes in turn, each {count} round trips of 256 bytes, one per ms, every side at \
         SCHED_FIFO {BENCH_PRIORITY}, {wake_latency} ({}), \
         the RTC's processes on CPU 0 and the OBC's on CPU 1.\n\n\
         | round | path | round trips | lost | p50 µs | p99 µs | max µs |\n|---|---|---|---|---|---|---|\n",
        if args.mode.smoke { "smoke: debug build, zenoh unoptimised" } else { "release build" }
    );
    for (i, round) in measured.iter().enumerate() {
        for (name, v) in [
            "etna-link (iceoryx2 → link → zenoh → link → iceoryx2, twice)",
            "raw zenoh pub/sub",
            "UDP",
            "link in the probes' own processes (no etna-link process)",
        ]
        .iter()
        .zip(round)
        {
            md.push_str(&format!(
                "| {} | {name} | {} | {} | {:.0} | {:.0} | {:.0} |\n",
                i + 1,
                v["round_trips"],
                v["lost"],
                f(v, "p50_us"),
                f(v, "p99_us"),
                f(v, "max_us")
            ));
        }
    }
    // Path `path` over path `over`, the median of the rounds' ratios.
    let ratio_of = |path: usize, over: usize, k: &str| {
        median(
            measured
                .iter()
                .map(|r| f(&r[path], k) / f(&r[over], k))
                .collect(),
        )
    };
    let ratio = |over: usize, k: &str| ratio_of(0, over, k);
    let (r50, r99) = (ratio(1, "p50_us"), ratio(1, "p99_us"));
    md.push_str(&format!(
        "\nLink / raw zenoh, median of the rounds: p50 {r50:.2}, p99 {r99:.2} (budget ≤ 1.5); link / UDP p50 {:.2}. \
         The link inside the probes' own processes (a reference: what iceoryx2's link costs without \
         etna-link's process hop on each host) / raw zenoh: p50 {:.2}, p99 {:.2}.\n",
        ratio(2, "p50_us"),
        ratio_of(3, 1, "p50_us"),
        ratio_of(3, 1, "p99_us")
    ));
    // The in-process link's propagation after each publish, in the
    // publishing thread: what a HAL's cycle would spend with it inside.
    let propagation = |k: &str| {
        measured
            .iter()
            .map(|r| f(&r[3], k))
            .fold(f64::NAN, f64::max)
    };
    md.push_str(&format!(
        "Inside the probe, the link's propagation after each publish (through zenoh's put) held the \
         publishing thread p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs (worst round): what a HAL's \
         1 kHz cycle would spend on it with the link inside, besides the discoveries.\n",
        propagation("propagate_p50_us"),
        propagation("propagate_p99_us"),
        propagation("propagate_max_us")
    ));
    let path = |i: usize| Value::Array(measured.iter().map(|r| r[i].clone()).collect());
    let v = json!({
        "bench": "link",
        "title": "RTC↔OBC round trip: etna-link vs raw zenoh vs UDP",
        "markdown": md,
        "link": path(0),
        "zenoh": path(1),
        "udp": path(2),
        "embedded_link": path(3),
        "budgets": [
            {"what": "link round trip p50 / raw zenoh", "value": r50, "budget": "≤ 1.5", "met": r50 <= 1.5},
            {"what": "link round trip p99 / raw zenoh", "value": r99, "budget": "≤ 1.5", "met": r99 <= 1.5},
        ],
    });
    drop(hosts);
    emit(&v, args.mode.json);
    Ok(())
}
