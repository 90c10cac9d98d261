//! arm_torque_loop process: the IPC shell around [`etna_arm_torque_loop::ArmNode`], configured from the scenario
//! (`--scenario FILE`; see `etna_scenario::ServiceArgs` for the options).

fn main() -> std::process::ExitCode {
    etna_scenario::service_main(
        "arm_torque_loop",
        etna_arm_torque_loop::ArmNode::from_scenario,
    )
}
