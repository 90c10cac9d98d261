//! Who produces each command service, as etna-deploy tells the processes of
//! a graph (`ETNA_COMMAND_PRODUCERS`): on the default graph the node that
//! publishes it; nobody for the services no process publishes (the
//! optional whole-body inputs), only the operator on the mode services the
//! graph does not command.

// Only the fixture of the shared support module is used here.
#[allow(dead_code)]
mod support;
use etna_contracts::SourceId;
use etna_runtime::ipc::{producers_env_value, Sources, PRODUCERS_ENV};
use support::Fixture;

#[test]
fn the_default_graph_names_one_producer_per_command_service_and_nobody_for_the_unused_ones() {
    let f = Fixture::new();
    for b in [
        "recorder",
        "hal_sim",
        "rtc_loops",
        "ekf",
        "planner",
        "lbmpc",
    ] {
        f.executable(b);
    }
    let workspace = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(workspace.join("deploy/graphs/sim.toml"))
        .unwrap()
        .replace(
            "\"../scenarios/figure_eight.toml\"",
            &format!(
                "\"{}\"",
                workspace
                    .join("deploy/scenarios/figure_eight.toml")
                    .display()
            ),
        );
    let graph = f.load(&text).unwrap();
    let scenario = etna_scenario::load_or_default(graph.scenario.as_deref(), None).unwrap();
    let producers = etna_deploy::graph::command_producers_of(&graph, &scenario).unwrap();
    let of = |service: &str| {
        producers
            .iter()
            .find(|(s, _)| *s == service)
            .map(|(_, ids)| ids.clone())
            .unwrap_or_else(|| panic!("{service} not listed: {producers:?}"))
    };
    assert_eq!(
        of("etna/hal/steering_cmd"),
        [SourceId::SteeringPositionLoop]
    );
    assert_eq!(of("etna/hal/wheel_cmd"), [SourceId::WheelTorqueInterface]);
    assert_eq!(of("etna/hal/arm_cmd"), [SourceId::ArmTorqueLoop]);
    assert_eq!(of("etna/obc/velocity_cmd"), [SourceId::Lbmpc]);
    // The figure-eight's arm loop only holds: no whole-body outputs, and
    // the planner commands no arm.
    assert_eq!(of("etna/rtc/steering_ref"), []);
    assert_eq!(of("etna/rtc/platform_wrench"), []);
    assert_eq!(of("etna/obc/arm_reference"), []);
    assert_eq!(of("etna/obc/arm_mode"), [SourceId::Deploy]);
    assert_eq!(of("etna/obc/lbmpc_mode"), [SourceId::Deploy]);

    // What a process makes of the variable.
    let env = producers_env_value(&producers);
    let sources = |service: &str| Sources::for_service(service, Some(&env)).unwrap();
    assert!(sources("etna/hal/wheel_cmd").accepts(SourceId::WheelTorqueInterface as u32));
    assert!(!sources("etna/hal/wheel_cmd").accepts(SourceId::Planner as u32));
    assert!(!sources("etna/rtc/steering_ref").accepts(SourceId::ArmTorqueLoop as u32));
    assert!(sources("etna/obc/pose").accepts(SourceId::Planner as u32));
}

#[test]
fn a_producer_the_contract_does_not_accept_is_refused_by_name() {
    let e =
        Sources::for_service("etna/hal/wheel_cmd", Some("etna/hal/wheel_cmd=planner")).unwrap_err();
    assert!(
        e.contains(PRODUCERS_ENV)
            && e.contains("`planner`")
            && e.contains("wheel_torque_interface"),
        "{e}"
    );
    // Unset, or the service not listed: the contract's producer.
    for spec in [None, Some("etna/hal/steering_cmd=steering_position_loop")] {
        let s = Sources::for_service("etna/hal/wheel_cmd", spec).unwrap();
        assert_eq!(s.ids(), [SourceId::WheelTorqueInterface]);
    }
}
