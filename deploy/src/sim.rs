//! In-process runs: the same node cores as the process graph, composed in
//! one process on lockstep time with exactly the graph's visibility rule
//! (HAL samples of tick k visible at k, node samples from k + 1), as fast as
//! the machine allows. Writes the same MCAP plus `metrics.json`.

use etna_contracts::TICK_NS;
use etna_evaluation::{evaluate, ScenarioResults};
use etna_hal_sim::node::HalNode;
use etna_recorder::RecordingSink;
use etna_runtime::{is_due, Bus, ClockMode, Node, Outbox, Sequences, Stamp, StepContext};
use etna_scenario::Scenario;
use std::path::{Path, PathBuf};

/// Options of an in-process run.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// Scenario file.
    pub scenario: PathBuf,
    /// Output directory (recording.mcap, metrics.json, plots).
    pub out_dir: PathBuf,
    /// Override of the scenario's duration, s.
    pub duration_s: Option<f64>,
    /// Override of the scenario's trajectory by a CSV file.
    pub trajectory: Option<PathBuf>,
}

/// Every node of the default graph except the HAL, built from the scenario.
pub fn build_nodes(s: &Scenario) -> Result<Vec<Box<dyn Node>>, String> {
    Ok(vec![
        Box::new(etna_steering_position_loop::SteeringNode::from_scenario(s)?),
        Box::new(etna_wheel_torque_interface::WheelNode::from_scenario(s)?),
        Box::new(etna_arm_torque_loop::ArmNode::from_scenario(s)?),
        Box::new(etna_planner::PlannerNode::from_scenario(s)?),
        Box::new(etna_lbmpc::LbmpcNode::from_scenario(s)?),
        Box::new(etna_ekf::EkfNode::from_scenario(s)?),
    ])
}

/// Runs `scenario` for `ticks` ticks, recording into `sink`.
pub fn run_lockstep(
    scenario: &Scenario,
    ticks: u64,
    sink: &mut RecordingSink,
) -> Result<(), String> {
    let sim = etna_hal_sim::build_simulator(&scenario.platform, &scenario.simulator)?;
    let mut hal = HalNode::new(sim, &scenario.simulator, ticks);
    let mut nodes = build_nodes(scenario)?;
    let mut hal_seq = Sequences::default();
    let mut seqs: Vec<Sequences> = nodes.iter().map(|_| Sequences::default()).collect();
    let mut outboxes: Vec<Outbox> = nodes.iter().map(|_| Outbox::default()).collect();
    let mut hal_out = Outbox::default();
    let mut bus = Bus::default();
    for tick in 0..=ticks {
        let ctx = StepContext {
            tick,
            now_ns: tick * TICK_NS,
            clock: ClockMode::Lockstep,
        };
        hal.step(&ctx, &bus, &mut hal_out);
        // The HAL shell stamps its outputs without an input stamp.
        let stamp = Stamp {
            input_stamp_ns: 0,
            ..Stamp::lockstep(tick, hal.source(), &bus)
        };
        hal_out.stamp(&stamp, &mut hal_seq);
        hal_out.visit(sink);
        hal_out.merge_into(&mut bus);
        for ((node, out), seq) in nodes
            .iter_mut()
            .zip(outboxes.iter_mut())
            .zip(seqs.iter_mut())
        {
            if is_due(tick, node.period_ticks()) {
                node.step(&ctx, &bus, out);
                let stamp = Stamp::lockstep(tick, node.source(), &bus);
                out.stamp(&stamp, seq);
            }
        }
        // Node outputs of tick k become visible at k + 1, as in the graph.
        for out in outboxes.iter_mut() {
            out.visit(sink);
            out.merge_into(&mut bus);
        }
        let (errors, err) = sink.take_write_error();
        if let Some(e) = err {
            return Err(format!("recording failed ({errors} errors): {e}"));
        }
        if hal.finished() {
            break;
        }
    }
    Ok(())
}

/// Runs a scenario in process and evaluates it.
pub fn run_scenario(opts: &SimOptions) -> Result<ScenarioResults, String> {
    let scenario = etna_scenario::load_or_default(Some(&opts.scenario), opts.trajectory.as_deref())
        .map_err(|e| e.to_string())?;
    let ticks = match opts.duration_s {
        Some(d) if d.is_finite() && d > 0.0 => (d * 1000.0).round() as u64,
        Some(d) => return Err(format!("--duration must be > 0, got {d}")),
        None => scenario.ticks(),
    };
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| format!("{}: {e}", opts.out_dir.display()))?;
    let recording = opts.out_dir.join("recording.mcap");
    let mut sink = RecordingSink::create(&recording).map_err(|e| e.to_string())?;
    run_lockstep(&scenario, ticks, &mut sink)?;
    sink.finish().map_err(|e| e.to_string())?;
    evaluate(
        &recording,
        &scenario.platform,
        &scenario.trajectory,
        scenario.run.settle_s,
        &opts.out_dir,
    )
}

/// Runs the scenario at `scenario_path`, writing results to `out_dir`.
pub fn run(scenario_path: &Path, out_dir: &Path) -> Result<(), String> {
    let opts = SimOptions {
        scenario: scenario_path.to_path_buf(),
        out_dir: out_dir.to_path_buf(),
        duration_s: None,
        trajectory: None,
    };
    let r = run_scenario(&opts)?;
    print_results(&r, out_dir);
    Ok(())
}

/// Prints the metrics in one block.
pub fn print_results(r: &ScenarioResults, out_dir: &Path) {
    let m = &r.metrics;
    println!(
        "tracking after {:.0} s: translational RMSE {:.4} m (body x {:.4} m, body y {:.4} m, θ {:.4} rad), max {:.4} m over {} samples",
        m.settling_time_s, m.rmse_translation_m, m.rmse_body_x_m, m.rmse_body_y_m, m.rmse_theta_rad, m.max_translation_error_m, m.samples
    );
    if let Some(s) = &r.slip {
        println!("{}", s.summary_line());
    }
    println!("results in {}", out_dir.display());
}
