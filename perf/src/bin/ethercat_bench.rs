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
//! ```
//! 60 s in 6 rounds (full), 10 s in 2 (`--quick`), 1 s in 1 (`--smoke`).
//! Where no veth pair can be made (not root, no iproute2, no network
//! namespaces) it measures the same HAL over the in-process emulated bus
//! and says so.

use clap::Parser;
use etna_hal::limits::CommandLimits;
use etna_hal::node::HalNode;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::emulator::Emulator;
use etna_hal_ethercat::hardware::EtherCatHardware;
use etna_hal_ethercat::veth_ring::VethRing;
use etna_model::PlatformModel;
use etna_perf::bench_line::print_result;
use etna_perf::iox_files;
use etna_perf::jitter_rounds::{self, RoundArgs, Spec};
use etna_runtime::ipc;
use serde_json::json;
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(about = "EtherCAT HAL bus-cycle jitter at 1 kHz over a veth pair, beside cyclictest")]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    #[command(flatten)]
    rounds: RoundArgs,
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
    let (path_text, result) = match &ring {
        Ok(ring) => {
            let iface = ring.adapter_end.clone();
            let result = jitter_rounds::alternate(&at, rounds, round_s, |s| {
                let (config, platform, iface) = (config.clone(), platform.clone(), iface.clone());
                jitter_rounds::run_round(&at, "hal_ethercat", s, move |ticks| {
                    let hw = EtherCatHardware::raw_socket(config, Some(&iface))
                        .map_err(|e| e.to_string())?;
                    hal(hw, &platform, ticks)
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
                jitter_rounds::run_round(&at, "hal_ethercat", s, move |ticks| {
                    let e = Emulator::new(&config);
                    hal(EtherCatHardware::emulated(config, e), &platform, ticks)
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
        "Frames: {path_text}. Eight drives (LRU2 bus file), steering in CSP, wheels in CSV, one LRW per cycle.\n\n"
    );
    md.push_str(v["markdown"].as_str().unwrap_or(""));
    md.push_str(
        "\nThe HAL's compute per cycle (its rules and the LRW round trip), µs, and its faults (a frame not back within `frame_timeout_us`, a working-counter error: each latches the safe state):\n\n| round | cycles | overruns | faults | p50 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|---|\n",
    );
    let mut compute = Vec::new();
    for (k, d) in r.runs.iter().enumerate() {
        let c = d.compute_ns.map(us);
        md.push_str(&format!(
            "| {} | {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} |\n",
            k + 1,
            d.cycles,
            d.overruns,
            d.faults,
            c[0],
            c[1],
            c[2],
            c[3]
        ));
        compute.push(json!({"cycles": d.cycles, "overruns": d.overruns, "faults": d.faults, "p50_us": c[0], "p99_us": c[1], "p999_us": c[2], "max_us": c[3]}));
    }
    if let Some(o) = v.as_object_mut() {
        o.insert("markdown".into(), json!(md));
        o.insert("frames".into(), json!(path_text));
        o.insert("compute".into(), json!(compute));
    }
    if args.mode.json {
        print_result(&v);
    } else {
        println!("{md}");
    }
    Ok(())
}

/// The generic HAL node over `hw` (no arm on this bus).
fn hal<T: etna_hal_ethercat::hardware::Transport>(
    hw: EtherCatHardware<T>,
    platform: &PlatformModel,
    ticks: u64,
) -> Result<HalNode<EtherCatHardware<T>>, String> {
    HalNode::new(hw, CommandLimits::new(platform, &[]), ticks).map_err(|e| e.to_string())
}
