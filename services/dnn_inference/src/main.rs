//! dnn_inference process: the IPC shell around [`etna_dnn_inference::Server`],
//! configured from `[dnn_inference]` of the scenario (`--scenario FILE`).
//!
//! It is a request-response server, not a tick node: it sleeps until a
//! request comes. In lockstep it still announces itself to the HAL (so that
//! tick 0 waits until it serves) as a participant with a period longer than
//! any run: it acknowledges tick 0 at once and is never due again, so the
//! HAL never waits for it; its answers come within lbmpc's step.
//! `--send-reload` sends one reload command to a running dnn_inference and exits.

use clap::Parser;
use etna_contracts::services::NN_RELOAD;
use etna_contracts::{NnReloadCmd, Sample, SourceId};
use etna_dnn_inference::{DnnInferenceConfig, Server, ServerEvent};
use etna_runtime::clock::monotonic_ns;
use etna_runtime::diagnostics::DiagPublisher;
use etna_runtime::ipc;
use etna_runtime::lockstep::{Acknowledger, HELLO_REPEAT_NS};
use etna_runtime::service::{ServiceArgs, BAD_INPUT};
use etna_runtime::shutdown::ShutdownFlag;
use etna_runtime::{realtime_setup, ClockMode, Exit};
use std::process::ExitCode;
use std::time::Duration;

const PROCESS: &str = "dnn_inference";
/// Longest sleep between two looks at shutdown, reloads and diagnostics.
const WAIT_SLICE: Duration = Duration::from_millis(50);
/// The lockstep period of a participant that is due only at tick 0.
const NEVER_DUE_AGAIN: u64 = u32::MAX as u64;

/// Command line of dnn_inference.
#[derive(Debug, Parser)]
#[command(name = "dnn_inference", about = "Serve NN(Γ_k) to lbmpc over iceoryx2")]
struct Args {
    #[command(flatten)]
    service: ServiceArgs,
    /// Send one reload command to the running dnn_inference and exit
    /// (status 1 when no dnn_inference on this ETNA_IPC_PREFIX received it).
    #[arg(long)]
    send_reload: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.send_reload {
        return match send_reload() {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("{PROCESS}: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let config =
        match etna_scenario::load_or_default(args.service.scenario(), args.service.trajectory())
            .map_err(|e| e.to_string())
            .and_then(|s| DnnInferenceConfig::from_scenario(&s).map_err(|e| s.locate(&e)))
        {
            Ok(c) => c,
            Err(e) => {
                eprintln!("{PROCESS}: {e}");
                return ExitCode::from(BAD_INPUT);
            }
        };
    match run(&args.service, &config) {
        Ok(exit) => etna_runtime::exit_code(PROCESS, exit),
        Err(e) => {
            eprintln!("{PROCESS}: {e}");
            ExitCode::from(BAD_INPUT)
        }
    }
}

fn send_reload() -> Result<(), String> {
    let node = ipc::create_node("dnn_inference_reload")?;
    let publisher = ipc::publisher::<NnReloadCmd>(&node, NN_RELOAD)?;
    // The server's subscriber connects on our first send; give it a moment.
    std::thread::sleep(Duration::from_millis(100));
    let mut cmd = NnReloadCmd::zeroed();
    cmd.header.seq = 1;
    cmd.header.stamp_ns = monotonic_ns();
    cmd.header.source_id = SourceId::Deploy as u32;
    cmd.header.flags = etna_contracts::flags::VALID;
    // The service keeps no history: a reload nobody received is lost, and
    // the operator must hear that rather than a silent success.
    match ipc::send(&publisher, cmd)? {
        0 => Err(ipc::no_subscriber(&node, NN_RELOAD)),
        _ => Ok(()),
    }
}

fn run(args: &ServiceArgs, config: &DnnInferenceConfig) -> Result<Exit, String> {
    let shutdown =
        ShutdownFlag::install().map_err(|e| format!("cannot install signal handlers: {e}"))?;
    let rt = realtime_setup::apply(PROCESS, &args.common.rt_request());
    let ipc_node = ipc::create_node(PROCESS)?;
    let nn_node = etna_learning::create_nn_node(PROCESS)?;
    let mut server = Server::new(nn_node, &ipc_node, config)?;
    eprintln!(
        "{PROCESS}: serving {} (generation 1)",
        server.weights().display()
    );
    let mut diag = DiagPublisher::new(&ipc_node, PROCESS, SourceId::DnnInference, rt)?;
    let mut presence = match args.common.clock {
        ClockMode::Lockstep => Some((
            Acknowledger::new(&ipc_node, SourceId::DnnInference, NEVER_DUE_AGAIN)?,
            0u64,
        )),
        ClockMode::Realtime => None,
    };
    while !shutdown.requested() {
        if let Some((ack, last_ns)) = presence.as_mut() {
            // Repeated: the HAL may subscribe after the first one.
            let now = monotonic_ns();
            if now.saturating_sub(*last_ns) >= HELLO_REPEAT_NS {
                ack.completed(0)?;
                *last_ns = now;
            }
        }
        let (_, event) = server.serve(WAIT_SLICE)?;
        match event {
            Some(ServerEvent::Reloaded { generation }) => eprintln!(
                "{PROCESS}: reloaded {} (generation {generation})",
                server.weights().display()
            ),
            Some(ServerEvent::RefusedWeights(reason)) => eprintln!(
                "{PROCESS}: refused {reason}; the running network (generation {}) stays",
                server.counters().generation
            ),
            None => {}
        }
        let faults = server.counters().refused_requests + server.counters().refused_weights;
        diag.maybe_publish(
            server.stats(),
            faults,
            &server.counters().named(),
            server.last_tick(),
            false,
        );
    }
    let faults = server.counters().refused_requests + server.counters().refused_weights;
    diag.maybe_publish(
        server.stats(),
        faults,
        &server.counters().named(),
        server.last_tick(),
        true,
    );
    Ok(Exit::Clean)
}
