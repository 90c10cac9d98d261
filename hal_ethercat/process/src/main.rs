//! hal_ethercat process: the LRU's eight EtherCAT drives behind the
//! `etna/hal/*` contract, in place of hal_sim: the generic HAL node
//! (`etna_hal::HalNode`: staleness, limits, NaN, safe state) over
//! `EtherCatHardware` on the bus file's network interface, and the clock
//! master of the graph at 1 kHz on CLOCK_MONOTONIC. Realtime only: a bus
//! of real drives has no lockstep.

use clap::Parser;
use etna_hal::limits::CommandLimits;
use etna_hal::node::HalNode;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::hardware::EtherCatHardware;
use etna_runtime::service::{ServiceArgs, BAD_INPUT};
use etna_runtime::{ClockMode, HalOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// Command line of hal_ethercat.
#[derive(Debug, Parser)]
#[command(name = "hal_ethercat")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// The bus file (drives, identities, units, interface).
    #[arg(long, default_value = "config/ethercat/lru2.toml")]
    bus: PathBuf,
    /// The network interface, instead of the bus file's `[bus] interface`.
    #[arg(long)]
    interface: Option<String>,
    /// Run for this many seconds (the scenario's duration otherwise).
    #[arg(long)]
    duration: Option<f64>,
}

fn bad_input(e: impl std::fmt::Display) -> ExitCode {
    eprintln!("hal_ethercat: {e}");
    ExitCode::from(BAD_INPUT)
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.service.common.clock == ClockMode::Lockstep {
        return bad_input(
            "--clock lockstep: EtherCAT drives run on the wall clock; \
             a lockstep graph uses hal_sim",
        );
    }
    let scenario =
        match etna_scenario::load_or_default(args.service.scenario(), args.service.trajectory()) {
            Ok(s) => s,
            Err(e) => return bad_input(e),
        };
    let text = match std::fs::read_to_string(&args.bus) {
        Ok(t) => t,
        Err(e) => return bad_input(format!("{}: {e}", args.bus.display())),
    };
    let config = match BusConfig::parse(&args.bus, &text) {
        Ok(c) => c,
        Err(e) => return bad_input(e),
    };
    let duration = args.duration.unwrap_or(scenario.run.duration_s);
    if !(duration.is_finite() && duration > 0.0) {
        return bad_input(format!("--duration must be > 0, got {duration}"));
    }
    let ticks = etna_contracts::ticks_from_seconds(duration);
    let hardware = match EtherCatHardware::raw_socket(config, args.interface.as_deref()) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("hal_ethercat: {e}");
            return ExitCode::FAILURE;
        }
    };
    // The LRU2's arm is not on this bus: no arm joints, no arm limits.
    let limits = CommandLimits::new(&scenario.platform, &[]);
    let mut node = match HalNode::new(hardware, limits, ticks) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("hal_ethercat: {e}");
            return ExitCode::FAILURE;
        }
    };
    let opts = HalOptions {
        ticks,
        participants: 0,
        startup_timeout_s: 0.0,
    };
    let exit = etna_runtime::run_hal(&mut node, &args.service.common, &opts);
    if let Some(e) = node.last_error() {
        // The samples from then until a reset were flagged FAULT | SAFE_STATE.
        eprintln!(
            "hal_ethercat: the drives went to their safe state after a hardware error: {e}; \
             operator resets that brought them back: {}",
            node.resets()
        );
    }
    etna_runtime::exit_code("hal_ethercat", exit)
}
