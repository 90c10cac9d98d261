//! One whole-body impedance step (reduced dynamics, projections, damping,
//! QP by Goldfarb–Idnani; with and without feed-forward, with an active
//! limit, and the zero-torque / hold paths) never touches the heap.

mod whole_body_common;

use etna_control::whole_body::{TorqueLimitOverride, WholeBodyImpedanceConfig, WholeBodyOutcome};
use whole_body_common::{cases, controller, lru2, step};

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn whole_body_step_does_not_allocate() {
    let d = WholeBodyImpedanceConfig::default();
    let configs = [
        d.clone(),
        WholeBodyImpedanceConfig {
            feed_forward: true,
            ..d.clone()
        },
        WholeBodyImpedanceConfig {
            null_space_weight: [0.1; 7],
            torque_limit_override: vec![TorqueLimitOverride {
                joint: 2,
                limit: 5.0,
            }],
            ..d.clone()
        },
    ];
    let mut controllers: Vec<_> = configs.iter().map(controller).collect();
    let mut input = cases(&lru2(), 40, 41, 0.5, 0.1);
    input[7].q[4] = f64::NAN;
    input[9].desired.translation.y = f64::NAN;

    etna_alloc_counter::assert_counter_installed();
    let (mut sum, mut controlled, mut limited) = (0.0, 0, 0);
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        for _ in 0..5 {
            for case in &input {
                for (wbc, ws) in &mut controllers {
                    let s = step(wbc, ws, case);
                    controlled += usize::from(s.outcome == WholeBodyOutcome::Controlled);
                    limited += usize::from(s.limit_active);
                    sum += ws.arm_torques()[1] + ws.platform_force();
                }
            }
        }
    });
    assert!(sum.is_finite());
    assert!(controlled > 0 && limited > 0);
    assert_eq!(blocks, 0, "a whole-body step allocated");
}

/// One whole-body tracking step (§3.3): kinematics, the kinematic
/// stability solve and its rates, reduced dynamics, the extended double
/// diagonalisation and (3.74), in every phase and the fault paths.
#[test]
fn whole_body_tracking_step_does_not_allocate() {
    use etna_control::whole_body_tracking::{
        EndOfTrajectory, TrackingDesired, TrackingState, WholeBodyTracking,
        WholeBodyTrackingConfig, WholeBodyTrackingWorkspace,
    };
    use nalgebra::Vector6;
    let model = lru2();
    let input = cases(&model, 20, 43, 0.4, 0.05);
    let variants = [
        EndOfTrajectory::KinematicCondition,
        EndOfTrajectory::ZeroReference,
    ];
    let mut controllers: Vec<_> = variants
        .iter()
        .map(|v| {
            let config = WholeBodyTrackingConfig {
                end_of_trajectory: *v,
                ..WholeBodyTrackingConfig::default()
            };
            let wbt = WholeBodyTracking::new(model.clone(), &config).unwrap();
            let ws = WholeBodyTrackingWorkspace::new(&wbt);
            (wbt, ws)
        })
        .collect();
    etna_alloc_counter::assert_counter_installed();
    let mut outcomes = [0usize; 2];
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        for (i, case) in input.iter().enumerate() {
            let mut q = case.q;
            if i == 7 {
                q[5] = f64::NAN;
            }
            let eta = [0.0; 6];
            let joint_velocity: [f64; 6] = std::array::from_fn(|k| case.v[1 + k]);
            let desired = TrackingDesired {
                pose: case.desired,
                velocity: Vector6::new(0.05, 0.01, 0.0, 0.02, 0.0, 0.0),
                acceleration: Vector6::zeros(),
                posture: std::array::from_fn(|k| case.q[3 + k] + 0.1),
                posture_velocity: eta,
                posture_acceleration: eta,
                end_of_trajectory: i % 5 == 4,
                nu_limit: if i % 3 == 0 { 0.02 } else { f64::INFINITY },
                null_space_weight: (i % 2 == 0).then_some([0.3, 0.6, 1.0]),
            };
            let state = TrackingState {
                q: &q,
                body_velocity: &[case.v[0], 0.0, 0.0],
                joint_velocity: &joint_velocity,
            };
            for (wbt, ws) in &mut controllers {
                let outcome = wbt.step(ws, &state, &desired);
                outcomes[usize::from(outcome.fault().is_none())] += 1;
            }
        }
    });
    assert_eq!(blocks, 0, "a whole-body tracking step allocated");
    assert!(outcomes[1] > 30 && outcomes[0] >= 2, "{outcomes:?}");
}
