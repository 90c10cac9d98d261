//! ethercat_emulator: the SubDevice emulator ([`etna_hal_ethercat::emulator`])
//! on a network interface, answering the EtherCAT frames that arrive
//! there, as the ring of drives would: run it on one end of a veth pair
//! (in a network namespace of its own) and the adapter on the other, and
//! the adapter uses its real raw-socket path.
//!
//! Faults are injected on stdin, one command per line:
//! `fault <slave> <error code>` (the drive goes to Fault through its fault
//! reaction; a fault reset clears it), `persistent <slave> <code>` (the
//! cause stays until `clear <slave>`), `cut <n>` (the cable pulled after
//! the first n SubDevices; `cut 8` restores it). It prints `ready` once
//! its socket is bound and, on stdout, a line per command applied.
//!
//! With `--scenario FILE` the drives' axes are hal_sim's simulator of that
//! scenario ([`simulated_axes`]), and the simulator's IMU, VO, ground
//! truth and bogie angles are published on `etna/sensors/*` as the
//! robot's off-bus sensor drivers would (`sensor_link`), each step's
//! samples just before the frame that carries the same step's drive
//! feedback; without it the axes are ideal integrators and no sensor is
//! published.
//!
//! The drives' distributed clocks run on the machine's CLOCK_MONOTONIC (the
//! MainDevice's clock on the other end of the pair), each off by its own
//! drift (`--clock-drift-ppm`, a crystal's few tens of ppm by default),
//! which the MainDevice's DC exchange has to compensate.
//!
//! `--veth-peer NAME` makes the veth pair itself (`NAME`, the adapter's end,
//! and `--interface`) in this network namespace and removes it at the end:
//! what `deploy/graphs/hw_emulated.toml` uses. A pair left by an emulator
//! that was killed is replaced; one of a running emulator is refused.
//!
//! It ends on SIGINT / SIGTERM, at end of `--duration-s`, or after
//! `--idle-s` without a frame (an emulator left behind by a test ends by
//! itself).

mod simulated_axes;

use clap::Parser;
use etna_hal::HardwareState;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::emulator::{identities, Emulator, Plant};
use etna_hal_ethercat::raw_socket::{RawSocket, MAX_FRAME};
use etna_hal_ethercat::sensor_link::SensorPublisher;
use etna_hal_ethercat::veth_ring::ip;
use etna_runtime::realtime_setup::{self, RtRequest};
use etna_runtime::shutdown::ShutdownFlag;
use simulated_axes::SimulatedAxes;
use std::io::BufRead;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// Command line of the emulator.
#[derive(Debug, Parser)]
#[command(
    name = "ethercat_emulator",
    about = "Answer EtherCAT frames on a network interface as the LRU's ring of eight CiA402 drives"
)]
struct Args {
    /// Network interface to answer on (one end of a veth pair).
    #[arg(long)]
    interface: String,
    /// The bus file whose SubDevices are emulated.
    #[arg(long, default_value = "config/ethercat/lru2.toml")]
    bus: PathBuf,
    /// Stop after this many seconds (0: run until killed).
    #[arg(long, default_value_t = 0.0)]
    duration_s: f64,
    /// Stop after this many seconds without a frame (0: never).
    #[arg(long, default_value_t = 30.0)]
    idle_s: f64,
    /// Move the axes by hal_sim's simulator of this scenario and publish
    /// its sensors on `etna/sensors/*` (ideal axes otherwise).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// The scenario's trajectory replaced by this CSV file (as for hal_sim).
    #[arg(long, requires = "scenario")]
    trajectory: Option<PathBuf>,
    /// Make the veth pair `NAME` ↔ `--interface` here, removed at the end.
    #[arg(long, value_name = "NAME")]
    veth_peer: Option<String>,
    /// CPU to pin to (best effort).
    #[arg(long)]
    cpu: Option<usize>,
    /// SCHED_FIFO priority (best effort).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    priority: Option<u8>,
    /// How fast each drive's distributed clock runs against the machine's
    /// clock, ppm, in ring order (comma-separated; the last repeats).
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "25,-40,10,-15,45,-30,5,-50"
    )]
    clock_drift_ppm: Vec<f64>,
}

/// `--clock-drift-ppm` for SubDevice `i`, ppb.
fn drift_ppb(drifts_ppm: &[f64], i: usize) -> i64 {
    let ppm = drifts_ppm
        .get(i)
        .or(drifts_ppm.last())
        .copied()
        .unwrap_or(0.0);
    (ppm * 1000.0).round() as i64
}

/// A fault-injection command of stdin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Injection {
    Fault { slave: usize, code: u16 },
    Persistent { slave: usize, code: u16 },
    Clear { slave: usize },
    Cut { after: usize },
}

fn parse_injection(line: &str, slaves: usize) -> Result<Injection, String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let slave = |w: Option<&&str>| -> Result<usize, String> {
        let s: usize = w
            .ok_or("missing slave")?
            .parse()
            .map_err(|_| "slave must be a ring position")?;
        if s >= slaves {
            return Err(format!("slave {s} beyond the ring of {slaves}"));
        }
        Ok(s)
    };
    let code = |w: Option<&&str>| -> Result<u16, String> {
        let w = w.ok_or("missing error code")?;
        let t = w.trim_start_matches("0x");
        u16::from_str_radix(t, if t.len() < w.len() { 16 } else { 10 })
            .map_err(|_| format!("error code `{w}` is not a u16"))
    };
    match words.first().copied() {
        Some("fault") => Ok(Injection::Fault {
            slave: slave(words.get(1))?,
            code: code(words.get(2))?,
        }),
        Some("persistent") => Ok(Injection::Persistent {
            slave: slave(words.get(1))?,
            code: code(words.get(2))?,
        }),
        Some("clear") => Ok(Injection::Clear {
            slave: slave(words.get(1))?,
        }),
        Some("cut") => Ok(Injection::Cut {
            after: words
                .get(1)
                .ok_or("missing n")?
                .parse()
                .map_err(|_| "n must be a count of SubDevices")?,
        }),
        _ => Err("expected fault | persistent | clear | cut".into()),
    }
}

fn stdin_lines() -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

/// The veth pair `peer` ↔ `interface`, removed on drop. Its alias names
/// the emulator's pid, so that a pair left by a killed one is recognised.
struct VethPair {
    peer: String,
}

impl VethPair {
    fn make(peer: &str, interface: &str) -> Result<Self, String> {
        let alias = |name: &str| {
            std::fs::read_to_string(format!("/sys/class/net/{name}/ifalias"))
                .ok()
                .map(|a| a.trim().to_string())
        };
        for name in [peer, interface] {
            let Some(owner) = alias(name) else { continue };
            let pid = owner.strip_prefix("etna-ecat-emulator-").unwrap_or("");
            if !pid.is_empty() && !std::path::Path::new("/proc").join(pid).exists() {
                // Left by an emulator that was killed before its cleanup.
                let _ = ip(&["link", "del", name]);
            } else {
                return Err(format!(
                    "interface `{name}` exists already ({}); is another emulated graph running?",
                    if owner.is_empty() {
                        "not ours".to_string()
                    } else {
                        owner
                    }
                ));
            }
        }
        ip(&[
            "link", "add", peer, "type", "veth", "peer", "name", interface,
        ])?;
        let pair = VethPair { peer: peer.into() };
        let owner = format!("etna-ecat-emulator-{}", std::process::id());
        for name in [peer, interface] {
            ip(&["link", "set", name, "alias", &owner])?;
            ip(&["link", "set", name, "up"])?;
        }
        Ok(pair)
    }
}

impl Drop for VethPair {
    fn drop(&mut self) {
        // Deleting one end deletes the pair.
        let _ = ip(&["link", "del", &self.peer]);
    }
}

fn run(args: &Args) -> Result<(), String> {
    let text =
        std::fs::read_to_string(&args.bus).map_err(|e| format!("{}: {e}", args.bus.display()))?;
    let config = BusConfig::parse(&args.bus, &text).map_err(|e| e.to_string())?;
    let stop = ShutdownFlag::install().map_err(|e| format!("signal handlers: {e}"))?;
    // Prints what was granted; a drive that answers late is what a busy
    // machine makes of it, not an error.
    realtime_setup::apply(
        "ethercat_emulator",
        &RtRequest {
            priority: args.priority,
            cpu: args.cpu,
            mlock: true,
        },
    );
    let _pair = match &args.veth_peer {
        Some(peer) => Some(VethPair::make(peer, &args.interface)?),
        None => None,
    };
    match &args.scenario {
        None => serve(args, &stop, Emulator::new(&config), |_, _| Ok(())),
        Some(file) => {
            let scenario = etna_scenario::load_or_default(Some(file), args.trajectory.as_deref())
                .map_err(|e| e.to_string())?;
            let sim_config = etna_hal_sim::config::SimConfig::from_scenario(&scenario)
                .map_err(|e| e.to_string())?;
            let sim = etna_hal_sim::build_simulator(&scenario.platform, &sim_config)?;
            let hardware = etna_hal_sim::SimHardware::new(sim, &sim_config);
            let plant = SimulatedAxes::new(hardware, &config)?;
            let emulator = Emulator::with_plant(
                &identities(&config),
                u64::from(config.bus.cycle_us) * 1000,
                plant,
            );
            let mut sensors = SensorPublisher::new("ethercat_emulator")?;
            // The step whose drive feedback the next answer carries.
            let mut pending: Option<(u64, HardwareState)> = None;
            let mut last_step = 0;
            serve(args, &stop, emulator, |axes: &SimulatedAxes, _| {
                if let Some((tick, state)) = pending.take() {
                    sensors.publish(tick, &state)?;
                }
                if axes.steps() != last_step {
                    last_step = axes.steps();
                    pending = Some((last_step, *axes.state()));
                }
                Ok(())
            })
        }
    }
}

/// Answers frames until a stop; `before_answer` runs after each frame was
/// processed and before its answer is sent.
fn serve<P: Plant>(
    args: &Args,
    stop: &ShutdownFlag,
    mut emulator: Emulator<P>,
    mut before_answer: impl FnMut(&P, u64) -> Result<(), String>,
) -> Result<(), String> {
    let slaves = emulator.slaves().len();
    for i in 0..slaves {
        emulator.set_clock_drift(i, drift_ppb(&args.clock_drift_ppm, i));
    }
    // The emulator's time from here on: the machine's clock.
    let (epoch_ns, mono0) = (emulator.now_ns(), etna_runtime::monotonic_ns());
    let socket = RawSocket::open(&args.interface).map_err(|e| e.to_string())?;
    let injections = stdin_lines();
    println!(
        "ethercat-emulator: {slaves} SubDevices on {}, ready",
        args.interface
    );
    let start = Instant::now();
    let mut last_frame = Instant::now();
    let mut frame = vec![0u8; MAX_FRAME + 64];
    let mut answer = vec![0u8; MAX_FRAME + 64];
    let (mut frames, mut refused) = (0u64, 0u64);
    // Receive → answer sent, the drives' (and the simulator's) share of
    // the adapter's frame round trip.
    let (mut answer_max_ns, mut answers_over_500us) = (0u64, 0u64);
    // Longest time between two frames once the cyclic exchange runs.
    let (mut gap_max_ns, mut gap_at, mut previous_ns) = (0u64, 0u64, 0u64);
    while !stop.requested() {
        if args.duration_s > 0.0 && start.elapsed().as_secs_f64() >= args.duration_s {
            break;
        }
        if args.idle_s > 0.0 && last_frame.elapsed().as_secs_f64() >= args.idle_s {
            eprintln!(
                "ethercat-emulator: no frame for {} s, stopping",
                args.idle_s
            );
            break;
        }
        while let Ok(line) = injections.try_recv() {
            match parse_injection(&line, slaves) {
                Ok(i) => {
                    match i {
                        Injection::Fault { slave, code } => emulator.inject_fault(slave, code),
                        Injection::Persistent { slave, code } => {
                            emulator.inject_persistent_fault(slave, code)
                        }
                        Injection::Clear { slave } => emulator.clear_fault(slave),
                        Injection::Cut { after } => emulator.cut_after(after),
                    }
                    println!("ethercat-emulator: applied {i:?}");
                }
                Err(e) => println!("ethercat-emulator: refused `{line}`: {e}"),
            }
        }
        // Bounded wait: the loop comes back for stdin, signals and the time limits.
        socket
            .wait_readable(Duration::from_millis(50))
            .map_err(|e| e.to_string())?;
        while let Some(n) = socket.recv(&mut frame).map_err(|e| e.to_string())? {
            last_frame = Instant::now();
            let received = etna_runtime::monotonic_ns();
            if emulator.stats().cycles > 200 && received - previous_ns > gap_max_ns {
                gap_max_ns = received - previous_ns;
                gap_at = frames;
            }
            previous_ns = received;
            emulator.follow_clock(epoch_ns + received.saturating_sub(mono0));
            match emulator.process(&frame[..n], &mut answer) {
                Ok(len) => {
                    frames += 1;
                    before_answer(emulator.plant(), frames)?;
                    // The interface may be down (a test pulling the link):
                    // the frame is lost, as on a cut cable.
                    let _ = socket.send(&answer[..len]);
                    let took = etna_runtime::monotonic_ns().saturating_sub(received);
                    answer_max_ns = answer_max_ns.max(took);
                    answers_over_500us += u64::from(took > 500_000);
                }
                Err(_) => refused += 1,
            }
        }
    }
    let stats = emulator.stats();
    println!(
        "ethercat-emulator: answered {frames} frames ({refused} not EtherCAT to us), {} process-data cycles; \
         answer time max {:.1} µs, {answers_over_500us} over 500 µs; \
         longest time without a frame {:.1} µs (before frame {gap_at})",
        stats.cycles,
        answer_max_ns as f64 * 1e-3,
        gap_max_ns as f64 * 1e-3
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ethercat-emulator: error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn injections_parse_and_refusals_say_why() {
        assert_eq!(
            parse_injection("fault 3 0x2310", 8),
            Ok(Injection::Fault {
                slave: 3,
                code: 0x2310
            })
        );
        assert_eq!(parse_injection("cut 4", 8), Ok(Injection::Cut { after: 4 }));
        assert_eq!(
            parse_injection("clear 0", 8),
            Ok(Injection::Clear { slave: 0 })
        );
        assert!(parse_injection("fault 9 1", 8)
            .unwrap_err()
            .contains("beyond"));
        assert!(parse_injection("fault 1 0xzz", 8)
            .unwrap_err()
            .contains("0xzz"));
        assert!(parse_injection("reboot", 8)
            .unwrap_err()
            .contains("expected"));
    }

    #[test]
    fn clock_drifts_are_given_in_ring_order_and_the_last_repeats() {
        let a = Args::parse_from(["e", "--interface", "x", "--clock-drift-ppm", "-12.5,30"]);
        assert_eq!(drift_ppb(&a.clock_drift_ppm, 0), -12_500);
        assert_eq!(drift_ppb(&a.clock_drift_ppm, 1), 30_000);
        assert_eq!(drift_ppb(&a.clock_drift_ppm, 7), 30_000);
        let d = Args::parse_from(["e", "--interface", "x"]);
        assert_eq!(d.clock_drift_ppm.len(), 8);
        assert_eq!(drift_ppb(&[], 3), 0);
    }
}
