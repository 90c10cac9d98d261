//! The failure policy at load: restart defaults per side, the policies
//! that cannot work, and the RTC watchdogs against their producers' rates
//! (issue 16, items 1 and 2).

use etna_deploy::graph::{RestartPolicy, DEFAULT_MAX_RESTARTS, DEFAULT_RESTART_BACKOFF};
use std::time::Duration;

mod support;
use support::{assert_error, Fixture};

/// The default graph's processes (binary `svc`) on `scenario.toml` in the
/// fixture folder; `extra[i]` is appended to process `i`.
fn default_graph(clock: &str, extra: [&str; 6]) -> String {
    let procs = [
        ("recorder", "tool", ""),
        ("hal_sim", "hal", "depends_on = [\"recorder\"]"),
        (
            "rtc_loops",
            "rtc",
            "depends_on = [\"hal_sim\"]\nhosts = [\"steering_position_loop\", \"wheel_torque_interface\", \"arm_torque_loop\"]\n\
             optional_inputs = [\"etna/rtc/platform_wrench\", \"etna/rtc/steering_ref\"]",
        ),
        ("ekf", "obc", "depends_on = [\"hal_sim\"]"),
        ("planner", "obc", ""),
        ("lbmpc", "obc", "depends_on = [\"ekf\", \"planner\"]"),
    ];
    let mut text = format!(
        "[graph]\nname = \"t\"\nclock = \"{clock}\"\nduration_s = 1.0\nscenario = \"scenario.toml\"\n"
    );
    for ((name, side, deps), extra) in procs.iter().zip(extra) {
        text.push_str(&format!(
            "\n[[process]]\nname = \"{name}\"\nbinary = \"svc\"\nside = \"{side}\"\n{deps}\n{extra}\n"
        ));
    }
    text
}

/// The shipped default scenario with `extra` appended.
fn write_scenario(f: &Fixture, extra: &str) {
    let shipped = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/figure_eight.toml"),
    )
    .unwrap();
    std::fs::write(
        f.dir.path().join("scenario.toml"),
        format!("{shipped}\n{extra}"),
    )
    .unwrap();
}

/// The 1-based line of the first line of `scenario.toml` containing `needle`.
fn scenario_line(f: &Fixture, needle: &str) -> usize {
    std::fs::read_to_string(f.dir.path().join("scenario.toml"))
        .unwrap()
        .lines()
        .position(|l| l.contains(needle))
        .unwrap()
        + 1
}

/// The 1-based line of the first line after line `after` containing `needle`.
fn line_after(text: &str, needle: &str, after: usize) -> usize {
    text.lines()
        .enumerate()
        .skip(after)
        .find(|(_, l)| l.contains(needle))
        .unwrap()
        .0
        + 1
}

#[test]
fn obc_processes_and_tools_restart_with_backoff_by_default_and_the_others_never() {
    let f = Fixture::new();
    write_scenario(&f, "");
    let g = f.load(&default_graph("realtime", [""; 6])).unwrap();
    for p in &g.processes {
        let expected = match p.name.as_str() {
            "ekf" | "planner" | "lbmpc" | "recorder" => RestartPolicy::OnFailure {
                max_restarts: DEFAULT_MAX_RESTARTS,
                backoff: DEFAULT_RESTART_BACKOFF,
            },
            _ => RestartPolicy::Never,
        };
        assert_eq!(p.restart, expected, "{}", p.name);
    }
    // The backoff doubles per restart and is capped.
    let policy = RestartPolicy::OnFailure {
        max_restarts: 10,
        backoff: Duration::from_millis(500),
    };
    let waits: Vec<f64> = (1..=6)
        .map(|n| policy.backoff_before(n).as_secs_f64())
        .collect();
    assert_eq!(waits, [0.5, 1.0, 2.0, 4.0, 8.0, 8.0]);

    // In lockstep nothing restarts by default.
    let g = f.load(&default_graph("lockstep", [""; 6])).unwrap();
    assert!(g
        .processes
        .iter()
        .all(|p| p.restart == RestartPolicy::Never));

    // Set explicitly on an OBC process.
    let mut extra = [""; 6];
    extra[5] = "restart = \"on-failure\"\nmax_restarts = 2\nrestart_backoff_s = 0.25";
    let g = f.load(&default_graph("realtime", extra)).unwrap();
    assert_eq!(
        g.processes
            .iter()
            .find(|p| p.name == "lbmpc")
            .unwrap()
            .restart,
        RestartPolicy::OnFailure {
            max_restarts: 2,
            backoff: Duration::from_millis(250),
        }
    );
}

#[test]
fn a_failure_policy_that_cannot_work_is_refused_at_its_line() {
    let f = Fixture::new();
    write_scenario(&f, "");
    let mut extra = [""; 6];
    extra[1] = "restart = \"on-failure\"";
    extra[2] = "restart = \"on-failure\"";
    extra[3] = "restart = \"never\"\nrestart_backoff_s = 1.0";
    let text = default_graph("realtime", extra);
    let line = |needle: &str, after: usize| line_after(&text, needle, after);
    let errors = f.refuse(&text);
    let hal = line("name = \"hal_sim\"", 0);
    let rtc = line("name = \"rtc_loops\"", 0);
    let ekf = line("name = \"ekf\"", 0);
    assert_error(
        &errors,
        line("restart = ", hal),
        "process `hal_sim`: a restart policy on the HAL cannot work",
    );
    assert_error(
        &errors,
        line("restart = ", rtc),
        "process `rtc_loops`: a restart policy on an RTC process cannot work",
    );
    assert_error(
        &errors,
        line("restart_backoff_s", ekf),
        "process `ekf`: `restart_backoff_s` needs restart = \"on-failure\"",
    );

    let mut extra = [""; 6];
    extra[5] = "restart = \"on-failure\"";
    let text = default_graph("lockstep", extra);
    let errors = f.refuse(&text);
    let lbmpc = line_after(&text, "name = \"lbmpc\"", 0);
    assert_error(
        &errors,
        line_after(&text, "restart = ", lbmpc),
        "process `lbmpc`: a restart in a lockstep graph cannot work",
    );
}

#[test]
fn a_command_watchdog_longer_than_two_producer_periods_is_refused_in_the_scenario() {
    let f = Fixture::new();
    // Today's old default: 100 ms against a 50 Hz controller.
    write_scenario(&f, "[wheels]\ncommand_timeout_s = 0.1\n");
    let errors = f.refuse(&default_graph("realtime", [""; 6]));
    let line = scenario_line(&f, "command_timeout_s = 0.1");
    let expected = format!("scenario.toml:{line}:");
    let refusal = errors
        .lines()
        .find(|l| l.contains(&expected))
        .unwrap_or_else(|| panic!("no refusal at {expected}:\n{errors}"));
    for part in [
        "[wheels] `command_timeout_s` = 100 ms on `etna/obc/velocity_cmd`",
        "(read by `wheel_torque_interface`)",
        "longer than two periods of its producer `lbmpc` (20 ms each)",
        "make it at most 0.04 s",
    ] {
        assert!(refusal.contains(part), "{part:?} not in {refusal}");
    }
}

#[test]
fn a_watchdog_shorter_than_one_producer_period_is_refused_and_a_fitting_one_accepted() {
    let f = Fixture::new();
    write_scenario(&f, "[steering]\ncommand_timeout_s = 0.01\n");
    let errors = f.refuse(&default_graph("realtime", [""; 6]));
    let line = scenario_line(&f, "command_timeout_s = 0.01");
    assert!(
        errors
            .lines()
            .any(|l| l.contains(&format!("scenario.toml:{line}:"))
                && l.contains("[steering] `command_timeout_s` = 10 ms")
                && l.contains("shorter than one period of its producer `lbmpc` (20 ms)")),
        "{errors}"
    );

    // A slower controller needs a longer timeout, and gets it from the key.
    write_scenario(&f, "");
    let slow = std::fs::read_to_string(f.dir.path().join("scenario.toml"))
        .unwrap()
        .replace("rate_hz = 50", "rate_hz = 10");
    std::fs::write(f.dir.path().join("scenario.toml"), &slow).unwrap();
    let errors = f.refuse(&default_graph("realtime", [""; 6]));
    assert!(
        errors.contains("[wheels] `command_timeout_s` = 40 ms"),
        "{errors}"
    );
    assert!(errors.contains("make it at least 0.1 s"), "{errors}");
    std::fs::write(
        f.dir.path().join("scenario.toml"),
        format!(
            "{slow}\n[wheels]\ncommand_timeout_s = 0.2\n\n[steering]\ncommand_timeout_s = 0.2\n"
        ),
    )
    .unwrap();
    f.load(&default_graph("realtime", [""; 6]))
        .unwrap_or_else(|e| panic!("two periods of 10 Hz refused: {e}"));
}
