//! Compute time of one whole-body tracking step (§3.3.2–3.3.3, Eq.
//! 3.74–3.80) on the LRU2 (LRU platform + Jaco2): the task kinematics x,
//! J_a, J̇_a along the measured motion, the kinematic stability solve
//! (3.79)–(3.80) for (φ_ref, v_ref) and its rates, the reduced WMM dynamics
//! (2.33) at φ_ref, the damping by double diagonalisation of the extended
//! task and the torque law (3.74)–(3.75), timed call by call over
//! deterministic states around the manipulation pose of Exp. 3.4. Beside it,
//! in the same run and at the same states (the φ_ref, its rates and the v
//! the steps computed): one `reduced_dynamics` call alone, which the step
//! contains. How many steps ended in each [`TrackingOutcome`] is counted;
//! the fallbacks (Hold / ZeroTorque) must be few. Heap allocations per step
//! are counted with `etna_alloc_counter` (the controller must make none).
//!
//! ```text
//! wbt_bench [--json] [--smoke] [--quick]
//! ```
//! Budget (issue #14): one whole-body tracking step, including the
//! kinematic stability solve, p99 ≤ 150 µs.

use clap::Parser;
use etna_control::whole_body_tracking::{
    TrackingDesired, TrackingOutcome, TrackingState, WholeBodyTracking, WholeBodyTrackingConfig,
    WholeBodyTrackingWorkspace,
};
use etna_model::arm::{self, ArmData, Pose};
use etna_model::platform::constraints::steering_from_icr;
use etna_model::task::pose_coordinates;
use etna_model::wmm::{reduced_dynamics, SteeringConfiguration, WmmData, WmmModel};
use etna_perf::bench_line::print_result;
use etna_perf::call_times::{stats, time_calls as time, Rng};
use nalgebra::Vector6;
use serde_json::json;
use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::Path;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

/// p99 budget of one whole-body tracking step, µs.
const BUDGET_P99_US: f64 = 150.0;
/// The manipulation pose away from the singularities (Exp. 3.4), the
/// arm's joints.
const POSE: [f64; 6] = [0.549, 1.201, 1.328, 5.772, 3.923, 1.323];
/// At most this fraction of the timed steps may fall back to Hold /
/// ZeroTorque; more means the benchmark's states are bad.
const MAX_FALLBACK_FRACTION: f64 = 0.01;
/// Distinct states the steps cycle through.
const N_SAMPLES: usize = 512;

#[derive(Parser, Debug)]
#[command(
    about = "Compute time of one whole-body tracking step (kinematic stability + dynamics + law) on the LRU2"
)]
struct Args {
    /// Print the result as one JSON line (for perf_report).
    #[arg(long)]
    json: bool,
    /// A few steps: checks that numbers come out.
    #[arg(long)]
    smoke: bool,
    /// Fewer steps.
    #[arg(long)]
    quick: bool,
}

/// Measured state and desired motion of one step.
struct Sample {
    q: [f64; 9],
    body_velocity: [f64; 3],
    joint_velocity: [f64; 6],
    desired: TrackingDesired,
}

impl Sample {
    fn state(&self) -> TrackingState<'_> {
        TrackingState {
            q: &self.q,
            body_velocity: &self.body_velocity,
            joint_velocity: &self.joint_velocity,
        }
    }
}

/// States around the manipulation pose (η ± 0.1 rad, platform within ± 1 m,
/// heading ± 3 rad, ᵇw up to 5 cm/s and 0.05 rad/s, η̇ up to 0.1 rad/s), the
/// desired pose up to 3 cm / 0.03 rad away, moving at up to 5 cm/s and
/// 0.02 rad/s, the posture of the null-space joints up to 0.05 rad away,
/// ν_ref not limited.
fn samples(model: &WmmModel, n: usize) -> Vec<Sample> {
    let mut r = Rng(0x9e37_79b9_7f4a_7c15);
    let mut data = ArmData::new(&model.tree);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let mut q = [0.0; 9];
        q[0] = r.next(-1.0, 1.0);
        q[1] = r.next(-1.0, 1.0);
        q[2] = r.next(-3.0, 3.0);
        for i in 0..6 {
            q[3 + i] = POSE[i] + r.next(-0.1, 0.1);
        }
        arm::forward_kinematics(&model.tree, &mut data, &q);
        let x = pose_coordinates(&arm::frame_placement(&model.tree, &data, model.tree.tip));
        if x[4].cos().abs() < 0.2 {
            continue; // keep away from the yaw-pitch-roll singularity
        }
        let body_velocity = [
            r.next(-0.05, 0.05),
            r.next(-0.05, 0.05),
            r.next(-0.05, 0.05),
        ];
        let joint_velocity: [f64; 6] = std::array::from_fn(|_| r.next(-0.1, 0.1));
        let d: [f64; 6] = std::array::from_fn(|_| r.next(-0.03, 0.03));
        let pose = Pose::from_xyz_rpy(
            [x[0] + d[0], x[1] + d[1], x[2] + d[2]],
            [x[5] + d[5], x[4] + d[4], x[3] + d[3]],
        );
        let velocity = Vector6::from_fn(|k, _| r.next(-1.0, 1.0) * if k < 3 { 0.05 } else { 0.02 });
        let posture: [f64; 6] = std::array::from_fn(|k| q[3 + k] + r.next(-0.05, 0.05));
        out.push(Sample {
            q,
            body_velocity,
            joint_velocity,
            desired: TrackingDesired {
                pose,
                velocity,
                acceleration: Vector6::zeros(),
                posture,
                posture_velocity: [0.0; 6],
                posture_acceleration: [0.0; 6],
                end_of_trajectory: false,
                nu_limit: f64::INFINITY,
                null_space_weight: None,
            },
        });
    }
    out
}

/// The arguments of the step's own `reduced_dynamics` call at one state.
struct DynamicsInput {
    q: [f64; 9],
    v: [f64; 7],
    phi: SteeringConfiguration,
    wheel_angles: [f64; 4],
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let cycles = if args.smoke {
        300
    } else if args.quick {
        20_000
    } else {
        100_000
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots/lru2.toml");
    let model = match WmmModel::from_file(&path) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("wbt_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let config = WholeBodyTrackingConfig::default();
    let wbt = match WholeBodyTracking::new(model.clone(), &config) {
        Ok(w) => w,
        Err(e) => {
            eprintln!("wbt_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let input = samples(&model, N_SAMPLES);
    let mut ws = WholeBodyTrackingWorkspace::new(&wbt);

    // Warm-up, then the timed steps, each outcome kept.
    time(&input, cycles / 10 + 10, |s| {
        wbt.step(&mut ws, &s.state(), &s.desired);
    });
    let mut outcomes: Vec<TrackingOutcome> = Vec::with_capacity(cycles);
    let step_ns = time(&input, cycles, |s| {
        outcomes.push(black_box(wbt.step(
            &mut ws,
            black_box(&s.state()),
            black_box(&s.desired),
        )));
    });

    // The baseline at the same states: the step's reduced_dynamics call
    // with the φ_ref, rates and v the step computed there.
    let mut dynamics_input: Vec<DynamicsInput> = Vec::with_capacity(input.len());
    for s in &input {
        if wbt.step(&mut ws, &s.state(), &s.desired).fault().is_some() {
            continue;
        }
        let r = ws.reference;
        dynamics_input.push(DynamicsInput {
            q: s.q,
            v: std::array::from_fn(|k| ws.velocity[k]),
            phi: SteeringConfiguration {
                beta: r.beta,
                kappa: r.kappa,
                beta_dot: ws.rates.beta_dot,
                kappa_dot: ws.rates.kappa_dot,
            },
            wheel_angles: steering_from_icr(&model.platform, r.beta, r.kappa),
        });
    }
    if dynamics_input.is_empty() {
        eprintln!("wbt_bench: no step ran the controller (bad benchmark samples)");
        return std::process::ExitCode::FAILURE;
    }
    let mut data = WmmData::new(&model);
    time(&dynamics_input, cycles / 10 + 10, |d| {
        reduced_dynamics(&model, &mut data, &d.q, &d.v, &d.phi, &d.wheel_angles);
    });
    let dynamics_ns = time(&dynamics_input, cycles, |d| {
        reduced_dynamics(
            &model,
            &mut data,
            black_box(&d.q),
            black_box(&d.v),
            black_box(&d.phi),
            &d.wheel_angles,
        );
        black_box(&data);
    });

    etna_alloc_counter::assert_counter_installed();
    let ((), allocations) = etna_alloc_counter::allocations_during(|| {
        for k in 0..1000 {
            let s = &input[k % input.len()];
            black_box(wbt.step(&mut ws, &s.state(), &s.desired));
        }
    });

    // Outcome counts of the timed steps, by name.
    let mut counts: BTreeMap<String, usize> = BTreeMap::new();
    for o in &outcomes {
        *counts.entry(format!("{o:?}")).or_default() += 1;
    }
    let fallbacks = outcomes.iter().filter(|o| o.fault().is_some()).count();
    let tracking = outcomes
        .iter()
        .filter(|o| **o == TrackingOutcome::Tracking)
        .count();
    let held = outcomes
        .iter()
        .filter(|o| **o == TrackingOutcome::SteeringHeld)
        .count();
    let steps = outcomes.len();
    let fallback_fraction = fallbacks as f64 / steps as f64;

    let (st, dy) = (stats(step_ns), stats(dynamics_ns));
    let ratio = st.p99_us / dy.p99_us;
    let met = st.p99_us <= BUDGET_P99_US && allocations == 0;
    let outcome_list = counts
        .iter()
        .map(|(k, n)| format!("{k} {n}"))
        .collect::<Vec<_>>()
        .join(", ");
    let markdown = format!(
        "| step | median µs | p99 µs | max µs | p99 / baseline p99 |\n|---|---|---|---|---|\n\
         | whole-body tracking step (kinematics, kinematic stability + rates, reduced dynamics, damping, law) | {:.2} | {:.2} | {:.2} | {ratio:.1} |\n\
         | baseline: reduced WMM dynamics M, C, g at φ_ref | {:.2} | {:.2} | {:.2} | 1.0 |\n\n\
         {steps} timed steps over {N_SAMPLES} states around the manipulation pose (Exp. 3.4, default gains of Table 3.1, \
         end-of-trajectory off). Outcomes: {outcome_list}; Hold / ZeroTorque: {fallbacks} ({:.2} %). \
         Heap allocations in 1000 whole-body tracking steps: {allocations}. Budget: step p99 ≤ {BUDGET_P99_US} µs: {}.\n",
        st.median_us,
        st.p99_us,
        st.max_us,
        dy.median_us,
        dy.p99_us,
        dy.max_us,
        100.0 * fallback_fraction,
        if met { "met" } else { "NOT met" }
    );
    if args.json {
        print_result(&json!({
            "bench": "wbt",
            "title": "Whole-body tracking step with implicit steering (§3.3) on the LRU2",
            "markdown": markdown,
            "step_median_us": st.median_us,
            "step_p99_us": st.p99_us,
            "step_max_us": st.max_us,
            "dynamics_median_us": dy.median_us,
            "dynamics_p99_us": dy.p99_us,
            "dynamics_max_us": dy.max_us,
            "ratio_p99": ratio,
            "steps": steps,
            "outcomes": counts,
            "tracking": tracking,
            "steering_held": held,
            "fallbacks": fallbacks,
            "allocations": allocations,
            "budgets": [
                {"what": "whole-body tracking step p99 (µs)", "value": st.p99_us, "budget": format!("≤ {BUDGET_P99_US}"), "met": st.p99_us <= BUDGET_P99_US},
                {"what": "whole-body tracking heap allocations per 1000 steps", "value": allocations, "budget": "0", "met": allocations == 0},
            ],
        }));
    } else {
        print!("{markdown}");
    }
    if fallback_fraction <= MAX_FALLBACK_FRACTION {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!(
            "wbt_bench: {fallbacks} of {steps} steps fell back to Hold / ZeroTorque (bad benchmark samples)"
        );
        std::process::ExitCode::FAILURE
    }
}
