//! `etna-deploy replay RECORDING.mcap --nodes ekf[,…] --out DIR`: re-runs
//! chosen nodes on the inputs recorded in a recording, on lockstep time, and
//! writes a new recording (the recorded samples of every other topic plus
//! the replayed nodes' outputs) and a comparison of the replayed outputs
//! with the recorded ones (`comparison.md`, `comparison.json`).
//!
//! The nodes are rebuilt from the scenario stored in the recording
//! ([`recorded_scenario`]), or from `--scenario FILE` — how a user tunes a
//! node (e.g. the estimator's noise) on a recorded drive. Unchanged code on
//! the stored scenario reproduces the recorded outputs bit for bit: samples
//! read back exactly ([`etna_contracts::Sample::from_json`]) and the loop
//! applies the runners' visibility and stamping rules ([`runner`]).

pub mod comparison;
pub mod recorded_samples;
pub mod recorded_scenario;
pub mod runner;

use crate::sim::{build_node, NODE_NAMES};
use comparison::{compare_topic, Comparison};
use etna_recorder::RecordingSink;
use etna_runtime::{Topic, TopicSet};
use etna_scenario::Scenario;
use etna_telemetry::mcap_reader::read_recording;
use recorded_samples::{Both, JsonCapture, RecordedSamples};
use recorded_scenario::{
    scenario_from_recording, scenario_metadata, REPLAY_METADATA, SCENARIO_METADATA,
};
use runner::ReplayedNode;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Options of a replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The recording to replay.
    pub recording: PathBuf,
    /// Nodes to re-run (names of [`NODE_NAMES`]).
    pub nodes: Vec<String>,
    /// Output directory.
    pub out_dir: PathBuf,
    /// Scenario to build the nodes from instead of the recorded one.
    pub scenario: Option<PathBuf>,
}

/// What a replay produced.
#[derive(Debug, Clone)]
pub struct ReplayOutcome {
    /// The new recording.
    pub recording: PathBuf,
    /// Replayed against recorded outputs.
    pub comparison: Comparison,
    /// Ticks replayed (0..=last).
    pub last_tick: u64,
    /// The WO distance report of the new recording (physics-simulator runs;
    /// `metrics.json`, [`crate::sim::odometry_distance`]).
    pub odometry_distance: Option<etna_evaluation::odometry_distance::DistanceReport>,
}

fn check_node_names(names: &[String]) -> Result<(), String> {
    if names.is_empty() {
        return Err("--nodes names no node".into());
    }
    for (i, n) in names.iter().enumerate() {
        if !NODE_NAMES.contains(&n.as_str()) {
            return Err(format!(
                "unknown node `{n}` in --nodes: replay can re-run {}",
                NODE_NAMES.join(", ")
            ));
        }
        if names[..i].contains(n) {
            return Err(format!("node `{n}` named twice in --nodes"));
        }
    }
    Ok(())
}

/// Replays `opts.nodes` on `opts.recording` into `opts.out_dir`.
pub fn replay(opts: &ReplayOptions) -> Result<ReplayOutcome, String> {
    check_node_names(&opts.nodes)?;
    let rec_path = &opts.recording;
    let rec = rec_path.display();
    let recording = read_recording(rec_path).map_err(|e| e.to_string())?;
    if !recording.complete {
        return Err(format!(
            "{rec}: truncated recording ({}); replay needs a finished one",
            recording.stopped_at.as_deref().unwrap_or("no end record")
        ));
    }
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| format!("{}: {e}", opts.out_dir.display()))?;
    let scenario = match &opts.scenario {
        Some(path) => Scenario::load(path).map_err(|e| e.to_string())?,
        None => scenario_from_recording(&recording, rec_path, &opts.out_dir)?,
    };
    let scenario_copy = opts.out_dir.join("scenario.toml");
    std::fs::write(&scenario_copy, scenario.text())
        .map_err(|e| format!("{}: {e}", scenario_copy.display()))?;

    let mut nodes = Vec::new();
    for name in &opts.nodes {
        let node = build_node(name, &scenario)
            .expect("checked against NODE_NAMES")
            .map_err(|e| format!("node `{name}`: {e}"))?;
        nodes.push(ReplayedNode::new(node));
    }
    // Ordered as the in-process runner steps them.
    nodes.sort_by_key(|n| NODE_NAMES.iter().position(|&m| m == n.node().name()));
    let replayed_outputs = nodes
        .iter()
        .fold(TopicSet::EMPTY, |s, n| union(s, n.node().outputs()));
    let recorded_topics = difference(TopicSet::all(), replayed_outputs);
    let recorded = RecordedSamples::decode(&recording, recorded_topics)?;

    // An input no node (nor the HAL) of the configuration publishes is
    // optional, as `optional_inputs` in a graph (e.g. the whole-body
    // controller's steering reference under the NLC); one that has a
    // producer but no samples in the recording is missing.
    let produced = produced_topics(&scenario)?;
    let mut missing: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for n in &nodes {
        for t in difference(n.subscribed(), replayed_outputs).iter() {
            if produced.contains(t) && recorded.count(t) == 0 {
                missing
                    .entry(t.service_name())
                    .or_default()
                    .push(n.node().name());
            }
        }
    }
    if !missing.is_empty() {
        let list: Vec<String> = missing
            .iter()
            .map(|(t, by)| format!("{t} (needed by {})", by.join(", ")))
            .collect();
        return Err(format!(
            "{rec} lacks inputs of the replayed nodes: no samples on {}",
            list.join(", ")
        ));
    }
    let last_tick = recorded
        .last_tick(Topic::platform_state)
        .expect("platform_state is an input of every node");

    let out_recording = opts.out_dir.join("recording.mcap");
    let mut sink = RecordingSink::create(&out_recording).map_err(|e| e.to_string())?;
    sink.write_metadata(SCENARIO_METADATA, &scenario_metadata(&scenario))
        .map_err(|e| e.to_string())?;
    let replay_meta: BTreeMap<String, String> = [
        ("source".to_string(), rec.to_string()),
        ("nodes".to_string(), opts.nodes.join(",")),
    ]
    .into();
    sink.write_metadata(REPLAY_METADATA, &replay_meta)
        .map_err(|e| e.to_string())?;
    let mut capture = JsonCapture::new(replayed_outputs);
    runner::run(
        &recorded,
        recorded_topics,
        &mut nodes,
        last_tick,
        &mut Both(&mut sink, &mut capture),
        |_, both| match both.0.take_write_error() {
            (errors, Some(e)) => Err(format!("recording failed ({errors} errors): {e}")),
            _ => Ok(()),
        },
    )?;
    sink.finish().map_err(|e| e.to_string())?;

    let mut topics = Vec::new();
    for t in replayed_outputs.iter() {
        let recorded: Vec<(u64, &str)> = recording
            .on_topic(t.service_name())
            .filter_map(|m| {
                let text = std::str::from_utf8(&m.payload).ok()?;
                Some((recorded_tick(text)?, text))
            })
            .collect();
        let replayed: Vec<(u64, &str)> = capture
            .samples
            .iter()
            .filter(|(topic, _, _)| *topic == t)
            .map(|(_, k, j)| (*k, j.as_str()))
            .collect();
        topics.push(compare_topic(t.service_name(), &recorded, &replayed));
    }
    let comparison = Comparison {
        recording: rec.to_string(),
        nodes: opts.nodes.clone(),
        topics,
    };
    write_comparison(&comparison, &opts.out_dir)?;
    let odometry_distance =
        crate::sim::odometry_distance(&scenario, &out_recording, &opts.out_dir)?;
    Ok(ReplayOutcome {
        odometry_distance,
        recording: out_recording,
        comparison,
        last_tick,
    })
}

/// Every topic a node of the default graph or the HAL publishes when built
/// from `scenario`.
fn produced_topics(scenario: &Scenario) -> Result<TopicSet, String> {
    let hal = crate::sim::build_hal(scenario, 0).map_err(|e| format!("hal_sim: {e}"))?;
    let nodes = crate::sim::build_nodes(scenario)?;
    Ok(nodes
        .iter()
        .map(|n| n.outputs())
        .fold(etna_runtime::Node::outputs(&hal), union))
}

fn recorded_tick(json: &str) -> Option<u64> {
    let v = etna_contracts::json_read::JsonValue::parse(json).ok()?;
    etna_contracts::json_read::number(v.get("header")?.get("tick")?).ok()
}

fn union(a: TopicSet, b: TopicSet) -> TopicSet {
    b.iter().fold(a, |s, t| s.with(t))
}

fn difference(a: TopicSet, b: TopicSet) -> TopicSet {
    a.iter()
        .filter(|t| !b.contains(*t))
        .fold(TopicSet::EMPTY, |s, t| s.with(t))
}

fn write_comparison(c: &Comparison, dir: &Path) -> Result<(), String> {
    let md = dir.join("comparison.md");
    std::fs::write(&md, c.markdown()).map_err(|e| format!("{}: {e}", md.display()))?;
    let json = dir.join("comparison.json");
    let mut text = serde_json::to_string_pretty(c).map_err(|e| e.to_string())?;
    text.push('\n');
    std::fs::write(&json, text).map_err(|e| format!("{}: {e}", json.display()))
}

/// Prints the comparison in a few lines.
pub fn print_outcome(o: &ReplayOutcome, out_dir: &Path) {
    if let Some(d) = &o.odometry_distance {
        println!("{}", d.summary_line());
    }
    for t in &o.comparison.topics {
        let worst = t
            .fields
            .iter()
            .filter(|f| f.field != "header")
            .max_by(|a, b| a.max_abs.total_cmp(&b.max_abs));
        println!(
            "{}: {} of {} compared samples identical (recorded {}, replayed {}){}",
            t.topic,
            t.identical,
            t.compared,
            t.recorded,
            t.replayed,
            match (t.first_differing_tick, worst) {
                (Some(k), Some(f)) => format!(
                    ", first difference at tick {k}, largest in `{}`: max {:.3e}, RMS {:.3e}",
                    f.field, f.max_abs, f.rms
                ),
                (Some(k), None) => format!(", first difference at tick {k}"),
                _ => String::new(),
            }
        );
    }
    println!(
        "{} (ticks 0..={}); comparison in {}",
        if o.comparison.all_identical() {
            "replay identical to the recording"
        } else {
            "replay differs from the recording"
        },
        o.last_tick,
        out_dir.join("comparison.md").display()
    );
}
