//! In-process runs: the same node cores as the process graph, composed in
//! one process by [`etna_runtime::in_process`] (the graph's tick, visibility
//! and subscription rules), as fast as the machine allows. Writes the same
//! MCAP plus `metrics.json`.

use etna_evaluation::{evaluate, ScenarioResults};
use etna_hal_sim::config::SimConfig;
use etna_hal_sim::SimHal;
use etna_recorder::RecordingSink;
use etna_runtime::{InProcessGraph, Node};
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

/// The nodes of the default graph except the HAL, in the order the
/// in-process runner steps them.
pub const NODE_NAMES: [&str; 6] = [
    "steering_position_loop",
    "wheel_torque_interface",
    "arm_torque_loop",
    "planner",
    "lbmpc",
    "ekf",
];

/// The node called `name` (a process of the graph, or an entry of its
/// `hosts`), built from the scenario; `None` if etna has no node of that
/// name. `hal_sim` is the HAL of [`build_hal`].
pub fn build_node(name: &str, s: &Scenario) -> Option<Result<Box<dyn Node>, String>> {
    fn boxed<N: Node + 'static>(n: Result<N, String>) -> Result<Box<dyn Node>, String> {
        n.map(|n| Box::new(n) as Box<dyn Node>)
    }
    // A refusal names the scenario file and the line of the key.
    let built = match name {
        "steering_position_loop" => {
            boxed(etna_steering_position_loop::SteeringNode::from_scenario(s))
        }
        "wheel_torque_interface" => boxed(etna_wheel_torque_interface::WheelNode::from_scenario(s)),
        "arm_torque_loop" => boxed(etna_arm_torque_loop::ArmNode::from_scenario(s)),
        "planner" => boxed(etna_planner::PlannerNode::from_scenario(s)),
        "lbmpc" => boxed(etna_lbmpc::LbmpcNode::from_scenario(s)),
        "ekf" => boxed(etna_ekf::EkfNode::from_scenario(s)),
        "hal_sim" => boxed(build_hal(s, s.ticks())),
        _ => return None,
    };
    Some(built.map_err(|e| s.locate(&e)))
}

/// Every node of the default graph except the HAL, built from the scenario.
pub fn build_nodes(s: &Scenario) -> Result<Vec<Box<dyn Node>>, String> {
    NODE_NAMES
        .iter()
        .map(|name| build_node(name, s).expect("NODE_NAMES are nodes"))
        .collect()
}

/// The HAL node of the scenario (`[simulator]`), running for `ticks` ticks.
pub fn build_hal(s: &Scenario, ticks: u64) -> Result<SimHal, String> {
    let config = SimConfig::from_scenario(s).map_err(|e| e.to_string())?;
    etna_hal_sim::hal_node(&s.platform, &config, ticks)
}

/// Runs `scenario` for `ticks` ticks, recording into `sink`, with the
/// runtime's in-process runner (the graph's tick and visibility rules).
pub fn run_lockstep(
    scenario: &Scenario,
    ticks: u64,
    sink: &mut RecordingSink,
) -> Result<(), String> {
    let mut hal = build_hal(scenario, ticks)?;
    let mut nodes = build_nodes(scenario)?;
    let composed: Vec<&dyn Node> = nodes.iter().map(|n| &**n as &dyn Node).collect();
    let refusals = etna_runtime::watchdog::check_nodes(&composed);
    if !refusals.is_empty() {
        return Err(refusals
            .iter()
            .map(|r| scenario.locate(r))
            .collect::<Vec<_>>()
            .join("\n"));
    }
    let nodes: Vec<&mut dyn Node> = nodes
        .iter_mut()
        .map(|n| &mut **n as &mut dyn Node)
        .collect();
    InProcessGraph::new(&mut hal, nodes).run(ticks, sink, |sink| match sink.take_write_error() {
        (errors, Some(e)) => Err(format!("recording failed ({errors} errors): {e}")),
        _ => Ok(()),
    })
}

/// Runs a scenario in process and evaluates it.
pub fn run_scenario(opts: &SimOptions) -> Result<ScenarioResults, String> {
    let scenario = etna_scenario::load_or_default(Some(&opts.scenario), opts.trajectory.as_deref())
        .map_err(|e| e.to_string())?;
    let ticks = match opts.duration_s {
        Some(d) if d.is_finite() && d > 0.0 => etna_contracts::ticks_from_seconds(d),
        Some(d) => return Err(format!("--duration must be > 0, got {d}")),
        None => scenario.ticks(),
    };
    std::fs::create_dir_all(&opts.out_dir)
        .map_err(|e| format!("{}: {e}", opts.out_dir.display()))?;
    let recording = opts.out_dir.join("recording.mcap");
    let mut sink = RecordingSink::create(&recording).map_err(|e| e.to_string())?;
    sink.write_metadata(
        crate::replay::recorded_scenario::SCENARIO_METADATA,
        &crate::replay::recorded_scenario::scenario_metadata(&scenario),
    )
    .map_err(|e| e.to_string())?;
    run_lockstep(&scenario, ticks, &mut sink)?;
    sink.finish().map_err(|e| e.to_string())?;
    let mut results = evaluate(
        &recording,
        &scenario.platform,
        &scenario.trajectory,
        scenario.run.settle_s,
        &opts.out_dir,
    )?;
    results.odometry_distance = odometry_distance(&scenario, &recording, &opts.out_dir)?;
    results.arm = arm_tracking(&scenario, &recording, &opts.out_dir)?;
    results.whole_body = whole_body(&scenario, &recording, &opts.out_dir)?;
    results.whole_body_tracking = whole_body_tracking(&scenario, &recording, &opts.out_dir)?;
    Ok(results)
}

/// The arm controller's metrics and plots ([`etna_evaluation::arm_tracking`])
/// of a run whose scenario moves the arm or scripts external joint torques.
pub fn arm_tracking(
    scenario: &Scenario,
    recording: &Path,
    out_dir: &Path,
) -> Result<Option<etna_evaluation::arm_tracking::ArmMetrics>, String> {
    use etna_evaluation::arm_tracking::{write, JointTorqueWindow};
    use etna_hal_sim::physics::wrench_schedule::WrenchTarget;
    let arm: etna_control::arm_section::ArmSection =
        scenario.section("arm").parse().map_err(|e| e.to_string())?;
    let sim =
        etna_hal_sim::config::SimConfig::from_scenario(scenario).map_err(|e| e.to_string())?;
    let mut windows = Vec::new();
    if let Some(table) = &sim.physics {
        let physics = etna_hal_sim::physics::PhysicsParams::from_table(&scenario.file, table)
            .map_err(|e| e.to_string())?;
        for w in physics
            .external_wrench
            .iter()
            .filter(|w| w.at == WrenchTarget::Joints)
        {
            windows.push(JointTorqueWindow {
                start_s: w.start,
                duration_s: w.duration,
                torque: w.wrench,
            });
        }
    }
    if !arm.planner_publishes() && windows.is_empty() {
        return Ok(None);
    }
    let rec =
        etna_telemetry::mcap_reader::read_recording_topics(recording, &["etna/rtc/arm_status"])
            .map_err(|e| e.to_string())?;
    write(&rec, scenario.run.settle_s, &windows, out_dir)
}

/// The whole-body impedance metrics and plots ([`etna_evaluation::whole_body`])
/// of a run whose scenario configures `[arm.whole_body]`.
pub fn whole_body(
    scenario: &Scenario,
    recording: &Path,
    out_dir: &Path,
) -> Result<Option<etna_evaluation::whole_body::WholeBodyMetrics>, String> {
    let arm: etna_control::arm_section::ArmSection =
        scenario.section("arm").parse().map_err(|e| e.to_string())?;
    if arm.whole_body.is_none() {
        return Ok(None);
    }
    let rec = etna_telemetry::mcap_reader::read_recording_topics(
        recording,
        &["etna/rtc/whole_body_status", "etna/hal/arm_state"],
    )
    .map_err(|e| e.to_string())?;
    etna_evaluation::whole_body::write(&rec, scenario.run.settle_s, out_dir)
}

/// The whole-body tracking metrics and plots
/// ([`etna_evaluation::whole_body_tracking`]) of a run whose scenario
/// configures `[arm.whole_body_tracking]`.
pub fn whole_body_tracking(
    scenario: &Scenario,
    recording: &Path,
    out_dir: &Path,
) -> Result<Option<etna_evaluation::whole_body_tracking::WholeBodyTrackingMetrics>, String> {
    let arm: etna_control::arm_section::ArmSection =
        scenario.section("arm").parse().map_err(|e| e.to_string())?;
    if arm.whole_body_tracking.is_none() {
        return Ok(None);
    }
    let rec = etna_telemetry::mcap_reader::read_recording_topics(
        recording,
        &[etna_evaluation::whole_body_tracking::TOPIC],
    )
    .map_err(|e| e.to_string())?;
    etna_evaluation::whole_body_tracking::write(&rec, scenario.run.settle_s, out_dir)
}

/// Drives shorter than this get no odometry distance report, m.
const MIN_REPORT_DISTANCE_M: f64 = 20.0;

/// The WO distance report of a physics-simulator run (its contact-model
/// slip is the realistic case; the kinematic simulator's slip is Eq. 4.2
/// itself): calibrated on the first 20 m, adaption from Table 4.1, the
/// terrain's soil patches as the loosened soil.
pub fn odometry_distance(
    scenario: &Scenario,
    recording: &Path,
    out_dir: &Path,
) -> Result<Option<etna_evaluation::odometry_distance::DistanceReport>, String> {
    use etna_evaluation::odometry_distance::{compute, write, DistanceReportConfig};
    let config = SimConfig::from_scenario(scenario).map_err(|e| e.to_string())?;
    let Some(table) = &config.physics else {
        return Ok(None);
    };
    let physics = etna_hal_sim::physics::PhysicsParams::from_table(&scenario.file, table)
        .map_err(|e| e.to_string())?;
    let terrain = physics.build_terrain().map_err(|e| e.to_string())?;
    let loosened = terrain
        .patches
        .iter()
        .map(|p| match p.region {
            etna_hal_sim::physics::terrain::Region::Rect { bounds } => bounds,
            // A disc counts by its bounding square.
            etna_hal_sim::physics::terrain::Region::Disc { centre, radius } => [
                centre[0] - radius,
                centre[0] + radius,
                centre[1] - radius,
                centre[1] + radius,
            ],
        })
        .collect();
    let report_config = DistanceReportConfig {
        calibrated: None,
        calibration_distance_m: 20.0,
        adaption_start: etna_model::slip::TABLE_4_1,
        adaption: Default::default(),
        loosened,
    };
    let rec = etna_telemetry::mcap_reader::read_recording_topics(
        recording,
        &[
            "etna/hal/platform_state",
            "etna/hal/ground_truth",
            "etna/obc/pose",
        ],
    )
    .map_err(|e| e.to_string())?;
    let report = compute(&rec, &scenario.platform, &report_config)?
        .filter(|r| r.distance_m >= MIN_REPORT_DISTANCE_M);
    if let Some(r) = &report {
        write(r, out_dir)?;
    }
    Ok(report)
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

/// The tracking line of the results: the RMSEs after the settling time, or,
/// for a run that ended before it, that it was not scored (an RMSE of 0
/// over nothing would read as perfect tracking).
pub fn tracking_line(m: &etna_evaluation::tracking::TrackingMetrics) -> String {
    if m.samples == 0 {
        return format!(
            "tracking: not scored, no sample after {:.0} s (scoring starts there, after the \
             settling time; run longer than that)",
            m.settling_time_s
        );
    }
    format!(
        "tracking after {:.0} s: translational RMSE {:.4} m (body x {:.4} m, body y {:.4} m, θ {:.4} rad), max {:.4} m over {} samples",
        m.settling_time_s,
        m.rmse_translation_m,
        m.rmse_body_x_m,
        m.rmse_body_y_m,
        m.rmse_theta_rad,
        m.max_translation_error_m,
        m.samples
    )
}

/// Prints the metrics in one block.
pub fn print_results(r: &ScenarioResults, out_dir: &Path) {
    println!("{}", tracking_line(&r.metrics));
    if let Some(s) = &r.slip {
        println!("{}", s.summary_line());
    }
    if let Some(w) = &r.whole_body_tracking {
        println!(
            "whole-body tracking: from {} s, RMSE {:.4} m / {:.2}° over {} tracking samples (max {:.4} m); final {:.4} m / {:.2}°; ν_ref max {:.3} m/s, sent max {:.3} m/s; {} inconsistent, {} rate-limited, {} speed-limited, {} hold-fault samples; V {:.3} → {:.4} J",
            w.active_from_s.map_or("never".to_string(), |t| format!("{t:.3}")),
            w.rmse_translation_m,
            w.rmse_rotation_deg,
            w.tracking_samples,
            w.max_translation_error_m,
            w.final_translation_error_m,
            w.final_rotation_deg,
            w.max_nu_reference_m_s,
            w.max_nu_sent_m_s,
            w.inconsistent_samples,
            w.rate_limited_samples,
            w.speed_limited_samples,
            w.hold_fault_samples,
            w.storage_start_j,
            w.storage_final_j
        );
    }
    if let Some(w) = &r.whole_body {
        println!(
            "whole body: from {} s, end-effector error max {:.4} m, final {:.4} m (x {:+.4} m); platform x {:+.3} … {:+.3} m; |τ| max {:?}; √J_R max {:.3}, √J_N max {:.3}; {} limited, {} clipped, {} hold-fault samples",
            w.active_from_s.map_or("never".to_string(), |t| format!("{t:.3}")),
            w.max_translation_error_m,
            w.final_translation_error_m,
            w.final_x_error_m,
            w.platform_x_min_m,
            w.platform_x_max_m,
            w.max_abs_command.map(|x| (x * 100.0).round() / 100.0),
            w.max_sqrt_range_cost,
            w.max_sqrt_null_space_cost,
            w.limited_samples,
            w.clipped_samples,
            w.hold_fault_samples
        );
    }
    if let Some(a) = &r.arm {
        println!(
            "arm: GTC from {} s, RMSE ‖η̃‖ {:.5} rad, ‖η̃̇‖ {:.5} rad/s, max ‖η̃‖ {:.5} rad, final {:.5} rad; {} refused switches, {} reference faults",
            a.gtc_from_s.map_or("never".to_string(), |t| format!("{t:.3}")),
            a.rmse_position_rad,
            a.rmse_velocity_rad_s,
            a.max_position_error_rad,
            a.final_position_error_rad,
            a.refused_switches,
            a.reference_faults
        );
        for w in &a.windows {
            println!(
                "  joint {} τ_ext {:+.2} N m: deflection {:+.5} rad (before {:+.5}), τ̂ {:+.3} N m, error at 0.2 s {:.2} %, settles (5 %) after {}",
                w.joint,
                w.applied_nm,
                w.deflection_rad,
                w.baseline_rad,
                w.estimate_nm,
                100.0 * w.estimate_error_at_0_2_s,
                w.observer_settling_s.map_or("never".into(), |t| format!("{t:.3} s"))
            );
        }
    }
    if let Some(d) = &r.odometry_distance {
        println!("{}", d.summary_line());
    }
    if let Some(p) = &r.lbmpc_prediction {
        println!(
            "DNN predictions of the MPC's errors (Fig. 4.11) over {} cycles: R² next step x {:.3}, y {:.3}, θ {:.3}; over the horizon x {:.3}, y {:.3}, θ {:.3}",
            p.cycles, p.r2_next_step[0], p.r2_next_step[1], p.r2_next_step[2], p.r2_horizon[0], p.r2_horizon[1], p.r2_horizon[2]
        );
    }
    println!("results in {}", out_dir.display());
}
