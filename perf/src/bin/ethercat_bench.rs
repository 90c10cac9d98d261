//! Bus-cycle jitter of the EtherCAT HAL (issue 15): the generic HAL node
//! over `EtherCatHardware` on the raw-socket path of a veth pair, the
//! LRU2's eight drives answered by `ethercat_emulator` in a network
//! namespace of its own (`etna_hal_ethercat::veth_ring`), cycling at 1 kHz
//! under the realtime HAL shell, against cyclictest at the same SCHED_FIFO
//! priority and CPU in the same run (the rounds of
//! `etna_perf::jitter_rounds`). Besides the wake-up lateness it reports
//! the HAL's compute time per cycle, which holds the LRW round trip.
//!
//! ```text
//! ethercat_bench [--json] [--smoke] [--quick] [--duration S] [--rounds R] [--cpu N] [--priority P]
//!                [--plain-lrw-rounds]
//! ```
//! 60 s in 6 rounds (full), 10 s in 2 (`--quick`), 1 s in 1 (`--smoke`).
//! The cycle is the adapter's DC exchange (`tx_rx_dc`, SYNC0 locked to the
//! tick); `--plain-lrw-rounds` makes every second round a plain LRW, to
//! compare both in one run on a machine whose jitter drifts. Per round it
//! also reports where the frames passed the DC reference clock against
//! their target in the SYNC0 cycle, and the exchanges lost.
//! Where no veth pair can be made (not root, no iproute2, no network
//! namespaces) it measures the same HAL over the in-process emulated bus
//! and says so.

use clap::Parser;
use etna_hal::command::ActuatorCommand;
use etna_hal::hardware::{Cycle, Hardware, HardwareError, HardwareInfo, HardwareState};
use etna_hal::limits::CommandLimits;
use etna_hal::node::HalNode;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::dc_phase::DcPhase;
use etna_hal_ethercat::emulator::Emulator;
use etna_hal_ethercat::hardware::{CyclicExchange, EtherCatHardware, LostExchanges, Transport};
use etna_hal_ethercat::veth_ring::VethRing;
use etna_model::PlatformModel;
use etna_perf::bench_line::emit;
use etna_perf::iox_files;
use etna_perf::jitter_rounds::{self, RoundArgs, Spec};
use etna_runtime::ipc;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

#[derive(Parser, Debug)]
#[command(about = "EtherCAT HAL bus-cycle jitter at 1 kHz over a veth pair, beside cyclictest")]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    #[command(flatten)]
    rounds: RoundArgs,
    /// Every second round a plain LRW (`tx_rx`) instead of the DC exchange.
    #[arg(long)]
    plain_lrw_rounds: bool,
}

/// What the adapter saw of one round, kept when the HAL drops it.
#[derive(Debug, Clone, Copy)]
struct RoundBus {
    cyclic: CyclicExchange,
    phase: DcPhase,
    lost: LostExchanges,
}

type Rounds = Arc<Mutex<Vec<RoundBus>>>;

/// The adapter, which on drop leaves its round's [`RoundBus`] in `rounds`.
struct Recorded<T: Transport> {
    hw: EtherCatHardware<T>,
    rounds: Rounds,
}

impl<T: Transport> Drop for Recorded<T> {
    fn drop(&mut self) {
        let r = RoundBus {
            cyclic: self.hw.cyclic_exchange(),
            phase: self.hw.dc_phase(),
            lost: self.hw.lost_exchanges(),
        };
        if let Ok(mut v) = self.rounds.lock() {
            v.push(r);
        }
    }
}

impl<T: Transport> Hardware for Recorded<T> {
    fn configure(&mut self) -> Result<HardwareInfo, HardwareError> {
        self.hw.configure()
    }
    fn activate(&mut self) -> Result<(), HardwareError> {
        self.hw.activate()
    }
    fn read(&mut self, cycle: &Cycle, state: &mut HardwareState) -> Result<(), HardwareError> {
        self.hw.read(cycle, state)
    }
    fn write(&mut self, cycle: &Cycle, command: &ActuatorCommand) -> Result<(), HardwareError> {
        self.hw.write(cycle, command)
    }
    fn deactivate(&mut self) -> Result<(), HardwareError> {
        self.hw.deactivate()
    }
    fn on_error(&mut self, error: &HardwareError) -> Result<(), HardwareError> {
        self.hw.on_error(error)
    }
    fn reset(&mut self) -> Result<(), HardwareError> {
        self.hw.reset()
    }
}

fn bus_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ethercat/lru2.toml")
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ethercat_bench: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), String> {
    let (at, rounds, round_s) = args.rounds.plan(&args.mode);
    let path = bus_file();
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let config = BusConfig::parse(&path, &text).map_err(|e| e.to_string())?;
    let platform = etna_scenario::load_or_default(None, None)
        .map_err(|e| e.to_string())?
        .platform;
    let emulator_bin = std::env::current_exe()
        .map_err(|e| e.to_string())?
        .with_file_name("ethercat_emulator");
    let ring = VethRing::with_priority(&emulator_bin, &path, 90);
    let prefix = iox_files::unique_prefix("ethercat");
    std::env::set_var(ipc::PREFIX_ENV, &prefix);
    let buses: Rounds = Arc::new(Mutex::new(Vec::new()));
    let mut round_no = 0u64;
    let plain = args.plain_lrw_rounds;
    let mut cyclic = move || {
        round_no += 1;
        if plain && round_no.is_multiple_of(2) {
            CyclicExchange::PlainLrw
        } else {
            CyclicExchange::DistributedClocks
        }
    };
    let (path_text, result) = match &ring {
        Ok(ring) => {
            let iface = ring.adapter_end.clone();
            let result = jitter_rounds::alternate(&at, rounds, round_s, |s| {
                let (config, platform, iface) = (config.clone(), platform.clone(), iface.clone());
                let (mode, buses) = (cyclic(), buses.clone());
                jitter_rounds::run_round(&at, "hal_ethercat", s, move |ticks| {
                    let mut hw = EtherCatHardware::raw_socket(config, Some(&iface))
                        .map_err(|e| e.to_string())?;
                    hw.set_cyclic_exchange(mode);
                    hal(hw, buses, &platform, ticks)
                })
            });
            (
                format!("raw socket on a veth pair (`{iface}`), the emulator in a network namespace at SCHED_FIFO 90"),
                result,
            )
        }
        Err(why) => {
            let result = jitter_rounds::alternate(&at, rounds, round_s, |s| {
                let (config, platform) = (config.clone(), platform.clone());
                let (mode, buses) = (cyclic(), buses.clone());
                jitter_rounds::run_round(&at, "hal_ethercat", s, move |ticks| {
                    let e = Emulator::new(&config);
                    let mut hw = EtherCatHardware::emulated(config, e);
                    hw.set_cyclic_exchange(mode);
                    hal(hw, buses, &platform, ticks)
                })
            });
            (
                format!("**in process** (ethercrab's PDU hooks into the emulator): no veth pair here ({why})"),
                result,
            )
        }
    };
    drop(ring);
    iox_files::remove_prefixed(&prefix);
    let r = result?;
    let spec = Spec {
        bench: "ethercat",
        title: "EtherCAT HAL bus cycle at 1 kHz: hal_ethercat's loop vs cyclictest",
        row: "hal_ethercat (HAL over the EtherCAT adapter)",
        budget: "EtherCAT HAL lateness p99 / cyclictest",
        smoke: args.mode.smoke,
    };
    let mut v = jitter_rounds::report(&at, &spec, &r);
    // The HAL's compute per cycle: the rules, one LRW out and its answer back.
    let us = |ns: u64| ns as f64 / 1e3;
    let mut md = format!(
        "Frames: {path_text}. Eight drives (LRU2 bus file), steering in CSP, wheels in CSV; per cycle the DC exchange (LRW + the reference clock's time handed round + the MainDevice's time to the reference){}.\n\n",
        if args.plain_lrw_rounds { ", every second round a plain LRW" } else { "" }
    );
    md.push_str(v["markdown"].as_str().unwrap_or(""));
    md.push_str(
        "\nThe HAL's compute per cycle (its rules and the exchange's round trip), µs, its faults (a working-counter error, a third exchange in a row lost: each latches the safe state), the exchanges lost (not back within `frame_timeout_us`; up to two in a row are bridged) and, with DC, where the frames passed the reference clock against their target in the SYNC0 cycle: the tick the phase lock settled at, then |error| p50 / p99 (to 16 µs bins) and max, µs, and the frames more than a quarter cycle off:\n\n| round | exchange | cycles | overruns | faults | lost | p50 | p99 | p99.9 | max | DC settled at | DC error p50 / p99 / max | off by ¼ |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let buses = buses.lock().map(|v| v.clone()).unwrap_or_default();
    let mut compute = Vec::new();
    for (k, d) in r.runs.iter().enumerate() {
        let c = d.compute_ns.map(us);
        let bus = buses.get(k);
        let exchange = match bus.map(|b| b.cyclic) {
            Some(CyclicExchange::PlainLrw) => "plain LRW",
            Some(CyclicExchange::DistributedClocks) => "DC",
            None => "?",
        };
        let lost = bus.map_or(0, |b| b.lost.total);
        let phase = bus.map(|b| b.phase).unwrap_or_default();
        let settled = phase.settled_at.map_or("–".to_string(), |c| c.to_string());
        let period_ns = u64::from(config.bus.cycle_us) * 1000;
        let q = |x| phase.error_quantile_ns(x, period_ns).map(us);
        let (error, off) = match (q(0.5), q(0.99)) {
            (Some(p50), Some(p99)) => (
                format!("{p50:.0} / {p99:.0} / {:.0}", us(phase.max_error_ns)),
                phase.off_by_a_quarter.to_string(),
            ),
            _ => ("–".to_string(), "–".to_string()),
        };
        md.push_str(&format!(
            "| {} | {exchange} | {} | {} | {} | {lost} | {:.0} | {:.0} | {:.0} | {:.0} | {settled} | {error} | {off} |\n",
            k + 1,
            d.cycles,
            d.overruns,
            d.faults,
            c[0],
            c[1],
            c[2],
            c[3]
        ));
        compute.push(json!({"exchange": exchange, "cycles": d.cycles, "overruns": d.overruns, "faults": d.faults, "lost": lost, "p50_us": c[0], "p99_us": c[1], "p999_us": c[2], "max_us": c[3], "dc_settled_at": phase.settled_at, "dc_error_p50_us": q(0.5), "dc_error_p99_us": q(0.99), "dc_error_max_us": us(phase.max_error_ns), "dc_off_by_a_quarter": phase.off_by_a_quarter}));
    }
    if let Some(o) = v.as_object_mut() {
        o.insert("markdown".into(), json!(md));
        o.insert("frames".into(), json!(path_text));
        o.insert("compute".into(), json!(compute));
    }
    emit(&v, args.mode.json);
    Ok(())
}

/// The generic HAL node over `hw` (no arm on this bus), which leaves its
/// round's bus statistics in `rounds` when dropped.
fn hal<T: Transport>(
    hw: EtherCatHardware<T>,
    rounds: Rounds,
    platform: &PlatformModel,
    ticks: u64,
) -> Result<HalNode<Recorded<T>>, String> {
    HalNode::new(
        Recorded { hw, rounds },
        CommandLimits::new(platform, &[]),
        ticks,
    )
    .map_err(|e| e.to_string())
}
