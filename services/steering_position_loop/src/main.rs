//! steering_position_loop process: the IPC shell around [`etna_steering_position_loop::SteeringNode`], configured from the scenario
//! (`--scenario FILE`, `--trajectory FILE`; see `etna_runtime::service::ServiceArgs`).

fn main() -> std::process::ExitCode {
    etna_runtime::service::service_main("steering_position_loop", |args| {
        let scenario = etna_scenario::load_or_default(args.scenario(), args.trajectory())?;
        Ok(
            etna_steering_position_loop::SteeringNode::from_scenario(&scenario)
                .map_err(|e| scenario.locate(&e))?,
        )
    })
}
