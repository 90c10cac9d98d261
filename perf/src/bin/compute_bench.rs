//! Compute time of the per-cycle cores that exist, each beside its budget
//! from the architecture brief: platform velocity kinematics (2.6)-(2.7),
//! wheel odometry least squares (2.9), the steering position loop, the wheel
//! velocity interface (Remark 1), the Kanayama NLC (4.44), the odometry pose
//! estimator and the arm joint PD + gravity (RNEA g(q)) of the arm loop.
//!
//! ```text
//! compute_bench [--json] [--smoke]
//! ```
//! Each call is timed on its own, over 256 varied inputs (through
//! `black_box`), so that the p99 beside a per-call budget is a per-call
//! p99 (a batch's mean would hide the tail). Every time includes one
//! reading of the clock, whose own cost (an empty call timed the same way
//! in the same run) the report gives beside the table.

use clap::Parser;
use etna_control::allocation::{AllocationConfig, WheelForceAllocator, WrenchDemand};
use etna_control::platform_impedance::{PlatformImpedance, PlatformImpedanceConfig};
use etna_control::platform_tracking::{
    PassivityTrackingConfig, PlatformPassivityController, ReferenceMotion, TrackingFeedback,
};
use etna_control::{
    JointPd, JointPdConfig, KanayamaNlc, NlcConfig, Reference, SteeringCommand, SteeringLoopConfig,
    SteeringPositionLoop, WheelVelocityInterface, JACO2_JOINTS,
};
use etna_estimation::odometry_pose::{OdometryPoseConfig, OdometryPoseEstimator};
use etna_model::arm::{self, ArmData, ArmModel};
use etna_model::platform::velocity_kinematics::{wheel_steering, wheel_velocities};
use etna_model::platform::WheelOdometry;
use etna_model::{PlatformModel, N_WHEELS};
use etna_perf::bench_line::emit;
use etna_perf::call_times::percentile;
use serde_json::json;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(about = "Compute time of the controller, estimator and kinematics steps")]
struct Args {
    /// Print the result as one JSON line (for perf_report).
    #[arg(long)]
    json: bool,
    /// A few samples: checks that numbers come out.
    #[arg(long)]
    smoke: bool,
}

/// Deterministic inputs in [lo, hi) (xorshift64*), so that runs compare.
struct Inputs(u64);

impl Inputs {
    fn next(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (x as f64 / (1u64 << 53) as f64)
    }
    fn array<const N: usize>(&mut self, lo: f64, hi: f64) -> [f64; N] {
        std::array::from_fn(|_| self.next(lo, hi))
    }
}

struct Timing {
    median_ns: f64,
    p99_ns: f64,
}

/// Median and p99 of `calls` individually timed calls of `f`, cycling
/// through `inputs`.
fn time_calls<S>(calls: usize, inputs: &[S], mut f: impl FnMut(&S) -> f64) -> Timing {
    let mut per_call = Vec::with_capacity(calls);
    let mut sink = 0.0;
    for k in 0..calls {
        let input = black_box(&inputs[k % inputs.len()]);
        let t0 = Instant::now();
        sink += f(input);
        per_call.push(t0.elapsed().as_nanos() as f64);
    }
    black_box(sink);
    per_call.sort_by(f64::total_cmp);
    Timing {
        median_ns: percentile(&per_call, 0.5),
        p99_ns: percentile(&per_call, 0.99),
    }
}

struct PlatformInput {
    body: [f64; 3],
    steering: [f64; N_WHEELS],
    wheel_speed: [f64; N_WHEELS],
    pose: [f64; 3],
    reference: Reference,
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let calls = if args.smoke { 300 } else { 200_000 };
    let model = PlatformModel::lru();
    let mut rng = Inputs(0x9e37_79b9_7f4a_7c15);
    let inputs: Vec<PlatformInput> = (0..256)
        .map(|_| PlatformInput {
            body: [
                rng.next(-0.4, 0.4),
                rng.next(-0.2, 0.2),
                rng.next(-0.5, 0.5),
            ],
            steering: rng.array(-1.5, 1.5),
            wheel_speed: rng.array(-3.0, 3.0),
            pose: [
                rng.next(-1.0, 1.0),
                rng.next(-1.0, 1.0),
                rng.next(-3.0, 3.0),
            ],
            reference: Reference {
                t: 0.0,
                x: rng.next(-1.0, 1.0),
                y: rng.next(-1.0, 1.0),
                theta: rng.next(-3.0, 3.0),
                v: rng.next(0.0, 0.3),
                omega: rng.next(-0.3, 0.3),
            },
        })
        .collect();

    let odometry = match WheelOdometry::new(&model) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("compute_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let mut steering_loop = SteeringPositionLoop::new(&model, &SteeringLoopConfig::default())
        .expect("default steering config is valid");
    let mut wheel_interface = WheelVelocityInterface::new(&model);
    let nlc = KanayamaNlc::new(&NlcConfig::default()).expect("default NLC config is valid");
    let mut pose = OdometryPoseEstimator::new(&model, &OdometryPoseConfig::default(), [0.0; 3])
        .expect("LRU geometry is not degenerate");
    let mut passivity =
        PlatformPassivityController::new(&model, &PassivityTrackingConfig::default())
            .expect("Exp. 3.6 gains are valid");
    let impedance = PlatformImpedance::new(&PlatformImpedanceConfig::default())
        .expect("default impedance gains are valid");
    let mut allocator = WheelForceAllocator::new(&model, &AllocationConfig::default())
        .expect("default allocation config is valid");
    let motions: Vec<ReferenceMotion> = inputs
        .iter()
        .map(|i| ReferenceMotion::from_unicycle(&i.reference, 0.01, 0.0))
        .collect();
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots/j2n6s300.urdf");
    let arm_model = match ArmModel::from_urdf_file(&urdf, Some("ee")) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("compute_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let mut arm_data = ArmData::new(&arm_model);
    let pd = JointPd::new(&JointPdConfig::default(), &[0.0, 2.9, 1.3, 4.2, 1.4, 0.0])
        .expect("default PD config is valid");
    let arm_states: Vec<([f64; JACO2_JOINTS], [f64; JACO2_JOINTS])> = (0..256)
        .map(|_| (rng.array(-3.0, 3.0), rng.array(-1.0, 1.0)))
        .collect();

    let rtc = "share of HAL→commands p99 ≤ 300 µs";
    let rows: Vec<(&str, &str, &str, Timing)> = vec![
        (
            "velocity_kinematics",
            "platform velocity kinematics: wheel velocities + steering angles, Eq. (2.6)-(2.7)",
            rtc,
            time_calls(calls, &inputs, |i| {
                wheel_velocities(&model, &i.body)[0].vx + wheel_steering(&model, &i.body)[3].angle
            }),
        ),
        (
            "odometry_ls",
            "wheel odometry least squares, Eq. (2.9)",
            rtc,
            time_calls(calls, &inputs, |i| {
                odometry.estimate(&i.steering, &i.wheel_speed).velocity[2]
            }),
        ),
        (
            "steering_loop",
            "steering position loop step (RTC)",
            rtc,
            time_calls(calls, &inputs, |i| {
                steering_loop
                    .step(&SteeringCommand::BodyVelocity(i.body), &i.steering)
                    .setpoint[1]
            }),
        ),
        (
            "steering_and_wheel_interface",
            "steering loop + wheel velocity interface, Remark 1 (RTC)",
            rtc,
            time_calls(calls, &inputs, |i| {
                let s = steering_loop.step(&SteeringCommand::BodyVelocity(i.body), &i.steering);
                wheel_interface.step(&i.body, &s).wheel_speed[2]
            }),
        ),
        (
            "arm_pd_gravity",
            "arm loop: g(q) by RNEA + joint PD (RTC)",
            rtc,
            time_calls(calls, &arm_states, |(q, qd)| {
                let g = arm::gravity(&arm_model, &mut arm_data, q);
                let g6: [f64; JACO2_JOINTS] = std::array::from_fn(|k| g[k]);
                pd.step(q, qd, Some(&g6)).torque[1]
            }),
        ),
        (
            "nlc",
            "Kanayama NLC step, Eq. (4.34)/(4.44)",
            "LB-MPC cycle incl. DNN p99 ≤ 1 ms",
            time_calls(calls, &inputs, |i| {
                nlc.step(&i.pose, &i.reference).u[0]
            }),
        ),
        (
            "platform_passivity",
            "platform passivity-based tracking step, Eq. (3.35) with (3.83)-(3.85) (RTC, WBC)",
            rtc,
            time_calls(calls, &inputs, |i| {
                let k = (i.reference.x.to_bits() % 256) as usize;
                passivity
                    .step(
                        &TrackingFeedback {
                            pose: i.pose,
                            body_velocity: i.body,
                        },
                        &motions[k],
                    )
                    .tau
            }),
        ),
        (
            "platform_passivity_reduced_allocation",
            "passivity step + reduced wheel-force allocation QP (3.12)-(3.14): the platform WBC cycle",
            "one whole-body control step (incl. QP) p99 ≤ 150 µs",
            time_calls(calls, &inputs, |i| {
                let k = (i.reference.x.to_bits() % 256) as usize;
                let o = passivity.step(
                    &TrackingFeedback {
                        pose: i.pose,
                        body_velocity: i.body,
                    },
                    &motions[k],
                );
                let r = o.reference;
                allocator
                    .solve(
                        &WrenchDemand::Reduced {
                            tau: o.tau,
                            beta: r.beta,
                            kappa: r.kappa,
                        },
                        &i.steering,
                        &i.wheel_speed,
                    )
                    .torque[0]
            }),
        ),
        (
            "platform_impedance",
            "platform impedance step, Eq. (3.15) without feed-forward (RTC, WBC)",
            rtc,
            time_calls(calls, &inputs, |i| {
                impedance.wrench(&i.pose, &i.body, &i.reference)[0]
            }),
        ),
        (
            "odometry_pose",
            "pose estimator step (odometry + gyro, v1 of the EKF service)",
            "– (100 Hz service)",
            time_calls(calls, &inputs, |i| {
                pose.step(1e-3, &i.steering, &i.wheel_speed, Some(i.body[2]))
                    .pose[0]
            }),
        ),
    ];

    // The clock's own cost, timed as the steps are: what every row includes.
    let clock = time_calls(calls, &inputs, |i| i.body[0]);
    let mut md = format!(
        "Per-call time of {calls} individually timed calls over 256 varied inputs, single thread, SCHED_OTHER; \
         each includes one reading of the clock (an empty call timed the same way: median {:.0} ns, p99 {:.0} ns). \
         The RTC steps have no budget of their own: \
         they are part of the HAL→commands path (p99 ≤ 300 µs for everything from the HAL's publish to the commands' arrival).\n\n\
         | step | median ns | p99 ns | budget |\n|---|---|---|---|\n",
        clock.median_ns, clock.p99_ns
    );
    let mut json_rows = Vec::new();
    for (key, label, budget, t) in &rows {
        md.push_str(&format!(
            "| {label} | {:.0} | {:.0} | {budget} |\n",
            t.median_ns, t.p99_ns
        ));
        json_rows.push(json!({"step": key, "label": label, "median_ns": t.median_ns, "p99_ns": t.p99_ns, "budget": budget}));
    }
    md.push_str(
        "\nThe allocation QP alone, per form, is in `allocation_bench`; the whole-body step with the arm in `wbc_bench` \
         and `wbt_bench`, the LB-MPC cycle and the DNN inference in `dnn_bench` and `mpc_bench`, the EKF with its VO \
         updates in `ekf_bench`, each against its own budget.\n",
    );
    let ok = rows
        .iter()
        .all(|r| r.3.median_ns.is_finite() && r.3.median_ns > 0.0);
    let v = json!({
        "bench": "compute",
        "title": "Compute: kinematics, controller and estimator steps",
        "smoke": args.smoke,
        "calls": calls,
        "clock_median_ns": clock.median_ns,
        "clock_p99_ns": clock.p99_ns,
        "rows": json_rows,
        "markdown": md,
    });
    emit(&v, args.json);
    if ok {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!("compute_bench: a step produced no timing");
        std::process::ExitCode::FAILURE
    }
}
