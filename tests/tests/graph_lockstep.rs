//! The process graph on the lockstep clock is deterministic, and equals the
//! in-process composition of the same cores (functional core ≡ process graph).

use etna_tests::{payloads_by_channel, run_deploy};
use std::time::Duration;

const DURATION_S: &str = "24";
const TICKS: u64 = 24_000;

#[test]
fn lockstep_graph_twice_and_in_process_run_agree() {
    let dir = tempfile::tempdir().unwrap();
    let mut outs = Vec::new();
    for run in ["graph_a", "graph_b"] {
        let out = dir.path().join(run);
        std::fs::create_dir_all(&out).unwrap();
        let out_s = out.to_str().unwrap().to_string();
        let (status, log, leftovers) = run_deploy(
            &[
                "run",
                "deploy/graphs/sim.toml",
                "--clock",
                "lockstep",
                "--duration",
                DURATION_S,
                "--out",
                &out_s,
                "--no-cyclictest",
                "--progress",
                "off",
            ],
            &out,
            Duration::from_secs(240),
        );
        assert!(status.success(), "graph run {run} failed:\n{log}");
        assert!(
            leftovers.is_empty(),
            "iceoryx2 resources left behind by {run}: {leftovers:?}"
        );
        recorder_reports_its_cycles(&out);
        outs.push(out);
    }
    let sim = dir.path().join("in_process");
    std::fs::create_dir_all(&sim).unwrap();
    let sim_s = sim.to_str().unwrap().to_string();
    let (status, log, _) = run_deploy(
        &[
            "sim",
            "deploy/scenarios/figure_eight.toml",
            "--out",
            &sim_s,
            "--duration",
            DURATION_S,
        ],
        &sim,
        Duration::from_secs(240),
    );
    assert!(status.success(), "in-process run failed:\n{log}");

    let metrics: Vec<String> = outs
        .iter()
        .chain(std::iter::once(&sim))
        .map(|d| {
            std::fs::read_to_string(d.join("metrics.json"))
                .unwrap_or_else(|e| panic!("{}: {e}", d.display()))
        })
        .collect();
    assert_eq!(
        metrics[0], metrics[1],
        "two lockstep graph runs gave different metrics"
    );
    assert_eq!(
        metrics[0], metrics[2],
        "graph and in-process run gave different metrics"
    );
    let m: serde_json::Value = serde_json::from_str(&metrics[0]).unwrap();
    assert!(
        m["samples"].as_u64().unwrap() > 200,
        "metrics evaluated no samples after settling: {m}"
    );

    let a = payloads_by_channel(&outs[0].join("recording.mcap"), TICKS);
    let b = payloads_by_channel(&outs[1].join("recording.mcap"), TICKS);
    let c = payloads_by_channel(&sim.join("recording.mcap"), TICKS);
    for topic in [
        "etna/hal/platform_state",
        "etna/hal/arm_state",
        "etna/hal/imu",
        "etna/hal/ground_truth",
        "etna/hal/steering_cmd",
        "etna/hal/wheel_cmd",
        "etna/hal/arm_cmd",
        "etna/rtc/steering_status",
        "etna/obc/velocity_cmd",
        "etna/obc/pose",
        "etna/obc/trajectory",
        "etna/obc/tracking",
        "etna/obc/ekf_status",
        "etna/obc/slip",
    ] {
        let (pa, pb, pc) = (&a[topic], &b[topic], &c[topic]);
        assert!(!pa.is_empty(), "{topic} not recorded");
        assert_eq!(
            pa.len(),
            pb.len(),
            "{topic}: message counts differ between graph runs"
        );
        assert!(
            pa == pb,
            "{topic}: payloads differ between two lockstep graph runs"
        );
        assert_eq!(
            pa.len(),
            pc.len(),
            "{topic}: message counts differ between graph and in-process run"
        );
        assert!(
            pa == pc,
            "{topic}: payloads differ between graph and in-process run"
        );
        // Consecutive sequence numbers: nothing lost.
        for w in pa.windows(2) {
            assert_eq!(
                w[1].0,
                w[0].0 + 1,
                "{topic}: sequence gap {} → {}",
                w[0].0,
                w[1].0
            );
        }
    }
    // 1 kHz topics carry one sample per tick, tick 0 included.
    assert_eq!(a["etna/hal/platform_state"].len() as u64, TICKS + 1);
}

/// `--trajectory FILE` reaches every process of the graph (the HAL starts on
/// the trajectory, not at the scenario's default start): a lockstep graph run
/// of a CSV trajectory gives exactly the metrics of the in-process run.
#[test]
fn a_csv_trajectory_gives_the_same_metrics_in_the_graph_and_in_process() {
    const CSV: &str = "deploy/trajectories/rounded_square.csv";
    const DURATION: &str = DURATION_S;
    let dir = tempfile::tempdir().unwrap();
    let graph = dir.path().join("graph");
    let sim = dir.path().join("in_process");
    for d in [&graph, &sim] {
        std::fs::create_dir_all(d).unwrap();
    }
    let graph_s = graph.to_str().unwrap().to_string();
    let (status, log, leftovers) = run_deploy(
        &[
            "run",
            "deploy/graphs/sim.toml",
            "--clock",
            "lockstep",
            "--duration",
            DURATION,
            "--trajectory",
            CSV,
            "--out",
            &graph_s,
            "--no-cyclictest",
            "--progress",
            "off",
        ],
        &graph,
        Duration::from_secs(240),
    );
    assert!(status.success(), "graph run failed:\n{log}");
    assert!(
        leftovers.is_empty(),
        "iceoryx2 resources left behind: {leftovers:?}"
    );
    let sim_s = sim.to_str().unwrap().to_string();
    let (status, log, _) = run_deploy(
        &[
            "sim",
            "deploy/scenarios/figure_eight.toml",
            "--trajectory",
            CSV,
            "--out",
            &sim_s,
            "--duration",
            DURATION,
        ],
        &sim,
        Duration::from_secs(240),
    );
    assert!(status.success(), "in-process run failed:\n{log}");
    let [g, s] = [&graph, &sim].map(|d| {
        std::fs::read_to_string(d.join("metrics.json"))
            .unwrap_or_else(|e| panic!("{}: {e}", d.display()))
    });
    assert_eq!(
        g, s,
        "graph and in-process run of {CSV} gave different metrics"
    );
    let m: serde_json::Value = serde_json::from_str(&g).unwrap();
    assert!(
        m["samples"].as_u64().unwrap() > 0,
        "metrics evaluated no samples: {m}"
    );
}

/// The recorder's row of `report.md` counts the cycles it worked (it showed
/// 0 before it published loop statistics like every other process).
fn recorder_reports_its_cycles(out: &std::path::Path) {
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md written");
    let row = report
        .lines()
        .find(|l| l.starts_with("| recorder |"))
        .unwrap_or_else(|| panic!("no recorder row in report.md:\n{report}"));
    let cycles: u64 = row
        .split('|')
        .nth(2)
        .and_then(|c| c.trim().parse().ok())
        .unwrap_or_else(|| panic!("recorder row without a cycle count: {row}"));
    assert!(cycles > 0, "the recorder reports 0 cycles: {row}");
}
