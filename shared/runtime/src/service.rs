//! The `main` of an etna service process: its command line and how the node
//! it hosts is built and run in the IPC shell. What the node is built from
//! (the scenario) is the service's business, in its build closure.

use crate::cli::CommonArgs;
use crate::node::Node;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Command line of a service process configured from a scenario.
#[derive(Debug, Clone, clap::Parser)]
pub struct ServiceArgs {
    /// Options every etna process takes.
    #[command(flatten)]
    pub common: CommonArgs,
    /// Replace the scenario's trajectory by this CSV file (t,x,y,theta[,v,omega]).
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
}

impl ServiceArgs {
    /// `--scenario FILE`, if given.
    pub fn scenario(&self) -> Option<&Path> {
        self.common.scenario.as_deref()
    }

    /// `--trajectory FILE`, if given.
    pub fn trajectory(&self) -> Option<&Path> {
        self.trajectory.as_deref()
    }
}

/// Bad input (scenario, trajectory, configuration) ends a process with this code.
pub const BAD_INPUT: u8 = 2;

/// Runs a service process: parses [`ServiceArgs`], builds the node with
/// `build` and runs it in its IPC shell. A build error is printed with the
/// process name and exits with [`BAD_INPUT`].
pub fn service_main<N: Node>(
    process: &str,
    build: impl FnOnce(&ServiceArgs) -> Result<N, Box<dyn std::error::Error>>,
) -> ExitCode {
    use clap::Parser;
    let args = ServiceArgs::parse();
    let mut node = match build(&args) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("{process}: {e}");
            return ExitCode::from(BAD_INPUT);
        }
    };
    let exit = crate::run_node(&mut node, &args.common);
    crate::exit_code(process, exit)
}
