//! What `etna-deploy run` writes after the graph stopped: tracking metrics
//! and plots from the recording, recorder losses, the publish → record
//! latency of every bus service (realtime recordings), and the
//! latency/jitter report with the machine floor beside it.

use crate::cyclictest::MachineFloor;
use crate::supervisor::Incident;
use etna_contracts::{Diag, TICK_NS};
use etna_evaluation::{evaluate, ScenarioResults};
use etna_recorder::LogTime;
use etna_runtime::Topic;
use etna_scenario::Scenario;
use etna_telemetry::report::{write_report, CyclictestResult, LatencyBudgets, ReportInput};
use etna_telemetry::{LatencySummary, Recording};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Samples missing per channel according to sequence gaps (per channel the
/// sequence counts up by one per sample of its single publisher).
pub fn recorder_losses(recording: &Path) -> Result<BTreeMap<String, (u64, u64)>, String> {
    let rec = etna_telemetry::read_recording(recording).map_err(|e| e.to_string())?;
    Ok(losses_of(&rec))
}

/// [`recorder_losses`] of a recording read already.
fn losses_of(rec: &Recording) -> BTreeMap<String, (u64, u64)> {
    let mut last: BTreeMap<String, u32> = BTreeMap::new();
    let mut out: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    let mut sorted: Vec<_> = rec
        .messages
        .iter()
        .filter(|m| m.topic.starts_with("etna/"))
        .collect();
    sorted.sort_by_key(|m| (m.topic.clone(), m.sequence));
    for m in sorted {
        let entry = out.entry(m.topic.clone()).or_default();
        entry.0 += 1;
        if let Some(prev) = last.insert(m.topic.clone(), m.sequence) {
            if m.sequence > prev + 1 {
                entry.1 += u64::from(m.sequence - prev - 1);
            }
        }
    }
    out
}

/// Publish → record latency of every bus service in a realtime recording
/// (MCAP log − publish time, see [`etna_telemetry::publish_latency`]); an
/// error for a recording whose log times are the samples' stamps (lockstep,
/// in-process), where there is none to measure.
///
/// Only the bus services: the Foxglove views (`/tf`, `/rover/*`) carry the
/// times of the sample they show, so they would repeat its row, and the
/// diagnostics (`etna/diag/*`, 1 Hz) are no part of the data flow.
pub fn recorder_latencies(recording: &Path) -> Result<BTreeMap<String, LatencySummary>, String> {
    let rec = etna_telemetry::read_recording(recording).map_err(|e| e.to_string())?;
    latencies_of(&rec).ok_or_else(|| {
        format!(
            "{}: its log times are the samples' stamps (a lockstep or in-process recording), \
             there is no publish → record latency in it",
            recording.display()
        )
    })
}

/// [`recorder_latencies`] of a recording read already; `None` for stamped log times.
fn latencies_of(rec: &Recording) -> Option<BTreeMap<String, LatencySummary>> {
    (LogTime::of(rec) == LogTime::Receive).then(|| {
        etna_telemetry::publish_to_log_latencies(rec, |t| Topic::from_service_name(t).is_some())
    })
}

/// The publish → record latency table as etna-deploy prints it, µs.
pub fn latency_table(latencies: &BTreeMap<String, LatencySummary>) -> String {
    let width = latencies.keys().map(|k| k.len()).max().unwrap_or(0);
    let mut out = format!(
        "{:width$}  {:>8}  {:>9}  {:>9}  {:>9}\n",
        "publish → record [µs]", "messages", "p50", "p99", "max"
    );
    let us = |ns: i64| format!("{:.1}", ns as f64 / 1000.0);
    for (service, l) in latencies {
        out.push_str(&format!(
            "{service:width$}  {:>8}  {:>9}  {:>9}  {:>9}\n",
            l.count,
            us(l.p50_ns),
            us(l.p99_ns),
            us(l.max_ns)
        ));
    }
    out
}

fn floor(c: &MachineFloor) -> Option<CyclictestResult> {
    let r = c.result()?;
    let histogram = r
        .histogram
        .iter()
        .enumerate()
        .filter(|(_, n)| **n > 0)
        .map(|(us, n)| (us as u64, *n))
        .collect();
    Some(CyclictestResult {
        min_us: r.min_us as f64,
        avg_us: r.avg_us as f64,
        p50_us: r.p50_us as f64,
        p99_us: r.p99_us as f64,
        p999_us: r.p99_9_us as f64,
        max_us: r.max_us as f64,
        histogram,
    })
}

/// Cycle period of every node the scenario configures, by the name its
/// diagnostics carry, ns: the lateness budget of a SCHED_OTHER process
/// (see [`etna_telemetry::report`]). The nodes are built exactly as the
/// graph builds them, so the period is the one they ran at.
pub fn node_periods_ns(scenario: &Scenario) -> Result<BTreeMap<String, u64>, String> {
    Ok(crate::sim::build_nodes(scenario)?
        .iter()
        .map(|n| (n.name().to_string(), n.period_ticks().max(1) * TICK_NS))
        .collect())
}

/// The nodes the scenario configures that the HAL's tick wakes (the RTC
/// loops), by the name their diagnostics carry: their lateness is judged end
/// to end, not against cyclictest (see [`etna_telemetry::report`]).
pub fn tick_woken_nodes(scenario: &Scenario) -> Result<BTreeSet<String>, String> {
    Ok(crate::sim::build_nodes(scenario)?
        .iter()
        .filter(|n| n.side() == etna_runtime::Side::Rtc)
        .map(|n| n.name().to_string())
        .collect())
}

/// What [`write_run_report`] found in the run's recording.
#[derive(Debug, Clone)]
pub struct RunResults {
    /// Tracking (and arm, whole-body) results; `None` without a recording.
    pub scenario: Option<ScenarioResults>,
    /// Publish → record latency per bus service ([`recorder_latencies`]);
    /// `None` without a recording or for a lockstep one.
    pub latencies: Option<BTreeMap<String, LatencySummary>>,
}

/// Writes metrics, plots and `report.md` into `out_dir`; returns the scenario results if a recording exists.
pub fn write_run_results(
    out_dir: &Path,
    title: &str,
    scenario: &Scenario,
    diags: Vec<Diag>,
    machine_floor: &MachineFloor,
    incidents: &[Incident],
) -> Result<Option<ScenarioResults>, String> {
    write_run_report(out_dir, title, scenario, diags, machine_floor, incidents).map(|r| r.scenario)
}

/// [`write_run_results`], also returning the recording's publish → record latencies.
pub fn write_run_report(
    out_dir: &Path,
    title: &str,
    scenario: &Scenario,
    diags: Vec<Diag>,
    machine_floor: &MachineFloor,
    incidents: &[Incident],
) -> Result<RunResults, String> {
    let recording = out_dir.join("recording.mcap");
    let mut latencies = None;
    let mut extra = Vec::new();
    // Samples the recorder received but could not write (disk full, a
    // file-size limit): a loss the recording itself cannot show.
    let unwritten = diags
        .iter()
        .filter(|d| d.process.as_str() == "recorder")
        .flat_map(|d| etna_runtime::NamedCounters::of_diag(d).collect::<Vec<_>>())
        .find(|(name, _)| *name == "unwritten")
        .map(|(_, v)| v);
    if let Some(n) = unwritten {
        extra.push((
            "recorder: samples not written (disk full, file-size limit)".into(),
            n.to_string(),
        ));
    }
    extra.push((
        "incidents (deaths, restarts)".into(),
        if incidents.is_empty() {
            "none".into()
        } else {
            incidents.len().to_string()
        },
    ));
    for (n, i) in incidents.iter().enumerate() {
        extra.push((format!("incident {}", n + 1), i.to_string()));
    }
    let results = if recording.exists() {
        let r = evaluate(
            &recording,
            &scenario.platform,
            &scenario.trajectory,
            scenario.run.settle_s,
            out_dir,
        )?;
        let mut r = r;
        r.arm = crate::sim::arm_tracking(scenario, &recording, out_dir)?;
        r.whole_body = crate::sim::whole_body(scenario, &recording, out_dir)?;
        r.whole_body_tracking = crate::sim::whole_body_tracking(scenario, &recording, out_dir)?;
        let m = &r.metrics;
        extra.push((
            format!(
                "tracking RMSE after {:.0} s (translational, body x, body y, θ)",
                m.settling_time_s
            ),
            tracking_cell(m),
        ));
        let rec = etna_telemetry::read_recording(&recording).map_err(|e| e.to_string())?;
        let losses = losses_of(&rec);
        latencies = latencies_of(&rec);
        if latencies.is_none() {
            extra.push((
                "publish → record latency".into(),
                "not applicable: log time = the samples' stamp (lockstep)".into(),
            ));
        }
        drop(rec);
        let total: u64 = losses.values().map(|v| v.0).sum();
        let lost: u64 = losses.values().map(|v| v.1).sum();
        extra.push((
            "recorder: messages / lost (budget 0)".into(),
            format!("{total} / {lost} on {} channels", losses.len()),
        ));
        for (topic, (n, l)) in &losses {
            if *l > 0 {
                extra.push((format!("lost on {topic}"), format!("{l} of {n}")));
            }
        }
        extra.push((
            "recording complete (footer written)".into(),
            r.complete.to_string(),
        ));
        let segments = (1..)
            .take_while(|&n| etna_telemetry::segment_path(&recording, n).exists())
            .count();
        if segments > 0 {
            extra.push((
                "recording segments (the recorder was restarted)".into(),
                format!(
                    "{}: recording.mcap (cut at its last chunk), then {segments} more, \
                     joined in this report",
                    segments + 1
                ),
            ));
        }
        Some(r)
    } else {
        extra.push(("recording".into(), "none was written".into()));
        None
    };
    match machine_floor {
        MachineFloor::NotInstalled => extra.push((
            "machine floor".into(),
            "cyclictest not installed (apt-get install rt-tests)".into(),
        )),
        MachineFloor::NotApplicable(why) => {
            extra.push(("machine floor".into(), format!("not measured: {why}")))
        }
        _ => {}
    }
    let input = ReportInput {
        title: title.to_string(),
        processes: diags,
        cyclictest: floor(machine_floor),
        periods_ns: node_periods_ns(scenario)?,
        woken_by_tick: tick_woken_nodes(scenario)?,
        publish_to_record: latencies.clone(),
        extra,
    };
    write_report(out_dir, &input, &LatencyBudgets::default()).map_err(|e| e.to_string())?;
    Ok(RunResults {
        scenario: results,
        latencies,
    })
}

/// The report's tracking RMSE cell; a run that ended before the settling
/// time says it was not scored (an RMSE of 0 over nothing would read as
/// perfect tracking).
pub(crate) fn tracking_cell(m: &etna_evaluation::tracking::TrackingMetrics) -> String {
    if m.samples == 0 {
        return "not scored: no sample after the settling time (the run ended first)".to_string();
    }
    format!(
        "{:.4} m, {:.4} m, {:.4} m, {:.4} rad over {} samples (max {:.4} m)",
        m.rmse_translation_m,
        m.rmse_body_x_m,
        m.rmse_body_y_m,
        m.rmse_theta_rad,
        m.samples,
        m.max_translation_error_m
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rtc_loops_are_the_nodes_woken_by_the_hal_tick() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/figure_eight.toml");
        let scenario = Scenario::load(&path).unwrap();
        let woken = tick_woken_nodes(&scenario).unwrap();
        let expected: BTreeSet<String> = [
            "arm_torque_loop",
            "steering_position_loop",
            "wheel_torque_interface",
        ]
        .map(String::from)
        .into();
        assert_eq!(woken, expected);
        // The OBC services keep the budget of their own period (the HAL,
        // built apart from these nodes, its timer's).
        let periods = node_periods_ns(&scenario).unwrap();
        for obc in ["ekf", "planner", "lbmpc"] {
            assert!(periods.contains_key(obc), "{obc}");
        }
    }

    #[test]
    fn a_run_with_no_scored_sample_is_reported_as_not_scored() {
        let json = r#"{"final_translation_error_m":0.0,"max_abs_world_x_m":0.0,"max_abs_world_y_m":0.0,
            "max_translation_error_m":0.0,"rmse_body_x_m":0.0,"rmse_body_y_m":0.0,"rmse_theta_rad":0.0,
            "rmse_translation_m":0.0,"rmse_world_x_m":0.0,"rmse_world_y_m":0.0,"samples":0,"settling_time_s":20.0}"#;
        let mut m: etna_evaluation::tracking::TrackingMetrics = serde_json::from_str(json).unwrap();
        assert!(
            tracking_cell(&m).starts_with("not scored"),
            "{}",
            tracking_cell(&m)
        );
        m.samples = 40_000;
        m.rmse_translation_m = 0.00123;
        m.max_translation_error_m = 0.004;
        assert_eq!(
            tracking_cell(&m),
            "0.0012 m, 0.0000 m, 0.0000 m, 0.0000 rad over 40000 samples (max 0.0040 m)"
        );
        assert!(crate::sim::tracking_line(&m)
            .starts_with("tracking after 20 s: translational RMSE 0.0012 m"));
        m.samples = 0;
        assert!(crate::sim::tracking_line(&m).contains("not scored"));
    }
    use etna_contracts::{GroundTruth, Sample};
    use etna_recorder::{RecordingSink, LOG_TIME_METADATA};
    use etna_runtime::SampleVisitor;
    use etna_telemetry::McapRecorder;

    #[test]
    fn latencies_are_per_bus_service_with_nearest_rank_percentiles() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("recording.mcap");
        let mut rec = McapRecorder::create(&path).unwrap();
        rec.write_metadata(LOG_TIME_METADATA, &LogTime::metadata())
            .unwrap();
        let schema = r#"{"type":"object"}"#;
        let state = rec
            .add_channel("etna/hal/platform_state", "etna.PlatformState", schema)
            .unwrap();
        let cmd = rec
            .add_channel("etna/obc/velocity_cmd", "etna.VelocityCmd", schema)
            .unwrap();
        let tf = rec
            .add_channel("/tf", "foxglove.FrameTransform", schema)
            .unwrap();
        let diag = rec
            .add_channel("etna/diag/ekf", "etna.Diag", schema)
            .unwrap();
        // platform_state, 1 ms apart: 300, 900, 100, 700, 500 µs late.
        for (i, us) in [300u64, 900, 100, 700, 500].into_iter().enumerate() {
            let publish = 5_000_000_000 + i as u64 * 1_000_000;
            let log = publish + us * 1_000;
            rec.write(state, log, publish, b"{}", i as u32).unwrap();
            // The view repeats its sample's times; the diagnostics are no
            // data flow: neither is listed.
            rec.write(tf, log, publish, b"{}", i as u32).unwrap();
            rec.write(diag, log + 50_000_000, publish, b"{}", i as u32)
                .unwrap();
        }
        // velocity_cmd: 2 ms and 4 ms.
        rec.write(cmd, 6_002_000_000, 6_000_000_000, b"{}", 0)
            .unwrap();
        rec.write(cmd, 6_024_000_000, 6_020_000_000, b"{}", 1)
            .unwrap();
        rec.finish().unwrap();

        let l = recorder_latencies(&path).unwrap();
        assert_eq!(
            l.keys().map(String::as_str).collect::<Vec<_>>(),
            ["etna/hal/platform_state", "etna/obc/velocity_cmd"]
        );
        // Sorted 100 300 500 700 900 µs: p50 → ⌈2.5⌉ = 3rd, p99 → ⌈4.95⌉ = 5th.
        assert_eq!(
            l["etna/hal/platform_state"],
            LatencySummary {
                count: 5,
                min_ns: 100_000,
                p50_ns: 500_000,
                p99_ns: 900_000,
                max_ns: 900_000
            }
        );
        // Two values: p50 → 1st, p99 → 2nd.
        let c = l["etna/obc/velocity_cmd"];
        assert_eq!((c.count, c.p50_ns, c.p99_ns), (2, 2_000_000, 4_000_000));
        let table = latency_table(&l);
        assert!(
            table.contains("etna/hal/platform_state         5      500.0      900.0      900.0"),
            "{table}"
        );
    }

    /// A ground-truth sample and a diagnostics sample, recorded through `sink`.
    fn record_samples(mut sink: RecordingSink) {
        for seq in 1..=3u64 {
            let mut gt = GroundTruth::zeroed();
            gt.header.seq = seq;
            gt.header.tick = seq;
            gt.header.stamp_ns = etna_runtime::clock::monotonic_ns();
            sink.visit(Topic::ground_truth, &gt);
        }
        let mut d = Diag::default();
        d.header.stamp_ns = etna_runtime::clock::monotonic_ns();
        sink.record_diag("ekf", &d).unwrap();
        sink.finish().unwrap();
    }

    const GT: &str = "etna/hal/ground_truth";

    #[test]
    fn realtime_recordings_log_the_receive_time_and_lockstep_ones_the_stamp() {
        let dir = tempfile::tempdir().unwrap();
        let realtime = dir.path().join("realtime.mcap");
        record_samples(RecordingSink::create_with(&realtime, LogTime::Receive).unwrap());
        let rec = etna_telemetry::read_recording(&realtime).unwrap();
        assert_eq!(LogTime::of(&rec), LogTime::Receive);
        // Received after it was stamped, the Foxglove views at their
        // sample's times.
        for m in &rec.messages {
            assert!(m.log_time_ns >= m.publish_time_ns, "{}", m.topic);
        }
        let times = |topic: &str| -> Vec<(u64, u64)> {
            rec.on_topic(topic)
                .map(|m| (m.log_time_ns, m.publish_time_ns))
                .collect()
        };
        assert_eq!(times("/tf"), times(GT));
        assert_eq!(times("/rover/ground_truth_pose"), times("/tf"));
        let l = recorder_latencies(&realtime).unwrap();
        assert_eq!(l.keys().collect::<Vec<_>>(), [GT]);
        assert_eq!(l[GT].count, 3);

        let lockstep = dir.path().join("lockstep.mcap");
        record_samples(RecordingSink::create(&lockstep).unwrap());
        let rec = etna_telemetry::read_recording(&lockstep).unwrap();
        assert_eq!(LogTime::of(&rec), LogTime::Stamp);
        assert!(rec.metadata.is_empty());
        assert!(rec
            .messages
            .iter()
            .all(|m| m.log_time_ns == m.publish_time_ns));
        let err = recorder_latencies(&lockstep).unwrap_err();
        assert!(err.contains("log times are the samples' stamps"), "{err}");
    }
}
