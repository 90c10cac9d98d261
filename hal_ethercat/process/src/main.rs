//! hal_ethercat process: the LRU's eight EtherCAT drives behind the
//! `etna/hal/*` contract, in place of hal_sim: the generic HAL node
//! (`etna_hal::HalNode`: staleness, limits, NaN, safe state) over
//! `EtherCatHardware` on the bus file's network interface, and the clock
//! master of the graph at 1 kHz on CLOCK_MONOTONIC. Realtime only: a bus
//! of real drives has no lockstep.
//!
//! The sensors that are not on the bus (IMU, visual odometry, ground
//! truth) come from their driver processes on `etna/sensors/*`
//! (`etna_hal_ethercat::sensor_link`; the emulator of
//! `deploy/graphs/hw_emulated.toml` publishes its simulator's): the newest
//! of each goes out on `etna/hal/*` at the next tick, as hal_sim's do.

use clap::Parser;
use etna_hal::limits::CommandLimits;
use etna_hal::node::HalNode;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::hardware::EtherCatHardware;
use etna_hal_ethercat::sensor_link::SensorSubscriber;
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
    /// A frame not back by then is lost, µs, instead of the bus file's
    /// `[bus] frame_timeout_us` (100 … 1 000 000).
    #[arg(long, value_parser = clap::value_parser!(u32).range(100..=1_000_000))]
    frame_timeout_us: Option<u32>,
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
    let mut hardware = match EtherCatHardware::raw_socket(config, args.interface.as_deref()) {
        Ok(h) => h,
        Err(e) => {
            eprintln!("hal_ethercat: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Some(us) = args.frame_timeout_us {
        hardware.set_frame_timeout(std::time::Duration::from_micros(u64::from(us)));
    }
    match SensorSubscriber::new("hal_ethercat_sensors") {
        Ok(feed) => hardware.set_sensor_feed(Box::new(feed)),
        Err(e) => {
            eprintln!("hal_ethercat: the off-bus sensors: {e}");
            return ExitCode::FAILURE;
        }
    }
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
    let lost = node.hardware().lost_exchanges();
    if lost.total > 0 {
        eprintln!(
            "hal_ethercat: {} PDO exchanges unanswered within the frame timeout, at most {} in a row \
             (the bus counts as lost at {})",
            lost.total,
            lost.most_in_a_row,
            etna_hal_ethercat::hardware::MAX_LOST_EXCHANGES + 1
        );
    }
    let dc = node.hardware().dc_phase();
    let period_ns = u64::from(node.hardware().cycle_us()) * 1000;
    let q = |x| dc.error_quantile_ns(x, period_ns).unwrap_or(0) as f64 * 1e-3;
    match dc.settled_at {
        Some(at) => eprintln!(
            "hal_ethercat: DC: SYNC0 locked to the tick at tick {at}; since then the frames passed \
             the reference clock within {:.0} / {:.0} µs (p50 / p99) of {:.0} µs after SYNC0, \
             {} more than a quarter cycle off",
            q(0.5),
            q(0.99),
            dc.target_ns as f64 * 1e-3,
            dc.off_by_a_quarter
        ),
        None if dc.cycles > 0 => eprintln!(
            "hal_ethercat: DC: the SYNC0 phase lock did not settle in {} ticks \
             (the last frame {:.0} µs off its target)",
            dc.cycles,
            dc.last_error_ns as f64 * 1e-3
        ),
        None => {}
    }
    let refused = node.hardware().sensor_samples_refused();
    if refused > 0 {
        eprintln!("hal_ethercat: {refused} invalid samples of the off-bus sensors refused");
    }
    etna_runtime::exit_code("hal_ethercat", exit)
}
