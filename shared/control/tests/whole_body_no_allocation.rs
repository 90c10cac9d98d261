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
