//! hal_sim process: the simulated LRU behind the `etna/hal/*` contract, and
//! the clock master of the graph (1 kHz on CLOCK_MONOTONIC, or lockstep).

use clap::Parser;
use etna_hal_sim::config::SimConfig;
use etna_runtime::cli::positive_seconds;
use etna_runtime::service::{ServiceArgs, BAD_INPUT};
use etna_runtime::HalOptions;
use std::process::ExitCode;

/// Command line of hal_sim.
#[derive(Debug, Parser)]
#[command(name = "hal_sim")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// Run for this many seconds (the scenario's duration otherwise).
    #[arg(long, value_parser = positive_seconds)]
    duration: Option<f64>,
    /// Lockstep: participants that must announce themselves before tick 0.
    #[arg(long, default_value_t = 0)]
    participants: usize,
    /// Lockstep: seconds to wait for the participants (0, negative or NaN
    /// would give up before the first hello could come).
    #[arg(long, default_value_t = 30.0, value_parser = positive_seconds)]
    startup_timeout_s: f64,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let scenario =
        etna_scenario::load_or_default(args.service.scenario(), args.service.trajectory())
            .and_then(|s| SimConfig::from_scenario(&s).map(|c| (s, c)));
    let (scenario, config) = match scenario {
        Ok(s) => s,
        Err(e) => {
            eprintln!("hal_sim: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    let duration = args.duration.unwrap_or(scenario.run.duration_s);
    if !(duration.is_finite() && duration > 0.0) {
        eprintln!("hal_sim: --duration must be > 0, got {duration}");
        return ExitCode::from(BAD_INPUT);
    }
    let ticks = etna_contracts::ticks_from_seconds(duration);
    let mut node = match etna_hal_sim::hal_node(&scenario.platform, &config, ticks) {
        Ok(node) => node,
        Err(e) => {
            eprintln!("hal_sim: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    let opts = HalOptions {
        ticks,
        participants: args.participants,
        startup_timeout_s: args.startup_timeout_s,
    };
    let exit = etna_runtime::run_hal(&mut node, &args.service.common, &opts);
    etna_runtime::exit_code("hal_sim", exit)
}
