//! ekf process: the IPC shell around [`etna_ekf::EkfNode`], configured from the scenario
//! (`--scenario FILE`; see `etna_scenario::ServiceArgs` for the options).

fn main() -> std::process::ExitCode {
    etna_scenario::service_main("ekf", etna_ekf::EkfNode::from_scenario)
}
