//! lbmpc process: the IPC shell around [`etna_lbmpc::LbmpcNode`], configured from the scenario
//! (`--scenario FILE`; see `etna_scenario::ServiceArgs` for the options).

fn main() -> std::process::ExitCode {
    etna_scenario::service_main("lbmpc", etna_lbmpc::LbmpcNode::from_scenario)
}
