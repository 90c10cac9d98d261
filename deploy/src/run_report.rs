//! What `etna-deploy run` writes after the graph stopped: tracking metrics
//! and plots from the recording, recorder losses, and the latency/jitter
//! report with the machine floor beside it.

use crate::cyclictest::MachineFloor;
use crate::supervisor::Incident;
use etna_contracts::{Diag, TICK_NS};
use etna_evaluation::{evaluate, ScenarioResults};
use etna_scenario::Scenario;
use etna_telemetry::report::{write_report, CyclictestResult, LatencyBudgets, ReportInput};
use std::collections::BTreeMap;
use std::path::Path;

/// Samples missing per channel according to sequence gaps (per channel the
/// sequence counts up by one per sample of its single publisher).
pub fn recorder_losses(recording: &Path) -> Result<BTreeMap<String, (u64, u64)>, String> {
    let rec = etna_telemetry::read_recording(recording).map_err(|e| e.to_string())?;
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
    Ok(out)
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

/// Writes metrics, plots and `report.md` into `out_dir`; returns the scenario results if a recording exists.
pub fn write_run_results(
    out_dir: &Path,
    title: &str,
    scenario: &Scenario,
    diags: Vec<Diag>,
    machine_floor: &MachineFloor,
    incidents: &[Incident],
) -> Result<Option<ScenarioResults>, String> {
    let recording = out_dir.join("recording.mcap");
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
            format!(
                "{:.4} m, {:.4} m, {:.4} m, {:.4} rad over {} samples (max {:.4} m)",
                m.rmse_translation_m,
                m.rmse_body_x_m,
                m.rmse_body_y_m,
                m.rmse_theta_rad,
                m.samples,
                m.max_translation_error_m
            ),
        ));
        let losses = recorder_losses(&recording)?;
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
        extra,
    };
    write_report(out_dir, &input, &LatencyBudgets::default()).map_err(|e| e.to_string())?;
    Ok(results)
}
