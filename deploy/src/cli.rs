//! The `etna-deploy` command line.

use crate::graph::{self, ClockName, Graph, LoadOptions};
use crate::progress::ProgressMode;
use crate::supervisor::{self, command_line, CyclictestMode, RunOptions, StopSignal};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Starts, watches and stops an etna process graph.
#[derive(Debug, Parser)]
#[command(name = "etna-deploy", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a process graph until the HAL ends its duration (or Ctrl-C).
    Run(RunArgs),
    /// Run a scenario in one process (all cores composed, simulated time).
    Sim {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Override of the scenario's duration, s.
        #[arg(long, value_parser = positive_seconds)]
        duration: Option<f64>,
        /// Replace the scenario's trajectory by this CSV file.
        #[arg(long, value_parser = existing_file)]
        trajectory: Option<PathBuf>,
    },
    /// Run scenarios in process, each into OUT/<name>/, and compare them
    /// (OUT/sweep.md, sweep.json; GTC runs: arm_rmse_vs_km.png).
    Sweep {
        /// Scenario files (TOML).
        #[arg(required = true, value_parser = existing_file)]
        scenarios: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Re-run nodes on a recording's inputs (lockstep) and compare their
    /// outputs with the recorded ones: DIR/recording.mcap, comparison.md/json.
    Replay {
        /// Recording (MCAP) of an in-process run or a graph run.
        recording: PathBuf,
        /// Nodes to re-run, comma separated (e.g. `ekf,lbmpc`).
        #[arg(long, value_delimiter = ',', required = true)]
        nodes: Vec<String>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Build the nodes from this scenario instead of the one stored in the recording.
        #[arg(long, value_parser = existing_file)]
        scenario: Option<PathBuf>,
        /// Exit with status 1 unless every output is identical to the recording.
        #[arg(long)]
        expect_identical: bool,
    },
    /// Send a run-time command to a running graph (exit status 2 when no
    /// process of a graph on this ETNA_IPC_PREFIX subscribes to it).
    Set {
        #[command(subcommand)]
        what: SetCommand,
    },
    /// Validate a graph file and print its start order.
    Check {
        /// Graph file (TOML).
        graph: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum SetCommand {
    /// The tracking controller's mode (`etna/obc/lbmpc_mode`), e.g. `set lbmpc-mode closed`.
    LbmpcMode {
        /// nlc, mpc, open (LB-MPC open loop) or closed (LB-MPC closed loop).
        #[arg(value_enum)]
        mode: crate::set_command::LbmpcModeName,
    },
    /// The HAL's fault reset (`etna/hal/reset`): after a drive fault the HAL
    /// holds its safe state until this; it prints what the reset did.
    HalReset,
    /// The arm controller's mode (`etna/obc/arm_mode`), e.g. `set arm-mode gtc`;
    /// the answer (applied or refused, and why) is on `etna/rtc/arm_status`.
    ArmMode {
        /// hold, gtc or whole-body.
        #[arg(value_enum)]
        mode: crate::set_command::ArmModeName,
    },
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// Graph file (TOML).
    graph: PathBuf,
    /// Run duration in seconds (overrides `[graph] duration_s`).
    #[arg(long, value_parser = positive_seconds)]
    duration: Option<f64>,
    /// Clock (overrides `[graph] clock`).
    #[arg(long, value_enum)]
    clock: Option<ClockArg>,
    /// Output directory (overrides `[graph] out_dir`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Start only the processes of this `[[host]]` (the other hosts'
    /// etna-deploy start theirs; samples cross on the link).
    #[arg(long)]
    host: Option<String>,
    /// Trajectory file forwarded to every process but tools as `--trajectory FILE`.
    #[arg(long, value_parser = existing_file)]
    trajectory: Option<PathBuf>,
    /// Validate and print the start order with every command line; start nothing.
    #[arg(long)]
    dry_run: bool,
    /// Do not run cyclictest beside the graph.
    #[arg(long)]
    no_cyclictest: bool,
    /// SCHED_FIFO priority for cyclictest (default: highest RTC priority, or 80).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    cyclictest_priority: Option<u8>,
    /// Progress display.
    #[arg(long, value_enum, default_value = "auto")]
    progress: ProgressArg,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ClockArg {
    Realtime,
    Lockstep,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum ProgressArg {
    Auto,
    Lines,
    Off,
}

/// `--duration`: finite, > 0 and at most a year ([`graph::MAX_SECONDS`],
/// the bound of `duration_s` in a graph file), refused before anything
/// starts rather than panicking in a `Duration` once the graph runs.
fn positive_seconds(s: &str) -> Result<f64, String> {
    etna_runtime::cli::positive_seconds(s)
}

fn existing_file(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if p.is_file() {
        Ok(p)
    } else {
        Err(format!("`{s}` is not an existing file"))
    }
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run(args) => run(args),
        Command::Sim {
            scenario,
            out,
            duration,
            trajectory,
        } => {
            let opts = crate::sim::SimOptions {
                scenario: scenario.clone(),
                out_dir: out.clone(),
                duration_s: duration,
                trajectory,
            };
            match crate::sim::run_scenario(&opts) {
                Ok(r) => {
                    crate::sim::print_results(&r, &out);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("etna-deploy sim: {}: {e}", scenario.display());
                    ExitCode::from(2)
                }
            }
        }
        Command::Sweep { scenarios, out } => match crate::sweep::sweep(&scenarios, &out) {
            Ok(_) => {
                println!("comparison in {}", out.join("sweep.md").display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("etna-deploy sweep: {e}");
                ExitCode::from(2)
            }
        },
        Command::Replay {
            recording,
            nodes,
            out,
            scenario,
            expect_identical,
        } => {
            let opts = crate::replay::ReplayOptions {
                recording: recording.clone(),
                nodes,
                out_dir: out.clone(),
                scenario,
            };
            match crate::replay::replay(&opts) {
                Ok(o) => {
                    crate::replay::print_outcome(&o, &out);
                    if expect_identical && !o.comparison.all_identical() {
                        ExitCode::FAILURE
                    } else {
                        ExitCode::SUCCESS
                    }
                }
                Err(e) => {
                    eprintln!("etna-deploy replay: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Set {
            what: SetCommand::LbmpcMode { mode },
        } => match crate::set_command::operator_node()
            .and_then(|node| crate::set_command::send_lbmpc_mode(&node, mode))
        {
            Ok(_) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("etna-deploy set lbmpc-mode: {e}");
                ExitCode::from(2)
            }
        },
        Command::Set {
            what: SetCommand::HalReset,
        } => match crate::set_command::operator_node()
            .and_then(|node| crate::set_command::send_hal_reset(&node))
        {
            Ok(_) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("etna-deploy set hal-reset: {e}");
                ExitCode::from(2)
            }
        },
        Command::Set {
            what: SetCommand::ArmMode { mode },
        } => match crate::set_command::operator_node()
            .and_then(|node| crate::set_command::send_arm_mode(&node, mode))
        {
            Ok(_) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("etna-deploy set arm-mode: {e}");
                ExitCode::from(2)
            }
        },
        Command::Check { graph } => match load(&graph, None) {
            Ok(g) => {
                print_plan(&g, None, false);
                ExitCode::SUCCESS
            }
            Err(code) => code,
        },
    }
}

/// Loads and validates the graph file at `path`, on `clock` instead of the
/// file's when given (`run --clock`): validated as it will run.
fn load(path: &Path, clock: Option<ClockName>) -> Result<Graph, ExitCode> {
    let options = LoadOptions::for_this_machine().map_err(|e| {
        eprintln!("etna-deploy: cannot inspect this machine: {e}");
        ExitCode::FAILURE
    })?;
    graph::load_on_clock(path, &options, clock).map_err(|e| {
        eprintln!("{e}");
        eprintln!(
            "etna-deploy: {}: graph refused ({} problems)",
            path.display(),
            e.errors.len()
        );
        ExitCode::from(2)
    })
}

fn run(args: RunArgs) -> ExitCode {
    let clock = args.clock.map(|c| match c {
        ClockArg::Realtime => ClockName::Realtime,
        ClockArg::Lockstep => ClockName::Lockstep,
    });
    let mut graph = match load(&args.graph, clock) {
        Ok(g) => g,
        Err(code) => return code,
    };
    if let Some(d) = args.duration {
        graph.duration_s = d;
    }
    if let Some(out) = args.out {
        graph.out_dir = out;
    }
    if let Some(host) = &args.host {
        let link = LoadOptions::for_this_machine()
            .ok()
            .and_then(|o| graph.link_process(host, &o.bin_dir));
        graph = match graph.part_on(host) {
            Ok(part) => part,
            Err(e) => {
                eprintln!("etna-deploy: {e}");
                return ExitCode::from(2);
            }
        };
        // The host's link starts first and stops last: what it brings in
        // is there before the processes that read it.
        if let Some(link) = link {
            graph.processes.insert(0, link);
        }
        if graph.clock == ClockName::Lockstep {
            // The lockstep handshake counts the participants of one
            // iceoryx2 domain; the link does not carry it (docs/architecture.md).
            eprintln!(
                "etna-deploy: --host {host}: lockstep runs on one host only; run the hosts on the realtime clock"
            );
            return ExitCode::from(2);
        }
    }
    // The scenario (and a trajectory override) is validated before anything starts.
    let trajectory = args
        .trajectory
        .as_ref()
        .map(|t| std::fs::canonicalize(t).unwrap_or_else(|_| t.clone()));
    let scenario =
        match etna_scenario::load_or_default(graph.scenario.as_deref(), trajectory.as_deref()) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                eprintln!("etna-deploy: refused before starting anything");
                return ExitCode::from(2);
            }
        };
    if args.dry_run {
        print_plan(&graph, trajectory.as_deref(), true);
        return ExitCode::SUCCESS;
    }
    // Every process learns from its environment who produces each command
    // service in this graph (a graph part of `--host` keeps the contract's
    // producers: the other host's processes are not known here).
    let command_producers = match args.host {
        Some(_) => None,
        None => match crate::graph::command_producers_env(&graph, &scenario) {
            Ok(p) => Some(p),
            Err(e) => {
                eprintln!("etna-deploy: {e}");
                eprintln!("etna-deploy: refused before starting anything");
                return ExitCode::from(2);
            }
        },
    };

    let stop = StopSignal::new();
    if let Err(e) = stop.install_handlers() {
        eprintln!("etna-deploy: cannot install signal handlers: {e}");
        return ExitCode::FAILURE;
    }
    let options = RunOptions {
        trajectory: trajectory.clone(),
        stop,
        cyclictest: if args.no_cyclictest {
            CyclictestMode::Off
        } else {
            CyclictestMode::IfInstalled {
                priority: args.cyclictest_priority,
                histogram_max_us: 1000,
            }
        },
        progress: match args.progress {
            ProgressArg::Auto => ProgressMode::Auto,
            ProgressArg::Lines => ProgressMode::Lines,
            ProgressArg::Off => ProgressMode::Off,
        },
        command_producers,
        ..RunOptions::default()
    };
    println!(
        "[etna-deploy] graph {} ({}): clock {}, duration {} s, output {}",
        graph.name,
        graph.source.display(),
        graph.clock.as_str(),
        graph.duration_s,
        graph.out_dir.display()
    );
    let mut watch = crate::diag_watch::DiagWatch::new(&graph);
    let outcome = supervisor::run(&graph, &options, &mut watch);
    if outcome.started.is_empty() {
        // Nothing ran (e.g. another graph runs on this prefix): no results,
        // and nothing in the output directory or on the bus is touched.
        watch.close();
        println!("{outcome}");
        eprintln!("etna-deploy: {}", outcome.end);
        return ExitCode::from(outcome.exit_code().clamp(0, 255) as u8);
    }
    watch.poll();
    let diags = watch.summaries();
    watch.close();
    println!("{outcome}");
    let title = format!(
        "etna graph `{}`: {} clock, {} s",
        graph.name,
        graph.clock.as_str(),
        graph.duration_s
    );
    match crate::run_report::write_run_report(
        &graph.out_dir,
        &title,
        &scenario,
        diags,
        &outcome.cyclictest,
        &outcome.incidents,
    ) {
        Ok(crate::run_report::RunResults {
            scenario: Some(r),
            latencies,
        }) => {
            crate::sim::print_results(&r, &graph.out_dir);
            if let Some(l) = latencies.filter(|l| !l.is_empty()) {
                print!("{}", crate::run_report::latency_table(&l));
            }
            println!("report: {}", graph.out_dir.join("report.md").display());
        }
        Ok(crate::run_report::RunResults { scenario: None, .. }) => println!(
            "no recording: report without tracking metrics in {}",
            graph.out_dir.display()
        ),
        Err(e) => {
            eprintln!("etna-deploy: writing the results failed: {e}");
            if outcome.success() {
                return ExitCode::FAILURE;
            }
        }
    }
    ExitCode::from(outcome.exit_code().clamp(0, 255) as u8)
}

fn print_plan(graph: &Graph, trajectory: Option<&Path>, with_commands: bool) {
    println!(
        "graph {} ({}): clock {}, duration {} s, output {}, {} processes",
        graph.name,
        graph.source.display(),
        graph.clock.as_str(),
        graph.duration_s,
        graph.out_dir.display(),
        graph.processes.len()
    );
    for h in &graph.hosts {
        println!(
            "host {}: link on {}, exports {}",
            h.name,
            h.link_endpoint,
            if h.exports.is_empty() {
                "nothing".to_string()
            } else {
                h.exports.join(", ")
            }
        );
    }
    println!("start order:");
    for (i, p) in graph.processes.iter().enumerate() {
        let after = if p.depends_on.is_empty() {
            String::new()
        } else {
            format!(", after {}", p.depends_on.join(", "))
        };
        let ready = p.readiness.as_ref().map_or(String::new(), |r| {
            format!(
                ", ready when `{}` exists (timeout {:.1} s)",
                r.service,
                r.timeout.as_secs_f64()
            )
        });
        let hosts = p
            .hosts
            .as_ref()
            .map_or(String::new(), |h| format!(", hosts {}", h.join(", ")));
        let host = p
            .host
            .as_ref()
            .map_or(String::new(), |h| format!(" on {h}"));
        println!(
            "  {:>2}. {} [{}]{host}{hosts}{after}{ready}",
            i + 1,
            p.name,
            p.side.as_str()
        );
        if with_commands {
            let args = command_line(graph, p, trajectory);
            println!("      {} {}", p.binary.display(), args.join(" "));
        }
    }
}
