//! ekf process: the IPC shell around [`etna_ekf::EkfNode`], configured from the scenario
//! (`--scenario FILE`, `--trajectory FILE`; see `etna_runtime::service::ServiceArgs`).

fn main() -> std::process::ExitCode {
    etna_runtime::service::service_main("ekf", |args| {
        let scenario = etna_scenario::load_or_default(args.scenario(), args.trajectory())?;
        Ok(etna_ekf::EkfNode::from_scenario(&scenario).map_err(|e| scenario.locate(&e))?)
    })
}
