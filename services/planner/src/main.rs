//! planner process: the IPC shell around [`etna_planner::PlannerNode`], configured from the scenario
//! (`--scenario FILE`; see `etna_scenario::ServiceArgs` for the options).

fn main() -> std::process::ExitCode {
    etna_scenario::service_main("planner", etna_planner::PlannerNode::from_scenario)
}
