//! wheel_torque_interface process: the IPC shell around [`etna_wheel_torque_interface::WheelNode`], configured from the scenario
//! (`--scenario FILE`, `--trajectory FILE`; see `etna_runtime::service::ServiceArgs`).

fn main() -> std::process::ExitCode {
    etna_runtime::service::service_main("wheel_torque_interface", |args| {
        let scenario = etna_scenario::load_or_default(args.scenario(), args.trajectory())?;
        Ok(
            etna_wheel_torque_interface::WheelNode::from_scenario(&scenario)
                .map_err(|e| scenario.locate(&e))?,
        )
    })
}
