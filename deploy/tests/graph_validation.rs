//! Graph files are refused before anything starts, each problem with
//! file:line and reason.

use etna_deploy::graph::{self, ClockName, RestartPolicy, Side};
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::time::Duration;

mod support;
use support::{assert_error, Fixture};

const HEADER: &str = "[graph]\nname = \"t\"\nclock = \"realtime\"\nduration_s = 1.0\n";

#[test]
fn valid_graph_starts_dependencies_first_with_defaults() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}\
[[process]]
name = \"ekf\"
binary = \"svc\"
side = \"obc\"
depends_on = [\"hal\"]
restart = \"on-failure\"

[[process]]
name = \"hal\"
binary = \"svc\"
args = [\"--rate\", \"1000\"]
side = \"hal\"
cpu = 1
priority = 80
readiness = {{ service = \"etna/diag/hal\", timeout_s = 3.0 }}
stop_timeout_s = 0.5
"
    );
    let g = f.load(&text).unwrap();
    assert_eq!(g.clock, ClockName::Realtime);
    assert_eq!(g.out_dir, Path::new("out/t"));
    let names: Vec<&str> = g.processes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["hal", "ekf"]);
    let hal = g.hal().unwrap();
    assert_eq!(hal.side, Side::Hal);
    assert_eq!(hal.binary, f.dir.path().join("svc"));
    assert_eq!((hal.cpu, hal.priority), (Some(1), Some(80)));
    assert_eq!(hal.args, ["--rate", "1000"]);
    assert_eq!(hal.stop_timeout, Duration::from_millis(500));
    let r = hal.readiness.as_ref().unwrap();
    assert_eq!(
        (r.service.as_str(), r.timeout),
        ("etna/diag/hal", Duration::from_secs(3))
    );
    let ekf = g.process("ekf").unwrap();
    assert_eq!(
        ekf.restart,
        RestartPolicy::OnFailure {
            max_restarts: graph::DEFAULT_MAX_RESTARTS,
            backoff: graph::DEFAULT_RESTART_BACKOFF,
        }
    );
    assert_eq!(ekf.stop_timeout, Duration::from_secs(2));
    assert_eq!(ekf.readiness, None);
}

#[test]
fn unknown_key_is_refused_at_its_line() {
    let f = Fixture::new();
    let text =
        format!("{HEADER}[[process]]\nname = \"a\"\nbinary = \"svc\"\nside = \"rtc\"\nprio = 3\n");
    assert_error(&f.refuse(&text), 9, "unknown field `prio`");
}

#[test]
fn duplicate_process_name_is_refused_at_the_second_definition() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}[[process]]\nname = \"a\"\nbinary = \"svc\"\nside = \"rtc\"\n\
         [[process]]\nname = \"a\"\nbinary = \"svc\"\nside = \"obc\"\n"
    );
    assert_error(
        &f.refuse(&text),
        10,
        "duplicate process name `a` (first defined on line 6)",
    );
}

#[test]
fn dependency_on_a_missing_process_is_refused() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}[[process]]\nname = \"a\"\nbinary = \"svc\"\nside = \"rtc\"\n\
         depends_on = [\n  \"ghost\",\n]\n"
    );
    assert_error(
        &f.refuse(&text),
        10,
        "process `a` depends on `ghost`, which is not a process of this graph",
    );
}

#[test]
fn dependency_cycle_is_named() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}\
[[process]]
name = \"hal\"
binary = \"svc\"
side = \"hal\"

[[process]]
name = \"a\"
binary = \"svc\"
side = \"rtc\"
depends_on = [\"hal\", \"b\"]

[[process]]
name = \"b\"
binary = \"svc\"
side = \"rtc\"
depends_on = [\"c\"]

[[process]]
name = \"c\"
binary = \"svc\"
side = \"obc\"
depends_on = [\"a\"]
"
    );
    assert_error(&f.refuse(&text), 14, "dependency cycle: a -> b -> c -> a");
}

#[test]
fn missing_and_non_executable_binaries_are_refused() {
    let f = Fixture::new();
    let plain = f.dir.path().join("data.txt");
    std::fs::write(&plain, "x").unwrap();
    std::fs::set_permissions(&plain, std::fs::Permissions::from_mode(0o644)).unwrap();
    let text = format!(
        "{HEADER}[[process]]\nname = \"a\"\nbinary = \"no_such_service\"\nside = \"rtc\"\n\
         [[process]]\nname = \"b\"\nbinary = \"{}\"\nside = \"obc\"\n",
        plain.display()
    );
    let errors = f.refuse(&text);
    assert_error(&errors, 7, "does not exist");
    assert_error(&errors, 7, "no_such_service");
    assert_error(&errors, 11, "is not executable (mode 644)");
}

#[test]
fn relative_binary_path_is_resolved_against_the_graph_directory() {
    let f = Fixture::new();
    std::fs::create_dir(f.dir.path().join("bin")).unwrap();
    let exe = f.executable("bin/tool");
    let text =
        format!("{HEADER}[[process]]\nname = \"a\"\nbinary = \"bin/tool\"\nside = \"tool\"\n");
    let g = f.load(&text).unwrap();
    assert_eq!(g.processes[0].binary, exe);
}

#[test]
fn priority_outside_sched_fifo_range_is_refused() {
    let f = Fixture::new();
    for (value, line) in [(0, 9), (100, 9), (-5, 9)] {
        let text = format!(
            "{HEADER}[[process]]\nname = \"a\"\nbinary = \"svc\"\nside = \"rtc\"\npriority = {value}\n"
        );
        assert_error(
            &f.refuse(&text),
            line,
            &format!("priority = {value} is out of range (SCHED_FIFO priorities are 1..=99)"),
        );
    }
}

#[test]
fn cpu_beyond_the_machine_is_refused() {
    let f = Fixture::new();
    let text =
        format!("{HEADER}[[process]]\nname = \"a\"\nbinary = \"svc\"\nside = \"rtc\"\ncpu = 2\n");
    assert_error(
        &f.refuse(&text),
        9,
        "cpu = 2, but this machine has 2 CPUs (valid: 0..=1)",
    );
}

#[test]
fn every_problem_is_reported_at_once() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}[[process]]\nname = \"a\"\nbinary = \"nope\"\nside = \"rtc\"\npriority = 200\n\
         depends_on = [\"x\"]\nstop_timeout_s = 0.0\n"
    );
    let err = f.load(&text).unwrap_err();
    assert_eq!(err.errors.len(), 4, "{err}");
    let text = err.to_string();
    assert_error(&text, 7, "does not exist");
    assert_error(&text, 9, "out of range");
    assert_error(&text, 10, "depends on `x`");
    assert_error(
        &text,
        11,
        "`stop_timeout_s` must be a positive number of seconds",
    );
}

#[test]
fn second_hal_and_bad_readiness_are_refused() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}[[process]]\nname = \"h1\"\nbinary = \"svc\"\nside = \"hal\"\n\
         [[process]]\nname = \"h2\"\nbinary = \"svc\"\nside = \"hal\"\n\
         readiness = {{ service = \"etna/x\", timeout_s = -1.0 }}\n\
         max_restarts = 2\n"
    );
    let errors = f.refuse(&text);
    assert_error(
        &errors,
        12,
        "a second process with side = \"hal\" (the first is on line 6)",
    );
    assert_error(
        &errors,
        13,
        "`readiness.timeout_s` must be a positive number",
    );
    assert_error(&errors, 14, "`max_restarts` needs restart = \"on-failure\"");
}

#[test]
fn shipped_sim_graphs_are_valid_and_start_the_recorder_then_the_hal() {
    for (file, processes) in [("sim.toml", 6), ("sim_rtc_processes.toml", 8)] {
        let f = Fixture::new();
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("graphs")
            .join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        for line in text.lines() {
            if let Some(v) = line.strip_prefix("binary = ") {
                f.executable(v.trim_matches('"'));
            }
        }
        let g = graph::parse(&path, &text, &f.options()).unwrap();
        let names: Vec<&str> = g.processes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names.len(), processes, "{file}");
        assert_eq!(&names[..2], ["recorder", "hal_sim"]);
        for p in &g.processes {
            for d in &p.depends_on {
                let pos = |n: &str| names.iter().position(|&x| x == n).unwrap();
                assert!(
                    pos(d) < pos(&p.name),
                    "{file}: {} starts before its dependency {d}",
                    p.name
                );
            }
            // Ready once the last node it hosts publishes its diagnostics.
            assert_eq!(
                p.readiness.as_ref().map(|r| r.service.clone()),
                Some(format!("etna/diag/{}", p.nodes().last().unwrap())),
                "{file}"
            );
        }
        assert_eq!(g.hal().unwrap().name, "hal_sim");
        // Both layouts run the same nodes: same lockstep participants.
        let mut nodes: Vec<&str> = g.processes.iter().flat_map(|p| p.nodes()).collect();
        nodes.sort_unstable();
        assert_eq!(
            nodes,
            [
                "arm_torque_loop",
                "ekf",
                "hal_sim",
                "lbmpc",
                "planner",
                "recorder",
                "steering_position_loop",
                "wheel_torque_interface"
            ],
            "{file}"
        );
    }
}

#[test]
fn a_process_hosting_several_nodes_passes_them_and_counts_each_as_a_participant() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}[[process]]\nname = \"hal\"\nbinary = \"svc\"\nside = \"hal\"\n\
         args = [\"--participants\", \"{{participants}}\"]\n\
         [[process]]\nname = \"loops\"\nbinary = \"svc\"\nside = \"rtc\"\n\
         hosts = [\"a\", \"b\", \"c\"]\nargs = [\"--id\", \"{{participant}}\"]\n\
         [[process]]\nname = \"d\"\nbinary = \"svc\"\nside = \"obc\"\n\
         args = [\"--id\", \"{{participant}}\"]\n"
    );
    let g = f.load(&text).unwrap();
    let hal = g.process("hal").unwrap();
    let loops = g.process("loops").unwrap();
    let d = g.process("d").unwrap();
    assert_eq!(loops.nodes(), ["a", "b", "c"]);
    assert_eq!(d.nodes(), ["d"]);
    let cmd = |p| etna_deploy::supervisor::command_line(&g, p, None);
    assert_eq!(cmd(hal)[..2], ["--participants", "4"]);
    assert_eq!(cmd(loops)[..4], ["--id", "0", "--hosts", "a,b,c"]);
    assert_eq!(cmd(d)[..2], ["--id", "3"]);
    assert!(!cmd(d).contains(&"--hosts".to_string()));
}

#[test]
fn bad_hosts_are_refused_at_their_line() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}[[process]]\nname = \"e\"\nbinary = \"svc\"\nside = \"rtc\"\nhosts = []\n\
         [[process]]\nname = \"o\"\nbinary = \"svc\"\nside = \"obc\"\nhosts = [\"x\", \"y\"]\n\
         [[process]]\nname = \"r\"\nbinary = \"svc\"\nside = \"rtc\"\nhosts = [\"z\", \"z\"]\n\
         [[process]]\nname = \"s\"\nbinary = \"svc\"\nside = \"rtc\"\nhosts = [\"x\", \"w\"]\n"
    );
    let errors = f.refuse(&text);
    assert_error(&errors, 9, "`hosts` is empty");
    assert_error(
        &errors,
        14,
        "only side = \"rtc\" processes host several nodes",
    );
    assert_error(&errors, 19, "`z` is listed twice in `hosts`");
    assert_error(
        &errors,
        24,
        "node `x` of process `s` is also a node of process `o`",
    );
}

/// The default graph's processes with the shipped binary names, for graphs
/// that name them.
const SERVICES: [&str; 12] = [
    "recorder",
    "hal_sim",
    "hal_ethercat",
    "ethercat_emulator",
    "rtc_loops",
    "steering_position_loop",
    "wheel_torque_interface",
    "arm_torque_loop",
    "ekf",
    "planner",
    "lbmpc",
    "dnn_inference",
];

#[test]
fn the_shipped_graphs_are_wired() {
    let f = Fixture::new();
    for name in SERVICES {
        f.executable(name);
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("graphs");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            if let Err(e) = graph::load(&path, &f.options()) {
                panic!("{} refused:\n{e}", path.display());
            }
            checked += 1;
        }
    }
    assert!(
        checked >= 4,
        "only {checked} graphs found in {}",
        dir.display()
    );
}

/// The HAL and the NLC (`lbmpc`, reading the trajectory, the estimator's
/// pose and the ground truth) without planner and estimator.
fn controller_without_planner(extra: &str) -> String {
    format!(
        "{HEADER}\
[[process]]
name = \"hal_sim\"
binary = \"svc\"
side = \"hal\"

[[process]]
name = \"lbmpc\"
binary = \"svc\"
side = \"obc\"
depends_on = [\"hal_sim\"]
{extra}
"
    )
}

#[test]
fn an_input_without_producer_is_refused_at_the_process() {
    let f = Fixture::new();
    let err = f.refuse(&controller_without_planner(""));
    // `name = "lbmpc"` is on line 11.
    assert_error(
        &err,
        11,
        "process `lbmpc` reads `etna/obc/trajectory`, but no process of the graph publishes it",
    );
    assert_error(&err, 11, "reads `etna/obc/pose`");
    assert!(!err.contains("etna/hal/ground_truth"), "{err}");
}

#[test]
fn an_input_marked_optional_is_accepted() {
    let f = Fixture::new();
    let g = f
        .load(&controller_without_planner(
            "optional_inputs = [\"etna/obc/trajectory\", \"etna/obc/pose\", \"etna/rtc/steering_status\"]",
        ))
        .unwrap();
    assert_eq!(g.processes.len(), 2);
    // An entry that is not an input of the process, or no service at all, is refused.
    let err = f.refuse(&controller_without_planner(
        "optional_inputs = [\"etna/obc/trajectory\", \"etna/obc/pose\", \"etna/rtc/steering_status\", \"etna/rtc/steering_ref\", \"etna/obc/posse\"]",
    ));
    assert_error(
        &err,
        15,
        "optional input `etna/rtc/steering_ref` is not an input of it",
    );
    assert_error(
        &err,
        15,
        "`etna/obc/posse`, which is not a service of the etna bus",
    );
}

#[test]
fn a_binary_etna_does_not_know_declares_what_it_publishes() {
    let f = Fixture::new();
    let g = f
        .load(&format!(
            "{}\n[[process]]\nname = \"localiser\"\nbinary = \"svc\"\nside = \"obc\"\n\
             inputs = [\"etna/hal/imu\"]\n\
             outputs = [\"etna/obc/pose\", \"etna/obc/trajectory\", \"etna/rtc/steering_status\"]\n",
            controller_without_planner("")
        ))
        .unwrap();
    assert_eq!(g.processes.len(), 3);
}

#[test]
fn a_dependency_no_data_flow_explains_is_refused_at_its_line() {
    let f = Fixture::new();
    let text = format!(
        "{HEADER}\
[[process]]
name = \"hal_sim\"
binary = \"svc\"
side = \"hal\"

[[process]]
name = \"planner\"
binary = \"svc\"
side = \"obc\"
depends_on = [
  \"hal_sim\",
]
"
    );
    let err = f.refuse(&text);
    assert_error(
        &err,
        15,
        "process `planner` depends on `hal_sim`, but no data flows between them",
    );
    // The same order explained by the data flow (the estimator reads the HAL).
    let ok = text.replace("planner", "ekf");
    f.load(&ok).unwrap();
}

#[test]
fn a_recorder_may_start_before_what_it_records() {
    let f = Fixture::new();
    let g = f
        .load(&format!(
            "{HEADER}\
[[process]]
name = \"recorder\"
binary = \"svc\"
side = \"tool\"

[[process]]
name = \"hal_sim\"
binary = \"svc\"
side = \"hal\"
depends_on = [\"recorder\"]
"
        ))
        .unwrap();
    let names: Vec<&str> = g.processes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["recorder", "hal_sim"]);
}

#[test]
fn a_tool_gets_the_graph_scenario_only_when_it_takes_it() {
    let f = Fixture::new();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/figure_eight.toml");
    let text = format!(
        "[graph]\nname = \"t\"\nclock = \"realtime\"\nduration_s = 1.0\nscenario = {:?}\n\
         [[process]]\nname = \"hal\"\nbinary = \"svc\"\nside = \"hal\"\n\
         [[process]]\nname = \"emulator\"\nbinary = \"svc\"\nside = \"tool\"\ntakes_scenario = true\n\
         [[process]]\nname = \"monitor\"\nbinary = \"svc\"\nside = \"tool\"\n\
         [[process]]\nname = \"d\"\nbinary = \"svc\"\nside = \"obc\"\ntakes_scenario = false\n",
        scenario.display().to_string()
    );
    let g = f.load(&text).unwrap();
    let takes = |name| {
        let args = etna_deploy::supervisor::command_line(&g, g.process(name).unwrap(), None);
        args.contains(&"--scenario".to_string())
    };
    assert!(takes("hal"), "a HAL takes the scenario by default");
    assert!(takes("emulator"), "a tool with takes_scenario = true");
    assert!(!takes("monitor"), "a tool does not by default");
    assert!(!takes("d"), "takes_scenario = false");
}
