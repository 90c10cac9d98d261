//! One MPC cycle (discretisation, DARE, condensing, QP solve) never touches
//! the heap. The counting allocator counts only the allocations of the
//! thread that runs the cycles, so that the test harness's own threads
//! cannot make the count flaky.

use etna_control::mpc::{solve, MpcConfig, MpcModel, MpcStatus, MpcWorkspace, HORIZON};
use etna_control::NlcConfig;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct CountingAllocator;

thread_local! {
    /// Allocations of this thread while `COUNTING` is set.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note_allocation() {
    // `try_with`: the thread-locals may be gone while a thread shuts down.
    let _ = COUNTING.try_with(|c| {
        if c.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is forwarded unchanged to the system allocator; the
// counting touches only const-initialised thread-locals, which do not allocate.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        // SAFETY: forwarded with the caller's layout.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        // SAFETY: forwarded with the caller's pointer and layout.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded with the caller's pointer and layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn mpc_cycle_does_not_allocate() {
    let nlc = NlcConfig::default();
    let config = MpcConfig {
        state_bound: [0.3, 0.12, 0.8],
        terminal_bound: [0.25, 0.1, 0.6],
        ..MpcConfig::default()
    };
    let model = MpcModel::new(&config, &nlc, 0.02).unwrap();
    let mut ws = MpcWorkspace::new(&model);
    let offset = [[0.001, -0.002, 0.003]; HORIZON];
    let mut e = [0.1, -0.05, 0.2];
    let mut statuses = [0usize; 2];
    let mut active = 0;

    // A sanity check of the counter itself.
    COUNTING.with(|c| c.set(true));
    drop(std::hint::black_box(vec![1u8; 16]));
    COUNTING.with(|c| c.set(false));
    assert_eq!(ALLOCATIONS.with(|n| n.replace(0)), 1);

    COUNTING.with(|c| c.set(true));
    for k in 0..300 {
        let reference: [[f64; 2]; HORIZON] =
            std::array::from_fn(|i| [0.3, 0.9 * (0.02 * (k + i) as f64).sin()]);
        let nn = if k % 2 == 0 { Some(&offset) } else { None };
        let sol = solve(&model, &mut ws, &e, &[0.3, 0.999], &reference, nn);
        statuses[(sol.status == MpcStatus::Optimal) as usize] += 1;
        active += sol.active_constraints;
        e = sol.predicted[0];
        if k % 50 == 0 {
            e[1] += 0.05; // kicks that make the bounds bind
        }
    }
    // The infeasible path (ᵇỹ far outside 𝒳) and bad input.
    let reference = [[0.3, 0.2]; HORIZON];
    let sol = solve(
        &model,
        &mut ws,
        &[0.0, 0.5, 0.0],
        &[0.3, 0.2],
        &reference,
        None,
    );
    assert_eq!(sol.status, MpcStatus::Infeasible);
    let sol = solve(
        &model,
        &mut ws,
        &[f64::NAN, 0.0, 0.0],
        &[0.3, 0.2],
        &reference,
        None,
    );
    assert_eq!(sol.status, MpcStatus::InvalidInput);
    COUNTING.with(|c| c.set(false));
    assert_eq!(ALLOCATIONS.with(|n| n.get()), 0, "the MPC cycle allocated");
    assert!(statuses[1] > 250, "{statuses:?}");
    assert!(active > 0, "no constraint was ever active");
    eprintln!("{statuses:?} (infeasible or not, optimal), {active} active constraints in all");
}
