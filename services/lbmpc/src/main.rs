//! lbmpc process: the IPC shell around [`etna_lbmpc::LbmpcNode`], configured from the scenario
//! (`--scenario FILE`, `--trajectory FILE`; see `etna_runtime::service::ServiceArgs`).

fn main() -> std::process::ExitCode {
    etna_runtime::service::service_main("lbmpc", |args| {
        let scenario = etna_scenario::load_or_default(args.scenario(), args.trajectory())?;
        let node =
            etna_lbmpc::LbmpcNode::for_process(&scenario).map_err(|e| scenario.locate(&e))?;
        if let Some(source) = node.residual_source() {
            eprintln!(
                "lbmpc: DNN term from {source}; a cycle without its answer in time runs the \
                 plain MPC (flag NN_LATE, counter nn_late_plain_mpc)"
            );
        }
        Ok(node)
    })
}
