//! Heap use of one wheel-force allocation (dhat; one test function, since
//! dhat allows a single profiler per process).
//!
//! Our side (cost condensation, fallback) never allocates. clarabel 0.11
//! allocates exactly one block per `solve` (≈ 400 B): its internal timer
//! tree (`Timers`, a HashMap of sub-timers) is reset and rebuilt on every
//! solve and cannot be switched off from the API. The block is freed on
//! the next solve, so there is no growth; the test pins both facts, so a
//! clarabel update that changes them shows up here.

use etna_control::allocation::fallback::clipped_minimiser;
use etna_control::allocation::{
    AllocationConfig, AllocationModel, BodyForm, WheelForceAllocator, WrenchDemand,
};
use etna_model::platform::PlatformModel;

#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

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

    let _profiler = dhat::Profiler::builder().testing().build();
    // Our side: cost condensation (Eq. 3.4–3.14) never touches the heap.
    let before = dhat::HeapStats::get().total_blocks;
    let f = alloc_model.force_limit();
    for k in 0..200 {
        let d = &demands[k % 3];
        let (_, cost) = alloc_model.cost(d, &steering, &speeds);
        std::hint::black_box(clipped_minimiser(&cost, &[-f; 4], &[f; 4]));
    }
    assert_eq!(
        dhat::HeapStats::get().total_blocks,
        before,
        "cost condensation or fallback allocated"
    );

    // The whole solve including clarabel.
    let before = dhat::HeapStats::get();
    let solves = 300u64;
    for k in 0..solves as usize {
        let d = &demands[k % 3];
        std::hint::black_box(simplified.solve(d, &steering, &speeds));
        std::hint::black_box(full.solve(d, &steering, &speeds));
    }
    let after = dhat::HeapStats::get();
    let blocks = after.total_blocks - before.total_blocks;
    let per_solve = blocks as f64 / (2 * solves) as f64;
    eprintln!(
        "clarabel solve: {per_solve:.2} heap blocks per solve, {} bytes in total over {} solves, live after: {} blocks",
        after.total_bytes - before.total_bytes,
        2 * solves,
        after.curr_blocks
    );
    assert!(
        per_solve <= 1.0,
        "more than clarabel's one timer block per solve: {per_solve}"
    );
    // No growth: at most the block of each solver's last solve is live.
    assert!(
        after.curr_blocks <= before.curr_blocks + 2,
        "solve leaks heap blocks"
    );
}
