//! lbmpc process: the IPC shell around [`etna_lbmpc::LbmpcNode`].

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

/// Command line of lbmpc.
#[derive(Debug, Parser)]
#[command(name = "lbmpc")]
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
            eprintln!("lbmpc: {e}");
            return ExitCode::from(2);
        }
    };
    let mut node = match etna_lbmpc::LbmpcNode::from_scenario(&scenario) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("lbmpc: {e}");
            return ExitCode::from(2);
        }
    };
    let exit = etna_runtime::run_node(&mut node, &args.common);
    etna_runtime::exit_code("lbmpc", exit)
}
