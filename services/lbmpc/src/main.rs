//! lbmpc process: the IPC shell around [`etna_lbmpc::LbmpcNode`], configured from the scenario
//! (`--scenario FILE`, `--trajectory FILE`; see `etna_runtime::service::ServiceArgs`).

fn main() -> std::process::ExitCode {
    etna_runtime::service::service_main("lbmpc", |args| {
        let scenario = etna_scenario::load_or_default(args.scenario(), args.trajectory())?;
        Ok(etna_lbmpc::LbmpcNode::for_process(&scenario)?)
    })
}
