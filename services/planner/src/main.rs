//! planner process: the IPC shell around [`etna_planner::PlannerNode`], configured from the scenario
//! (`--scenario FILE`, `--trajectory FILE`; see `etna_runtime::service::ServiceArgs`).

fn main() -> std::process::ExitCode {
    etna_runtime::service::service_main("planner", |args| {
        let scenario = etna_scenario::load_or_default(args.scenario(), args.trajectory())?;
        Ok(etna_planner::PlannerNode::from_scenario(&scenario).map_err(|e| scenario.locate(&e))?)
    })
}
