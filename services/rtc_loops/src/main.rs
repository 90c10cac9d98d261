//! rtc_loops process: several RTC loops of the LRU (steering position loop,
//! wheel torque interface, arm torque loop) in one process and one thread,
//! woken once per HAL tick (see [`etna_runtime::run_nodes`] for why).
//!
//! `rtc_loops --hosts steering_position_loop,wheel_torque_interface,arm_torque_loop
//! [--scenario FILE] [--clock C] [--cpu N] [--priority P]`; etna-deploy passes
//! `--hosts` from the graph's `hosts` key. Each loop keeps its own services,
//! diagnostics (`etna/diag/<loop>`) and lockstep participation, so a graph may
//! move a loop between this process and its own without other change.

use clap::Parser;
use etna_runtime::service::{ServiceArgs, BAD_INPUT};
use etna_runtime::Node;
use etna_scenario::Scenario;

/// The loops this process can host, in the order they are documented.
const LOOPS: [&str; 3] = [
    "steering_position_loop",
    "wheel_torque_interface",
    "arm_torque_loop",
];

#[derive(Debug, Parser)]
#[command(about = "RTC loops in one process, woken once per HAL tick")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// The loops to host, comma-separated, in the order they step each tick.
    #[arg(long, value_delimiter = ',', required = true)]
    hosts: Vec<String>,
}

fn build(name: &str, scenario: &Scenario) -> Result<Box<dyn Node>, String> {
    Ok(match name {
        "steering_position_loop" => Box::new(
            etna_steering_position_loop::SteeringNode::from_scenario(scenario)
                .map_err(|e| scenario.locate(&e))?,
        ),
        "wheel_torque_interface" => Box::new(
            etna_wheel_torque_interface::WheelNode::from_scenario(scenario)
                .map_err(|e| scenario.locate(&e))?,
        ),
        "arm_torque_loop" => Box::new(
            etna_arm_torque_loop::ArmNode::from_scenario(scenario)
                .map_err(|e| scenario.locate(&e))?,
        ),
        other => {
            return Err(format!(
                "--hosts: unknown RTC loop `{other}` (expected one of {})",
                LOOPS.join(", ")
            ))
        }
    })
}

fn main() -> std::process::ExitCode {
    const PROCESS: &str = "rtc_loops";
    let args = Args::parse();
    for (i, name) in args.hosts.iter().enumerate() {
        if args.hosts[..i].contains(name) {
            eprintln!("{PROCESS}: --hosts: `{name}` is listed twice");
            return std::process::ExitCode::from(BAD_INPUT);
        }
    }
    let scenario =
        match etna_scenario::load_or_default(args.service.scenario(), args.service.trajectory()) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{PROCESS}: {e}");
                return std::process::ExitCode::from(BAD_INPUT);
            }
        };
    let mut nodes = Vec::with_capacity(args.hosts.len());
    for name in &args.hosts {
        match build(name, &scenario) {
            Ok(n) => nodes.push(n),
            Err(e) => {
                eprintln!("{PROCESS}: {name}: {e}");
                return std::process::ExitCode::from(BAD_INPUT);
            }
        }
    }
    let mut refs: Vec<&mut dyn Node> = nodes
        .iter_mut()
        .map(|n| n.as_mut() as &mut dyn Node)
        .collect();
    let exit = etna_runtime::run_nodes(&mut refs, &args.service.common);
    etna_runtime::exit_code(PROCESS, exit)
}
