//! The argument list each process is started with: its `args` from the
//! graph (with placeholders substituted) followed by the options etna-deploy
//! owns.

use crate::graph::{ClockName, Graph, ProcessSpec, Side};
use std::path::Path;

/// Arguments for `spec`:
///
/// 1. `args` as written, with `{name}`, `{graph}`, `{out_dir}`, `{clock}`,
///    `{duration_s}`, `{participant}` (0-based index among the RTC and OBC
///    processes in start order; empty for others) and `{participants}`
///    (their count) substituted;
///    then `--hosts A,B,…` when the graph sets `hosts`;
/// 2. `--clock CLOCK` for every process except tools;
/// 3. `--duration S` for the HAL;
/// 4. `--cpu N` and `--priority P` when the graph sets them (the child's
///    runtime applies them best effort);
/// 5. `--scenario FILE` and `--trajectory FILE` (when given) for every
///    process but tools (and a tool with `takes_scenario = true`), so that
///    all of them run the same scenario.
pub fn command_line(graph: &Graph, spec: &ProcessSpec, trajectory: Option<&Path>) -> Vec<String> {
    let participants: Vec<&str> = graph
        .processes
        .iter()
        // Every node but the HAL takes part in the lockstep handshake.
        .filter(|p| p.side != Side::Hal)
        .flat_map(|p| p.nodes())
        .collect();
    let first_node = spec.nodes().first().copied().unwrap_or(spec.name.as_str());
    let participant = participants
        .iter()
        .position(|&n| n == first_node)
        .map_or(String::new(), |i| i.to_string());
    let out_dir = graph.out_dir.display().to_string();
    let duration = graph.duration_s.to_string();
    let substitute = |arg: &str| {
        arg.replace("{name}", &spec.name)
            .replace("{graph}", &graph.name)
            .replace("{out_dir}", &out_dir)
            .replace("{clock}", graph.clock.as_str())
            .replace("{duration_s}", &duration)
            .replace("{participants}", &participants.len().to_string())
            .replace("{participant}", &participant)
    };
    let mut args: Vec<String> = spec.args.iter().map(|a| substitute(a)).collect();
    if let Some(hosts) = &spec.hosts {
        args.extend(["--hosts".to_string(), hosts.join(",")]);
    }
    if spec.side != Side::Tool {
        args.extend(["--clock".to_string(), graph.clock.as_str().to_string()]);
    }
    if spec.side == Side::Hal {
        args.extend(["--duration".to_string(), duration.clone()]);
    }
    let takes_scenario = spec.takes_scenario;
    if let Some(scenario) = graph.scenario.as_ref().filter(|_| takes_scenario) {
        args.extend(["--scenario".to_string(), scenario.display().to_string()]);
    }
    if let Some(t) = trajectory.filter(|_| takes_scenario) {
        args.extend(["--trajectory".to_string(), t.display().to_string()]);
    }
    // Lockstep results do not depend on scheduling; real-time priorities
    // there would only compete with whatever else the machine runs.
    let realtime = graph.clock == ClockName::Realtime;
    if let Some(cpu) = spec.cpu.filter(|_| realtime) {
        args.extend(["--cpu".to_string(), cpu.to_string()]);
    }
    if let Some(priority) = spec.priority.filter(|_| realtime) {
        args.extend(["--priority".to_string(), priority.to_string()]);
    }
    args
}
