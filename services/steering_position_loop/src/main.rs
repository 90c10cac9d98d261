//! steering_position_loop process: the IPC shell around [`etna_steering_position_loop::SteeringNode`], configured from the scenario
//! (`--scenario FILE`; see `etna_scenario::ServiceArgs` for the options).

fn main() -> std::process::ExitCode {
    etna_scenario::service_main(
        "steering_position_loop",
        etna_steering_position_loop::SteeringNode::from_scenario,
    )
}
