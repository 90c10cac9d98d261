//! A graph on two computers (the LRU's RTC and OBC): every process names
//! its `[[host]]`, and every service read across hosts is exported by the
//! host that publishes it. Refusals name file:line; `part_on` is what
//! `etna-deploy run --host NAME` starts.

mod support;
use support::{assert_error, Fixture};

/// What the HAL publishes that the estimator reads.
const HAL_TO_EKF: &str =
    "\"etna/hal/platform_state\", \"etna/hal/imu\", \"etna/hal/vo\", \"etna/hal/ground_truth\"";

/// The HAL on the RTC, the estimator on the OBC; `exports` of the RTC as given.
fn two_hosts(rtc_exports: &str) -> String {
    format!(
        "[graph]
name = \"t\"
clock = \"realtime\"
duration_s = 1.0

[[host]]
name = \"rtc\"
link_endpoint = \"tcp/10.23.0.1:7447\"
exports = [{rtc_exports}]

[[host]]
name = \"obc\"
link_endpoint = \"tcp/10.23.0.2:7447\"

[[process]]
name = \"hal_sim\"
binary = \"svc\"
side = \"hal\"
host = \"rtc\"

[[process]]
name = \"ekf\"
binary = \"svc\"
side = \"obc\"
host = \"obc\"
depends_on = [\"hal_sim\"]
"
    )
}

#[test]
fn a_graph_on_two_hosts_loads_and_each_host_starts_its_part() {
    let f = Fixture::new();
    let g = f.load(&two_hosts(HAL_TO_EKF)).unwrap();
    let hosts: Vec<(&str, &str)> = g
        .hosts
        .iter()
        .map(|h| (h.name.as_str(), h.link_endpoint.as_str()))
        .collect();
    assert_eq!(
        hosts,
        [("rtc", "tcp/10.23.0.1:7447"), ("obc", "tcp/10.23.0.2:7447")]
    );
    assert_eq!(g.hosts[0].exports.len(), 4);
    assert_eq!(g.process("ekf").unwrap().host.as_deref(), Some("obc"));

    let rtc = g.part_on("rtc").unwrap();
    let names: Vec<&str> = rtc.processes.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["hal_sim"]);
    assert_eq!(rtc.hal().unwrap().name, "hal_sim");
    // The estimator's dependency lives on the other host: dropped there,
    // the samples arrive through the link.
    let obc = g.part_on("obc").unwrap();
    let ekf = &obc.processes[0];
    assert_eq!((obc.processes.len(), ekf.name.as_str()), (1, "ekf"));
    assert!(ekf.depends_on.is_empty(), "{:?}", ekf.depends_on);
    assert!(obc.hal().is_none());

    let err = g.part_on("ocb").unwrap_err();
    assert!(
        err.contains("has no host `ocb` (its hosts: rtc, obc)"),
        "{err}"
    );
}

#[test]
fn a_service_read_across_hosts_that_nothing_forwards_is_refused_at_the_reader() {
    let f = Fixture::new();
    let err = f.refuse(&two_hosts(&HAL_TO_EKF.replace("\"etna/hal/imu\", ", "")));
    // `host = "obc"` of the estimator is on line 25.
    assert_error(
        &err,
        25,
        "process `ekf` on host `obc` reads `etna/hal/imu`, which `hal_sim` publishes on host `rtc`, \
         but nothing forwards it: add it to the `exports` of host `rtc`",
    );
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn an_export_nothing_on_its_host_publishes_is_refused_at_its_line() {
    let f = Fixture::new();
    let err = f.refuse(&two_hosts(&format!(
        "{HAL_TO_EKF}, \"etna/obc/pose\", \"etna/obc/trajectory\""
    )));
    for reason in [
        "host `rtc` exports `etna/obc/pose`, but no process on `rtc` publishes it (it is published by `ekf` on host `obc`)",
        "host `rtc` exports `etna/obc/trajectory`, but no process on `rtc` publishes it (no process of the graph publishes it)",
    ] {
        assert_error(&err, 9, reason);
    }
    let err = f.refuse(&two_hosts(&format!(
        "{HAL_TO_EKF}, \"etna/hal/imu\", \"etna/hal/imus\""
    )));
    for reason in [
        "host `rtc`: `etna/hal/imu` is exported twice",
        "host `rtc`: exports `etna/hal/imus`, which is not a service of the etna bus",
    ] {
        assert_error(&err, 9, reason);
    }
}

#[test]
fn unknown_missing_and_misplaced_hosts_are_refused_at_their_line() {
    let f = Fixture::new();
    let text = two_hosts(HAL_TO_EKF);

    let err = f.refuse(&text.replace("host = \"obc\"", "host = \"ocb\""));
    assert_error(
        &err,
        25,
        "process `ekf`: host `ocb` is not declared (the [[host]] entries are rtc, obc)",
    );

    let err = f.refuse(&text.replace("host = \"obc\"\n", ""));
    assert_error(
        &err,
        22,
        "process `ekf` names no `host`; the graph declares the hosts rtc, obc",
    );

    // `hosts` is the list of nodes a process runs, not its computer.
    let err = f.refuse(&text.replace("host = \"obc\"", "hosts = [\"obc\"]"));
    assert_error(
        &err,
        25,
        "the computer a process runs on is `host = \"obc\"`",
    );

    // Without [[host]], a `host` has nothing to name.
    let single = "[graph]\nname = \"t\"\nclock = \"realtime\"\nduration_s = 1.0\n\n\
                  [[process]]\nname = \"hal_sim\"\nbinary = \"svc\"\nside = \"hal\"\nhost = \"rtc\"\n";
    let err = f.refuse(single);
    assert_error(&err, 10, "but the graph declares no [[host]]");
    let g = f.load(&single.replace("host = \"rtc\"\n", "")).unwrap();
    assert!(g
        .part_on("rtc")
        .unwrap_err()
        .contains("declares no [[host]]"));
}

#[test]
fn bad_link_endpoints_and_duplicate_hosts_are_refused() {
    let f = Fixture::new();
    let text = two_hosts(HAL_TO_EKF);
    for (endpoint, reason) in [
        ("10.23.0.2:7447", "must be `<protocol>/<ip>:<port>`"),
        (
            "shm/10.23.0.2:7447",
            "protocol `shm` is not one of tcp, udp",
        ),
        (
            "tcp/obc.local:7447",
            "`obc.local:7447` is not an IP address with a port",
        ),
        (
            "tcp/10.23.0.2:0",
            "port 0 is not a port another host can reach",
        ),
        ("tcp/10.23.0.1:7447", "is also that of host `rtc`"),
    ] {
        let err = f.refuse(&text.replace("tcp/10.23.0.2:7447", endpoint));
        assert_error(&err, 13, reason);
    }
    let err = f.refuse(&text.replace("name = \"obc\"", "name = \"rtc\""));
    assert_error(&err, 12, "duplicate host name `rtc`");
}

#[test]
fn run_host_starts_only_that_hosts_part_and_refuses_an_unknown_host() {
    let f = Fixture::new();
    let text = two_hosts(HAL_TO_EKF);
    let path = f.dir.path().join("two.toml");
    std::fs::write(&path, &text).unwrap();
    let run = |extra: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_etna-deploy"))
            .arg("run")
            .arg(&path)
            .args(["--dry-run", "--no-cyclictest"])
            .args(extra)
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    // The binaries are looked up next to etna-deploy: write the graph with paths.
    let svc = f.dir.path().join("svc");
    std::fs::write(
        &path,
        text.replace(
            "binary = \"svc\"",
            &format!("binary = {:?}", svc.display().to_string()),
        ),
    )
    .unwrap();

    let (code, out, err) = run(&["--host", "obc"]);
    assert_eq!(code, Some(0), "{out}\n{err}");
    // The host's link first, then its own processes.
    assert!(out.contains("2 processes"), "{out}");
    assert!(out.contains("1. link [tool] on obc"), "{out}");
    assert!(out.contains("2. ekf [obc] on obc"), "{out}");
    assert!(!out.contains("hal_sim ["), "{out}");
    assert!(
        out.contains("host rtc: link on tcp/10.23.0.1:7447, exports etna/hal/platform_state"),
        "{out}"
    );

    let (code, _, err) = run(&["--host", "ocb"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("has no host `ocb` (its hosts: rtc, obc)"),
        "{err}"
    );

    let (code, _, err) = run(&["--host", "rtc", "--clock", "lockstep"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("lockstep runs on one host only"), "{err}");
}

#[test]
fn each_host_gets_a_link_to_the_others_forwarding_every_export() {
    let f = Fixture::new();
    let g = f
        .load(&format!(
            "{}\n[[process]]\nname = \"mpc\"\nbinary = \"svc\"\nside = \"obc\"\nhost = \"obc\"\n\
             outputs = [\"etna/obc/velocity_cmd\"]\n",
            two_hosts(HAL_TO_EKF).replace(
                "link_endpoint = \"tcp/10.23.0.2:7447\"\n",
                "link_endpoint = \"tcp/10.23.0.2:7447\"\nexports = [\"etna/obc/velocity_cmd\"]\n"
            )
        ))
        .unwrap();
    let bin = std::path::Path::new("/opt/etna/bin");
    let rtc = g.link_process("rtc", bin).unwrap();
    assert_eq!(rtc.binary, bin.join("etna-link"));
    assert_eq!(rtc.host.as_deref(), Some("rtc"));
    let args = rtc.args.join(" ");
    assert!(
        args.starts_with("--host rtc --listen tcp/10.23.0.1:7447 --connect tcp/10.23.0.2:7447"),
        "{args}"
    );
    // Both directions: the RTC's exports and the OBC's, on every host.
    for s in [
        "etna/hal/platform_state",
        "etna/hal/imu",
        "etna/hal/vo",
        "etna/hal/ground_truth",
        "etna/obc/velocity_cmd",
    ] {
        assert!(args.contains(&format!("--allow {s}")), "{s}: {args}");
    }
    assert!(
        args.ends_with("--wake-on etna/hal/tick"),
        "the HAL's host: {args}"
    );
    assert_eq!(
        rtc.readiness.as_ref().unwrap().service,
        "etna/diag/link_rtc"
    );
    let obc = g.link_process("obc", bin).unwrap();
    let args = obc.args.join(" ");
    assert!(args.contains("--connect tcp/10.23.0.1:7447"), "{args}");
    assert!(!args.contains("--wake-on"), "no HAL on the OBC: {args}");
    assert!(g.link_process("gpu", bin).is_none());
}

#[test]
fn the_hals_tick_event_may_be_exported_by_the_hals_host_only() {
    let f = Fixture::new();
    let g = f
        .load(&two_hosts(&format!("{HAL_TO_EKF}, \"etna/hal/tick\"")))
        .unwrap();
    assert!(g.hosts[0].exports.iter().any(|e| e == "etna/hal/tick"));
    // Both links forward it: the RTC's offers it, the OBC's mirrors it.
    let bin = std::path::Path::new("/opt/etna/bin");
    for host in ["rtc", "obc"] {
        let args = g.link_process(host, bin).unwrap().args.join(" ");
        assert!(args.contains("--allow etna/hal/tick"), "{host}: {args}");
    }
    // The OBC has no HAL that notifies it.
    let err = f.refuse(&two_hosts(HAL_TO_EKF).replace(
        "link_endpoint = \"tcp/10.23.0.2:7447\"\n",
        "link_endpoint = \"tcp/10.23.0.2:7447\"\nexports = [\"etna/hal/tick\"]\n",
    ));
    assert_error(
        &err,
        14,
        "host `obc` exports `etna/hal/tick`, but no process on `obc` publishes it \
         (it is published by `hal_sim` on host `rtc`)",
    );
    // Other event services are not forwarded.
    let err = f.refuse(&two_hosts(&format!(
        "{HAL_TO_EKF}, \"etna/sync/ack_event\""
    )));
    assert_error(
        &err,
        9,
        "host `rtc`: exports `etna/sync/ack_event`, which is not a service of the etna bus \
         nor an event a host exports (etna/hal/tick)",
    );
}
