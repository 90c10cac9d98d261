//! Real-time factor of the hal_sim physics core with the full WMM (LRU2:
//! platform on terrain plus the dynamically coupled Jaco2), stepped in
//! lockstep at 1 kHz as fast as the machine allows. Budget: ≥ 20× real time
//! (issue 3).
//!
//! Two measurements over the same drive (velocity-mode wheels on the Etna
//! map, a joint PD holding the arm against gravity while the base moves):
//! - `core`: `PhysicsSim::step` alone;
//! - `hal`: the HAL node's lockstep tick (command mapping, simulator step,
//!   sensors incl. IMU, VO and ground truth, contract samples).
//!
//! `cargo run --release -p etna-perf --bin sim_bench -- [--json] [--smoke] [--seconds S]`

use etna_contracts::{arm_mode, drive_mode, flags, ArmCmd, Sample, SteeringCmd, WheelCmd};
use etna_hal_sim::config::{SimConfig, SimulatorKind};
use etna_hal_sim::physics::PhysicsSim;
use etna_hal_sim::{ActuatorCommand, RobotSimulator, WheelMode};
use etna_model::{PlatformModel, N_WHEELS};
use etna_runtime::{Bus, ClockMode, Node, Outbox, StepContext};
use serde_json::json;
use std::path::Path;
use std::time::Instant;

const BUDGET_RTF: f64 = 20.0;
const DT: f64 = 1e-3;
/// Jaco2 joint PD (as the arm torque loop's defaults).
const KP: [f64; 6] = [60.0, 120.0, 60.0, 15.0, 15.0, 10.0];
const KD: [f64; 6] = [6.0, 12.0, 6.0, 1.0, 1.0, 0.6];

struct Args {
    json: bool,
    smoke: bool,
    seconds: f64,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        json: false,
        smoke: false,
        seconds: 120.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--json" => args.json = true,
            "--smoke" => args.smoke = true,
            "--seconds" => {
                let v = it.next().ok_or("--seconds needs a value")?;
                args.seconds = v
                    .parse::<f64>()
                    .ok()
                    .filter(|s| s.is_finite() && *s > 0.0)
                    .ok_or(format!("--seconds: `{v}` is not a positive number"))?;
            }
            "--help" | "-h" => {
                println!("sim_bench [--json] [--smoke] [--seconds S]");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument `{other}` (try --help)")),
        }
    }
    if args.smoke {
        args.seconds = args.seconds.min(2.0);
    }
    Ok(args)
}

fn config() -> SimConfig {
    let text = "kind = \"physics\"\nseed = 1\n[initial_pose]\nx = 10.0\ny = 10.0\ntheta = 0.7\n[physics]\nterrain = \"etna\"\n[physics.arm]\ncoupling = \"dynamic\"\n";
    let c = SimConfig::from_toml_str(Path::new("sim_bench.toml"), text).expect("bench config");
    assert_eq!(c.kind, SimulatorKind::Physics);
    c
}

/// Steering angles and wheel speeds of a body twist (Eq. 2.9 per wheel).
fn twist_to_wheels(model: &PlatformModel, twist: [f64; 3]) -> ([f64; N_WHEELS], [f64; N_WHEELS]) {
    let mut steer = [0.0; N_WHEELS];
    let mut speed = [0.0; N_WHEELS];
    for i in 0..N_WHEELS {
        let [lx, ly] = model.wheel_positions[i];
        let (vx, vy) = (twist[0] - twist[2] * ly, twist[1] + twist[2] * lx);
        steer[i] = vy.atan2(vx);
        speed[i] = vx.hypot(vy) / model.wheel_radius;
    }
    (steer, speed)
}

fn pd(q: &[f64], qd: &[f64], hold: &[f64]) -> [f64; 8] {
    let mut tau = [0.0; 8];
    for k in 0..6 {
        tau[k] = KP[k] * (hold[k] - q[k]) - KD[k] * qd[k];
    }
    tau
}

fn bench_core(model: &PlatformModel, config: &SimConfig, steps: u64) -> (f64, [f64; 3]) {
    let mut sim =
        PhysicsSim::new(model, config, Path::new("sim_bench.toml")).expect("physics core");
    assert!(sim.arm_is_dynamic());
    let (steer, speed) = twist_to_wheels(model, [0.3, 0.0, 0.05]);
    let mut cmd = ActuatorCommand {
        steering: steer,
        wheel_mode: WheelMode::Velocity,
        wheel_speed: speed,
        arm_hold: false,
        ..ActuatorCommand::default()
    };
    sim.set_steering(steer);
    let hold = config.arm.initial_q.clone();
    let start = Instant::now();
    for _ in 0..steps {
        let s = sim.state();
        cmd.arm_torque = pd(&s.arm_q[..6], &s.arm_qd[..6], &hold);
        sim.step(&cmd, DT);
    }
    let wall = start.elapsed().as_secs_f64();
    (wall, sim.state().position)
}

fn bench_hal(model: &PlatformModel, config: &SimConfig, steps: u64) -> f64 {
    let mut hal = etna_hal_sim::hal_node(model, config, steps).expect("physics core");
    let mut bus = Bus::default();
    let mut out = Outbox::default();
    let (steer, speed) = twist_to_wheels(model, [0.3, 0.0, 0.05]);
    let hold = config.arm.initial_q.clone();
    let start = Instant::now();
    for tick in 0..=steps {
        let mut s = SteeringCmd::zeroed();
        s.header.flags = flags::VALID;
        s.header.tick = tick.saturating_sub(1);
        s.angle = steer;
        let mut w = WheelCmd::zeroed();
        w.header = s.header;
        w.mode = drive_mode::VELOCITY;
        w.speed = speed;
        let mut a = ArmCmd::zeroed();
        a.header = s.header;
        a.mode = arm_mode::TORQUE;
        a.n_joints = 6;
        if let Some(state) = bus.arm_state {
            a.tau = pd(&state.q[..6], &state.qd[..6], &hold);
        }
        bus.steering_cmd = Some(s);
        bus.wheel_cmd = Some(w);
        bus.arm_cmd = Some(a);
        let ctx = StepContext {
            tick,
            now_ns: tick * etna_contracts::TICK_NS,
            clock: ClockMode::Lockstep,
        };
        hal.step(&ctx, &bus, &mut out);
        out.merge_into(&mut bus);
    }
    start.elapsed().as_secs_f64()
}

fn main() {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("sim_bench: {e}");
            std::process::exit(2);
        }
    };
    let model = PlatformModel::lru();
    let config = config();
    let steps = (args.seconds / DT).round() as u64;
    let (core_wall, end) = bench_core(&model, &config, steps);
    let hal_wall = bench_hal(&model, &config, steps);
    let sim_s = steps as f64 * DT;
    let core_rtf = sim_s / core_wall;
    let hal_rtf = sim_s / hal_wall;
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    println!(
        "physics core, full WMM (LRU2 + coupled Jaco2) on Etna, {sim_s:.0} s simulated ({profile}):"
    );
    println!(
        "  core step: {core_wall:.3} s wall, {:.2} µs/step, real-time factor {core_rtf:.1}× = {:.2} × the {BUDGET_RTF}× budget",
        core_wall / steps as f64 * 1e6,
        core_rtf / BUDGET_RTF
    );
    println!(
        "  HAL tick (sim + sensors + samples): {hal_wall:.3} s wall, {:.2} µs/tick, real-time factor {hal_rtf:.1}× = {:.2} × budget",
        hal_wall / steps as f64 * 1e6,
        hal_rtf / BUDGET_RTF
    );
    println!(
        "  final pose ({:.2}, {:.2}, {:.2}) m",
        end[0], end[1], end[2]
    );
    if args.json {
        let markdown = format!(
            "| what | wall s | µs/step | RTF | × budget (≥ {BUDGET_RTF}×) |\n|---|---|---|---|---|\n| PhysicsSim::step, LRU2 WMM | {core_wall:.3} | {:.2} | {core_rtf:.1} | {:.2} |\n| HAL lockstep tick | {hal_wall:.3} | {:.2} | {hal_rtf:.1} | {:.2} |\n\n{sim_s:.0} s simulated at 1 kHz on the Etna map, {profile} build{}.\n",
            core_wall / steps as f64 * 1e6,
            core_rtf / BUDGET_RTF,
            hal_wall / steps as f64 * 1e6,
            hal_rtf / BUDGET_RTF,
            if args.smoke { ", smoke run" } else { "" }
        );
        etna_perf::bench_line::print_result(&json!({
            "bench": "sim_bench",
            "title": "Physics simulator real-time factor (full WMM, lockstep)",
            "smoke": args.smoke,
            "profile": profile,
            "simulated_s": sim_s,
            "core_wall_s": core_wall,
            "core_us_per_step": core_wall / steps as f64 * 1e6,
            "core_rtf": core_rtf,
            "core_rtf_over_budget": core_rtf / BUDGET_RTF,
            "hal_wall_s": hal_wall,
            "hal_us_per_tick": hal_wall / steps as f64 * 1e6,
            "hal_rtf": hal_rtf,
            "hal_rtf_over_budget": hal_rtf / BUDGET_RTF,
            "markdown": markdown,
            "budgets": [
                {"what": "physics core RTF (full WMM)", "value": core_rtf, "budget": format!("≥ {BUDGET_RTF}"), "met": core_rtf >= BUDGET_RTF},
                {"what": "HAL lockstep tick RTF", "value": hal_rtf, "budget": format!("≥ {BUDGET_RTF}"), "met": hal_rtf >= BUDGET_RTF},
            ],
        }));
    }
}
