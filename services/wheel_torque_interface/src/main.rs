//! wheel_torque_interface process: the IPC shell around [`etna_wheel_torque_interface::WheelNode`], configured from the scenario
//! (`--scenario FILE`; see `etna_scenario::ServiceArgs` for the options).

fn main() -> std::process::ExitCode {
    etna_scenario::service_main(
        "wheel_torque_interface",
        etna_wheel_torque_interface::WheelNode::from_scenario,
    )
}
