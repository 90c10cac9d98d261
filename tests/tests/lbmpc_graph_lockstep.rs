//! The LB-MPC process graph (`deploy/graphs/lbmpc.toml`: lbmpc and
//! dnn_inference as separate OBC processes, the DNN over iceoryx2
//! request-response `etna/obc/nn`) on the lockstep clock equals the
//! in-process run of its scenario (`exp4_2_lbmpc_closed.toml`, the network
//! inside lbmpc), and dnn_inference answers every MPC cycle once Γ_k holds
//! l cycles. Without dnn_inference every such cycle runs the plain MPC,
//! flagged and counted, and the rover drives exactly as with the MPC kind.
//!
//! Short runs (30 s and 12 s simulated) of the physics simulator; the
//! weights are a seeded network written here (residuals of about 1 cm, so
//! that they change the commands).

use etna_contracts::lbmpc_flags;
use etna_learning::{write_weights, NetworkParameters, SEQUENCE, WEIGHTS_OVERRIDE_ENV};
use etna_tests::{payloads_by_channel, run_deploy_with_env, workspace};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

const GRAPH: &str = "deploy/graphs/lbmpc.toml";
const SCENARIO: &str = "deploy/scenarios/exp4_2_lbmpc_closed.toml";
/// 10 s of metrics after the scenario's 20 s settling.
const DURATION_S: &str = "30";
const TICKS: u64 = 30_000;
/// MPC cycles before Γ_k (Eq. 4.58) holds l of them: the DNN is not asked.
const WARMUP: usize = SEQUENCE - 1;

fn write_seeded_weights(path: &Path) {
    let mut p = NetworkParameters::seeded(7);
    p.target_std.iter_mut().for_each(|s| *s = 0.01);
    write_weights(&p, &BTreeMap::new(), path).unwrap();
}

/// `etna-deploy run GRAPH --clock lockstep` into `out`; asserts a clean run
/// (exit 0, no iceoryx2 files of its prefix left).
fn run_graph(graph: &Path, duration: &str, env: &[(&str, &Path)], out: &Path) {
    std::fs::create_dir_all(out).unwrap();
    let (status, log, leftovers) = run_deploy_with_env(
        &[
            "run",
            graph.to_str().unwrap(),
            "--clock",
            "lockstep",
            "--duration",
            duration,
            "--out",
            out.to_str().unwrap(),
            "--no-cyclictest",
            "--progress",
            "off",
        ],
        env,
        out,
        Duration::from_secs(400),
    );
    assert!(
        status.success(),
        "graph run {} failed:\n{log}",
        graph.display()
    );
    assert!(
        leftovers.is_empty(),
        "iceoryx2 resources left behind by {}: {leftovers:?}",
        graph.display()
    );
}

/// `etna-deploy sim SCENARIO` into `out`.
fn run_sim(scenario: &str, duration: &str, env: &[(&str, &Path)], out: &Path) {
    std::fs::create_dir_all(out).unwrap();
    let (status, log, _) = run_deploy_with_env(
        &[
            "sim",
            scenario,
            "--out",
            out.to_str().unwrap(),
            "--duration",
            duration,
        ],
        env,
        out,
        Duration::from_secs(400),
    );
    assert!(
        status.success(),
        "in-process run of {scenario} failed:\n{log}"
    );
}

/// The LbmpcStatus samples of a recording, as JSON, in sequence order.
fn statuses(recording: &Path, ticks: u64) -> Vec<serde_json::Value> {
    payloads_by_channel(recording, ticks)
        .remove("etna/obc/lbmpc")
        .expect("etna/obc/lbmpc recorded")
        .iter()
        .map(|(_, p)| serde_json::from_slice(p).expect("LbmpcStatus as JSON"))
        .collect()
}

/// The named counters of the last `etna/diag/<process>` sample recorded.
fn last_counters(recording: &Path, process: &str) -> BTreeMap<String, u64> {
    let topic = format!("etna/diag/{process}");
    let rec = etna_telemetry::read_recording(recording).unwrap();
    let last = rec
        .messages
        .iter()
        .rfind(|m| m.topic == topic)
        .unwrap_or_else(|| panic!("{topic} not recorded"));
    let d: serde_json::Value = serde_json::from_slice(&last.payload).unwrap();
    let names = d["counter_names"].as_array().expect("counter_names");
    let values = d["counters"].as_array().expect("counters");
    names
        .iter()
        .zip(values)
        .filter(|(n, _)| !n.as_str().unwrap().is_empty())
        .map(|(n, v)| (n.as_str().unwrap().to_string(), v.as_u64().unwrap()))
        .collect()
}

fn flags(s: &serde_json::Value) -> u64 {
    s["flags"].as_u64().expect("flags")
}

/// The earliest recorded message (by tick) in which two recordings differ,
/// over every channel but the diagnostics: where a divergence started.
fn first_difference(a: &Path, b: &Path) -> Option<String> {
    let (a, b) = (payloads_by_channel(a, TICKS), payloads_by_channel(b, TICKS));
    let tick = |p: &[u8]| {
        serde_json::from_slice::<serde_json::Value>(p)
            .ok()
            .and_then(|v| v.pointer("/header/tick").and_then(|t| t.as_u64()))
            .unwrap_or(u64::MAX)
    };
    let mut earliest: Option<(u64, String)> = None;
    for topic in a.keys().chain(b.keys()) {
        let (x, y) = (a.get(topic), b.get(topic));
        let (x, y) = (
            x.map_or(&[][..], Vec::as_slice),
            y.map_or(&[][..], Vec::as_slice),
        );
        let Some(i) = (0..x.len().max(y.len())).find(|&i| x.get(i) != y.get(i)) else {
            continue;
        };
        let show = |m: Option<&(u32, Vec<u8>)>| {
            m.map_or("(absent)".to_string(), |(_, p)| {
                String::from_utf8_lossy(&p[..p.len().min(600)]).into_owned()
            })
        };
        let t = tick(x.get(i).or(y.get(i)).map_or(&[][..], |m| &m.1));
        if earliest.as_ref().is_none_or(|(e, _)| t < *e) {
            earliest = Some((
                t,
                format!(
                    "{topic} message {i} (tick {t}):\n  graph:      {}\n  in process: {}",
                    show(x.get(i)),
                    show(y.get(i))
                ),
            ));
        }
    }
    earliest.map(|(_, d)| d)
}

/// The graph and the in-process run, side by side, into `dir`/graph and
/// `dir`/in_process; returns both `metrics.json` texts.
fn run_both(dir: &Path, env: &[(&str, &Path)]) -> (String, String) {
    let (graph, sim) = (dir.join("graph"), dir.join("in_process"));
    std::thread::scope(|s| {
        let g = s.spawn(|| run_graph(&workspace().join(GRAPH), DURATION_S, env, &graph));
        let i = s.spawn(|| run_sim(SCENARIO, DURATION_S, env, &sim));
        g.join().unwrap();
        i.join().unwrap();
    });
    let [mg, ms] = [&graph, &sim].map(|d| std::fs::read_to_string(d.join("metrics.json")).unwrap());
    (mg, ms)
}

#[test]
fn the_lbmpc_graph_equals_the_in_process_run_and_the_dnn_answers_every_cycle() {
    let dir = tempfile::tempdir().unwrap();
    let weights = dir.path().join("seeded.safetensors");
    write_seeded_weights(&weights);
    let env = [(WEIGHTS_OVERRIDE_ENV, weights.as_path())];
    let first = dir.path().join("first");
    let (mut mg, mut ms) = run_both(&first, &env);
    let mut run = first.clone();
    if mg != ms {
        // Seen once in CI (2026-12-24, metrics apart by ~1e-6 relative) and
        // never in dozens of local runs, loaded or idle; the cause is not
        // known. The first run's earliest difference is printed so that the
        // next occurrence names where it starts, and the identity must hold
        // on a second pair of runs.
        let diff = first_difference(
            &first.join("graph/recording.mcap"),
            &first.join("in_process/recording.mcap"),
        );
        let rec = first.join("graph/recording.mcap");
        eprintln!(
            "WARNING: the LB-MPC graph and the in-process run differed; earliest difference: {}\n\
             lbmpc {:?}\ndnn_inference {:?}\nmetrics: graph {mg}\nin process {ms}\nrunning both again",
            diff.as_deref().unwrap_or("none in the recorded payloads"),
            last_counters(&rec, "lbmpc"),
            last_counters(&rec, "dnn_inference"),
        );
        run = dir.path().join("second");
        (mg, ms) = run_both(&run, &env);
    }
    let (graph, sim) = (run.join("graph"), run.join("in_process"));
    let (rg, rs) = (graph.join("recording.mcap"), sim.join("recording.mcap"));

    // The residual fields: no answer during the warm-up, one every cycle
    // after it (checked first: a missing answer explains a difference).
    let st = statuses(&rg, TICKS);
    assert!(st.len() >= 290, "{} MPC cycles in 30 s", st.len());
    for (k, s) in st.iter().enumerate() {
        assert_eq!(s["mode"].as_u64(), Some(3), "cycle {k}: lbmpc_closed");
        let offset = s["nn_offset"].as_array().expect("nn_offset");
        if k < WARMUP {
            assert_eq!(flags(s), lbmpc_flags::NN_WARMUP as u64, "cycle {k}");
        } else {
            assert_eq!(
                flags(s) & lbmpc_flags::NN_LATE as u64,
                0,
                "cycle {k}: no DNN answer"
            );
            assert!(
                offset.iter().any(|v| v.as_f64().unwrap() != 0.0),
                "cycle {k}: a zero residual"
            );
        }
    }
    // Counters of both processes: every request answered, none late.
    let lb = last_counters(&rg, "lbmpc");
    let nn = last_counters(&rg, "dnn_inference");
    let asked = lb["mpc_cycles"] - WARMUP as u64;
    assert!(lb["mpc_cycles"] >= st.len() as u64, "{lb:?}");
    assert_eq!(lb["nn_late_plain_mpc"], 0, "{lb:?}");
    assert_eq!(
        (nn["requests"], nn["answered"]),
        (asked, asked),
        "{nn:?} vs {lb:?}"
    );
    assert_eq!((nn["refused_requests"], nn["generation"]), (0, 1), "{nn:?}");

    assert!(
        mg == ms,
        "graph and in-process run gave different metrics twice:\ngraph {mg}\nin process {ms}\n\
         earliest difference: {}",
        first_difference(&rg, &rs)
            .as_deref()
            .unwrap_or("none in the recorded payloads")
    );
    let m: serde_json::Value = serde_json::from_str(&mg).unwrap();
    assert!(
        m["samples"].as_u64().unwrap() > 0,
        "no samples after settling: {m}"
    );
    assert!(m["rmse_translation_m"].as_f64().is_some(), "{m}");

    let (a, b) = (
        payloads_by_channel(&rg, TICKS),
        payloads_by_channel(&rs, TICKS),
    );
    for topic in [
        "etna/obc/lbmpc",
        "etna/obc/tracking",
        "etna/obc/velocity_cmd",
    ] {
        assert_eq!(
            a[topic].len(),
            b[topic].len(),
            "{topic}: message counts differ"
        );
        assert!(
            a[topic] == b[topic],
            "{topic}: payloads differ between graph and in-process run"
        );
    }
}

/// The graph without its dnn_inference process, the scenario by absolute path.
fn graph_without_dnn_inference(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(workspace().join(GRAPH)).unwrap();
    let start = text
        .find("[[process]]\nname = \"dnn_inference\"")
        .expect("a dnn_inference process");
    let end = start + text[start..].find("\n\n").expect("a blank line after it") + 2;
    let text = format!("{}{}", &text[..start], &text[end..])
        .replace(", \"dnn_inference\"]", "]")
        .replace(
            "scenario = \"../scenarios/",
            &format!("scenario = \"{}/deploy/scenarios/", workspace().display()),
        );
    assert!(!text.contains("name = \"dnn_inference\""));
    let path = dir.join("lbmpc_without_dnn.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn without_dnn_inference_every_cycle_runs_the_plain_mpc_flagged_and_counted() {
    const SHORT_S: &str = "12";
    const SHORT_TICKS: u64 = 12_000;
    let dir = tempfile::tempdir().unwrap();
    let graph_file = graph_without_dnn_inference(dir.path());
    let (graph, mpc) = (dir.path().join("graph"), dir.path().join("mpc"));
    std::thread::scope(|s| {
        let g = s.spawn(|| run_graph(&graph_file, SHORT_S, &[], &graph));
        let i = s.spawn(|| run_sim("deploy/scenarios/exp4_1_mpc.toml", SHORT_S, &[], &mpc));
        g.join().unwrap();
        i.join().unwrap();
    });
    let rg = graph.join("recording.mcap");
    let st = statuses(&rg, SHORT_TICKS);
    assert!(st.len() >= 110, "{} MPC cycles in 12 s", st.len());
    for (k, s) in st.iter().enumerate().skip(WARMUP) {
        assert_eq!(flags(s), lbmpc_flags::NN_LATE as u64, "cycle {k}");
    }
    let lb = last_counters(&rg, "lbmpc");
    assert_eq!(
        lb["nn_late_plain_mpc"],
        lb["mpc_cycles"] - WARMUP as u64,
        "{lb:?}"
    );
    let log = std::fs::read_to_string(graph.join("logs/lbmpc.log")).unwrap();
    assert!(
        log.contains("plain MPC"),
        "lbmpc's log says what it does without an answer:\n{log}"
    );
    // Plain MPC every cycle: the commands of the MPC kind.
    let a = payloads_by_channel(&rg, SHORT_TICKS);
    let b = payloads_by_channel(&mpc.join("recording.mcap"), SHORT_TICKS);
    assert!(
        a["etna/obc/velocity_cmd"] == b["etna/obc/velocity_cmd"],
        "the commands differ from the MPC kind's"
    );
}
