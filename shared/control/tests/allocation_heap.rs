//! Heap use of one wheel-force allocation (counted per thread by
//! `etna_alloc_counter`): none, neither in the cost
//! condensation and the fallback nor in the active-set box QP, whatever
//! the number of working-set changes.

use etna_control::allocation::fallback::clipped_minimiser;
use etna_control::allocation::{
    AllocationConfig, AllocationModel, BodyForm, WheelForceAllocator, WrenchDemand,
};
use etna_model::platform::PlatformModel;

#[global_allocator]
static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;

#[test]
fn allocation_heap_use_per_solve() {
    let model = PlatformModel::lru();
    let mut full = WheelForceAllocator::new(
        &model,
        &AllocationConfig {
            body_form: BodyForm::Full,
            ..AllocationConfig::default()
        },
    )
    .unwrap();
    let mut simplified = WheelForceAllocator::new(&model, &AllocationConfig::default()).unwrap();
    let alloc_model = AllocationModel::new(&model, &AllocationConfig::default()).unwrap();
    let demands = [
        WrenchDemand::Body([80.0, -20.0, 10.0]),
        WrenchDemand::Body([900.0, 400.0, -150.0]),
        WrenchDemand::Reduced {
            tau: 60.0,
            beta: 0.2,
            kappa: 0.4,
        },
    ];
    let steering = [0.1, 0.15, -0.05, 0.02];
    let speeds = [1.0, 1.2, 0.9, 3.0];
    // Warm-up outside the count.
    for d in &demands {
        simplified.solve(d, &steering, &speeds);
        full.solve(d, &steering, &speeds);
    }

    etna_alloc_counter::assert_counter_installed();
    // Our side: cost condensation (Eq. 3.4–3.14) never touches the heap.
    let f = alloc_model.force_limit();
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        for k in 0..200 {
            let d = &demands[k % 3];
            let (_, cost) = alloc_model.cost(d, &steering, &speeds);
            std::hint::black_box(clipped_minimiser(&cost, &[-f; 4], &[f; 4]));
        }
    });
    assert_eq!(blocks, 0, "cost condensation or fallback allocated");

    // The whole solve, warm-started (the demands alternate between
    // unsaturated and saturated wheels, so the working set keeps changing).
    let mut changes = 0;
    let ((), blocks) = etna_alloc_counter::allocations_during(|| {
        for k in 0..300 {
            let d = &demands[k % 3];
            changes += std::hint::black_box(simplified.solve(d, &steering, &speeds)).iterations;
            changes += std::hint::black_box(full.solve(d, &steering, &speeds)).iterations;
        }
    });
    assert!(changes > 0, "the working set must change");
    assert_eq!(blocks, 0, "the allocation solve allocated");
}
