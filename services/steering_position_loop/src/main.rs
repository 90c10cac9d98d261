//! steering_position_loop process: the IPC shell around [`etna_steering_position_loop::SteeringNode`].

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// Command line of steering_position_loop.
#[derive(Debug, Parser)]
#[command(name = "steering_position_loop")]
struct Args {
    #[command(flatten)]
    common: etna_runtime::CommonArgs,
    /// Replace the scenario's trajectory by this CSV file (t,x,y,theta[,v,omega]).
    #[arg(long)]
    trajectory: Option<PathBuf>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let scenario = match etna_scenario::load_or_default(
        args.common.scenario.as_deref(),
        args.trajectory.as_deref(),
    ) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("steering_position_loop: {e}");
            return ExitCode::from(2);
        }
    };
    let mut node = match etna_steering_position_loop::SteeringNode::from_scenario(&scenario) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("steering_position_loop: {e}");
            return ExitCode::from(2);
        }
    };
    let exit = etna_runtime::run_node(&mut node, &args.common);
    etna_runtime::exit_code("steering_position_loop", exit)
}
