//! A clock given on the command line (`etna-deploy run --clock`) is the
//! clock the graph is validated on: the restart policies, which depend on
//! it, are defaulted and refused as if the file said that clock. And a
//! duration or timeout too long for a `Duration` is refused at load.

use etna_deploy::graph::{self, ClockName, RestartPolicy};
use std::path::Path;
use std::process::Command;

mod support;
use support::{assert_error, Fixture};

/// The default graph's processes (binary `svc` of the fixture) on
/// `scenario.toml`; `extra[i]` is appended to process `i`.
fn default_graph(f: &Fixture, clock: &str, extra: [&str; 6]) -> String {
    let svc = f.dir.path().join("svc");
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
            "\n[[process]]\nname = \"{name}\"\nbinary = \"{}\"\nside = \"{side}\"\n{deps}\n{extra}\n",
            svc.display()
        ));
    }
    text
}

fn write_scenario(f: &Fixture) {
    let shipped = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/figure_eight.toml"),
    )
    .unwrap();
    std::fs::write(f.dir.path().join("scenario.toml"), shipped).unwrap();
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

/// Writes `text` as graph.toml and loads it on `clock`.
fn load_on(f: &Fixture, text: &str, clock: Option<ClockName>) -> Result<graph::Graph, String> {
    let path = f.dir.path().join("graph.toml");
    std::fs::write(&path, text).unwrap();
    graph::load_on_clock(&path, &f.options(), clock).map_err(|e| e.to_string())
}

/// `etna-deploy ARGS` in the fixture folder: (exit code, stdout + stderr).
fn deploy(f: &Fixture, args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_etna-deploy"))
        .args(args)
        .current_dir(f.dir.path())
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr),
    )
}

#[test]
fn an_explicit_restart_is_refused_when_the_clock_is_overridden_to_lockstep() {
    let f = Fixture::new();
    write_scenario(&f);
    let mut extra = [""; 6];
    extra[5] = "restart = \"on-failure\"";
    let text = default_graph(&f, "realtime", extra);
    let line = line_after(
        &text,
        "restart = ",
        line_after(&text, "name = \"lbmpc\"", 0),
    );
    // As the file says: accepted.
    f.load(&text).unwrap();
    assert!(load_on(&f, &text, Some(ClockName::Realtime)).is_ok());
    // On lockstep: refused at the line of the restart, and it says why.
    let errors = load_on(&f, &text, Some(ClockName::Lockstep)).unwrap_err();
    assert_error(
        &errors,
        line,
        "process `lbmpc`: a restart in a lockstep graph cannot work",
    );
    assert!(errors.contains("override"), "{errors}");

    // The command line refuses it before anything starts.
    let (code, out) = deploy(
        &f,
        &["run", "graph.toml", "--clock", "lockstep", "--dry-run"],
    );
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains(&format!("graph.toml:{line}:"))
            && out.contains("a restart in a lockstep graph cannot work"),
        "{out}"
    );
}

#[test]
fn the_restart_defaults_follow_the_overriding_clock() {
    let f = Fixture::new();
    write_scenario(&f);
    // Realtime in the file, lockstep by override: nothing restarts.
    let g = load_on(
        &f,
        &default_graph(&f, "realtime", [""; 6]),
        Some(ClockName::Lockstep),
    )
    .unwrap();
    assert_eq!(g.clock, ClockName::Lockstep);
    assert!(
        g.processes
            .iter()
            .all(|p| p.restart == RestartPolicy::Never),
        "{:?}",
        g.processes
    );
    // Lockstep in the file, realtime by override: the OBC processes and the
    // tools get the realtime default restarts.
    let g = load_on(
        &f,
        &default_graph(&f, "lockstep", [""; 6]),
        Some(ClockName::Realtime),
    )
    .unwrap();
    assert_eq!(g.clock, ClockName::Realtime);
    for p in &g.processes {
        let restarts = matches!(p.restart, RestartPolicy::OnFailure { .. });
        let expected = matches!(p.name.as_str(), "recorder" | "ekf" | "planner" | "lbmpc");
        assert_eq!(restarts, expected, "{}: {:?}", p.name, p.restart);
    }
}

#[test]
fn a_duration_or_timeout_beyond_a_year_is_refused_at_its_line() {
    let f = Fixture::new();
    write_scenario(&f);
    let mut extra = [""; 6];
    extra[3] = "stop_timeout_s = 1e300";
    let text = default_graph(&f, "realtime", extra).replacen(
        "duration_s = 1.0",
        "duration_s = 2e19\nwall_timeout_s = 1e19",
        1,
    );
    let errors = f.refuse(&text);
    let line = |needle: &str| line_after(&text, needle, 0);
    assert_error(
        &errors,
        line("duration_s"),
        "`duration_s` = 20000000000000000000 s is too long",
    );
    assert_error(
        &errors,
        line("wall_timeout_s"),
        "at most 31536000 s (a year)",
    );
    assert_error(&errors, line("stop_timeout_s"), "`stop_timeout_s`");

    // A year is accepted, and its wall-time bound is a plain Duration.
    let text = default_graph(&f, "lockstep", [""; 6]).replacen(
        "duration_s = 1.0",
        "duration_s = 31536000.0",
        1,
    );
    let g = load_on(&f, &text, None).unwrap();
    assert_eq!(g.wall_timeout().as_secs(), 20 * 31_536_000 + 30);

    // `--duration` has the same bound, refused by the command line.
    std::fs::write(
        f.dir.path().join("graph.toml"),
        default_graph(&f, "realtime", [""; 6]),
    )
    .unwrap();
    let (code, out) = deploy(
        &f,
        &["run", "graph.toml", "--duration", "2e19", "--dry-run"],
    );
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("--duration"), "{out}");
    let (code, out) = deploy(&f, &["run", "graph.toml", "--duration", "5", "--dry-run"]);
    assert_eq!(code, 0, "{out}");
}
