//! The EKF's must-shows of issue #11 on the kinematic simulator, in the
//! in-process lockstep runner (the default graph's nodes, control on the
//! tracking system's pose): position error ≤ 1 % of the distance travelled
//! with VO + IMU + WO; a 5 s VO dropout (timed out and counted, error
//! bounded); a 1 m VO outlier (rejected, counted, the pose does not jump);
//! NaN injected into every input never yields a non-finite pose.

use etna_contracts::{GroundTruth, Pose, Sample};
use etna_ekf::EkfNode;
use etna_estimation::ekf::Input;
use etna_hal_sim::config::SimConfig;
use etna_runtime::{
    Bus, InProcessGraph, Node, Outbox, SampleVisitor, Side, StepContext, Topic, TopicSet,
};
use etna_scenario::Scenario;
use std::any::Any;
use std::path::Path;

/// Figure-of-eight at 0.3 m/s for 60 s (≈ 17 m), the default run's setup;
/// ground truth at 100 Hz so that every published pose has a truth sample
/// of its own tick.
const SCENARIO: &str = r#"
[scenario]
name = "ekf_must_show"
duration_s = 60.0
settle_s = 20.0
[trajectory]
kind = "figure_eight"
speed = 0.3
start = "crossing"
[controller]
kind = "nlc"
pose_source = "ground_truth"
[simulator]
kind = "kinematic"
seed = 7
[simulator.ground_truth]
rate_hz = 100
# The kinematic simulator does not slip: its wheel odometry is exact up to
# the encoders, so it is trusted more than the default (tuned for slip).
[estimator.wheel_odometry]
velocity_std_per_speed = 0.05
"#;

/// Collects the published poses and the ground truth by tick.
#[derive(Default)]
struct Collect {
    truth: Vec<(u64, [f64; 3])>,
    poses: Vec<(u64, Pose)>,
}

impl SampleVisitor for Collect {
    fn visit<T: Sample>(&mut self, topic: Topic, sample: &T) {
        let any = sample as &dyn Any;
        if topic == Topic::ground_truth {
            let g = any.downcast_ref::<GroundTruth>().expect("ground truth");
            // The corrupted samples are not the truth.
            if g.position.iter().all(|v| v.is_finite()) {
                self.truth.push((g.header.tick, g.position));
            }
        } else if topic == Topic::pose {
            let p = any.downcast_ref::<Pose>().expect("pose");
            self.poses.push((p.header.tick, *p));
        }
    }
}

/// The HAL with NaN written into its outputs at chosen ticks (in-process
/// there is no IPC validation in between: the estimator must refuse them).
struct Corrupting<H: Node> {
    hal: H,
    every: Option<u64>,
}

impl<H: Node> Node for Corrupting<H> {
    fn name(&self) -> &'static str {
        self.hal.name()
    }
    fn source(&self) -> etna_contracts::SourceId {
        self.hal.source()
    }
    fn side(&self) -> Side {
        self.hal.side()
    }
    fn inputs(&self) -> TopicSet {
        self.hal.inputs()
    }
    fn outputs(&self) -> TopicSet {
        self.hal.outputs()
    }
    fn period_ticks(&self) -> u64 {
        self.hal.period_ticks()
    }
    fn finished(&self) -> bool {
        self.hal.finished()
    }
    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        self.hal.step(ctx, bus, out);
        let Some(every) = self.every else { return };
        // Different inputs on different ticks, each about once per `every` ticks.
        let phase = ctx.tick % every;
        if phase == 0 {
            if let Some(i) = out.imu.as_mut() {
                i.angular_velocity[2] = f64::NAN;
            }
        }
        if phase < 80 {
            if let Some(v) = out.vo.as_mut() {
                v.delta_position[1] = f64::NAN;
            }
        }
        if phase == 3 {
            if let Some(s) = out.platform_state.as_mut() {
                s.wheel_speed[0] = f64::NAN;
            }
        }
        if phase == 5 {
            if let Some(g) = out.ground_truth.as_mut() {
                g.position[0] = f64::INFINITY;
            }
        }
    }
}

struct Run {
    truth: Vec<(u64, [f64; 3])>,
    poses: Vec<(u64, Pose)>,
    ekf: EkfNode,
}

fn run(extra: &str, corrupt_every: Option<u64>) -> Run {
    let text = format!("{SCENARIO}{extra}");
    let s = Scenario::parse(Path::new("ekf_must_show.toml"), &text).unwrap();
    let config = SimConfig::from_scenario(&s).unwrap();
    let hal = etna_hal_sim::hal_node(&s.platform, &config, s.ticks()).unwrap();
    let mut hal = Corrupting {
        hal,
        every: corrupt_every,
    };
    let mut steering = etna_steering_position_loop::SteeringNode::from_scenario(&s).unwrap();
    let mut wheels = etna_wheel_torque_interface::WheelNode::from_scenario(&s).unwrap();
    let mut arm = etna_arm_torque_loop::ArmNode::from_scenario(&s).unwrap();
    let mut planner = etna_planner::PlannerNode::from_scenario(&s).unwrap();
    let mut lbmpc = etna_lbmpc::LbmpcNode::from_scenario(&s).unwrap();
    let mut ekf = EkfNode::from_scenario(&s).unwrap();
    let mut sink = Collect::default();
    {
        let nodes: Vec<&mut dyn Node> = vec![
            &mut steering,
            &mut wheels,
            &mut arm,
            &mut planner,
            &mut lbmpc,
            &mut ekf,
        ];
        InProcessGraph::new(&mut hal, nodes)
            .run(s.ticks(), &mut sink, |_| Ok(()))
            .unwrap();
    }
    Run {
        truth: sink.truth,
        poses: sink.poses,
        ekf,
    }
}

/// (time s, distance travelled m, position error m) at every published pose.
fn errors(r: &Run) -> Vec<(f64, f64, f64)> {
    let mut distance = Vec::with_capacity(r.truth.len());
    let mut d = 0.0;
    for w in r.truth.windows(2) {
        d += (w[1].1[0] - w[0].1[0]).hypot(w[1].1[1] - w[0].1[1]);
        distance.push((w[1].0, d, w[1].1));
    }
    r.poses
        .iter()
        .filter_map(|(tick, p)| {
            let i = distance.binary_search_by_key(tick, |e| e.0).ok()?;
            let (_, d, truth) = distance[i];
            let e = (p.pose[0] - truth[0]).hypot(p.pose[1] - truth[1]);
            Some((*tick as f64 * 1e-3, d, e))
        })
        .collect()
}

fn assert_within_one_percent(r: &Run, label: &str) -> f64 {
    let e = errors(r);
    assert!(e.len() > 5000, "{label}: only {} poses compared", e.len());
    let &(_, distance, final_error) = e.last().unwrap();
    assert!(distance > 15.0, "{label}: drove only {distance} m");
    let worst = e
        .iter()
        .filter(|(_, d, _)| *d > 2.0)
        .map(|(_, d, err)| err / d)
        .fold(0.0, f64::max);
    eprintln!(
        "{label}: {distance:.2} m, final error {:.4} m ({:.3} %), worst error/distance after 2 m {:.3} %",
        final_error,
        100.0 * final_error / distance,
        100.0 * worst
    );
    assert!(
        worst <= 0.01,
        "{label}: position error reached {:.2} % of the distance",
        100.0 * worst
    );
    final_error / distance
}

#[test]
fn vo_imu_and_wo_keep_the_position_error_within_one_percent_of_the_distance() {
    let r = run("", None);
    assert_within_one_percent(&r, "VO + IMU + WO");
    let f = r.ekf.filter();
    eprintln!("nominal VO: {:?}", f.stats(Input::Vo));
    assert!(
        f.stats(Input::Vo).accepted > 700,
        "{:?}",
        f.stats(Input::Vo)
    );
    assert!(f.stats(Input::WheelOdometry).accepted > 5900);
    assert_eq!(f.stats(Input::Imu).timeouts, 0);
    assert!(r.poses.iter().all(|(_, p)| p.first_non_finite().is_none()));
}

#[test]
fn survives_a_5_s_vo_dropout_and_rejects_a_1_m_outlier_jump() {
    let r = run(
        "[simulator.vo]\ndropouts = [[20.0, 25.0]]\noutliers = [{ t = 40.0, jump_m = 1.0 }]\n",
        None,
    );
    assert_within_one_percent(&r, "5 s VO dropout + 1 m outlier");
    let vo = *r.ekf.filter().stats(Input::Vo);
    eprintln!(
        "VO: {} fused, {} rejected, {} timeouts",
        vo.accepted, vo.rejected, vo.timeouts
    );
    assert!(vo.timeouts >= 1, "the dropout was not timed out: {vo:?}");
    assert!(vo.rejected >= 1, "the outlier was not rejected: {vo:?}");
    let counters = r.ekf.counter_values();
    assert_eq!(counters.vo_timeouts, vo.timeouts);
    assert_eq!(counters.vo_rejected, vo.rejected);
    // The pose does not jump: between two publications (10 ms at 0.3 m/s
    // = 3 mm) it moves less than 1 cm, also around the outlier at 40 s.
    for w in r.poses.windows(2) {
        let (a, b) = (&w[0].1.pose, &w[1].1.pose);
        let step = (b[0] - a[0]).hypot(b[1] - a[1]);
        assert!(step < 0.01, "pose jumped {step} m at tick {}", w[1].0);
    }
}

#[test]
fn nan_in_every_input_never_gives_a_non_finite_pose() {
    let r = run("", Some(997));
    assert!(r.poses.len() > 5900, "{} poses", r.poses.len());
    for (tick, p) in &r.poses {
        assert!(
            p.first_non_finite().is_none(),
            "non-finite pose at {tick}: {p:?}"
        );
    }
    let c = r.ekf.counter_values();
    eprintln!("NaN run: {c:?}");
    assert!(
        c.refused_inputs >= 60,
        "refused only {} inputs",
        c.refused_inputs
    );
    assert_eq!(c.withheld_poses, 0);
    assert_within_one_percent(&r, "NaN-corrupted inputs");
}
