//! Counting the heap allocations of one thread.
//!
//! The no-allocation tests assert that a control cycle (RNEA, an EKF update,
//! a QP solve, …) never touches the heap. A process-wide count, such as
//! dhat's, also sees the test harness's own threads: libtest's main thread
//! books the spawned test into its maps *after* spawning it, and on a loaded
//! 2-core machine that bookkeeping can land inside the measured window (CI
//! saw 4 such blocks). This allocator counts only the allocations made by the
//! thread that asked, between the start and the end of [`allocations_during`].
//!
//! ```ignore
//! #[global_allocator]
//! static ALLOC: etna_alloc_counter::CountingAllocator = etna_alloc_counter::CountingAllocator;
//!
//! let (_, blocks) = etna_alloc_counter::allocations_during(|| model.step(&mut data));
//! assert_eq!(blocks, 0);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Forwards to the system allocator and counts the current thread's
/// allocations (and reallocations) while a count is running.
pub struct CountingAllocator;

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

/// Runs `f` on the current thread and returns its result with the number
/// of heap allocations the thread made meanwhile. Counts nest: an inner
/// count's allocations are also the outer one's.
///
/// Only meaningful when [`CountingAllocator`] is the `#[global_allocator]`;
/// [`assert_counter_installed`] checks that.
pub fn allocations_during<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let was_counting = COUNTING.with(|c| c.replace(true));
    let before = ALLOCATIONS.with(Cell::get);
    let result = f();
    let after = ALLOCATIONS.with(Cell::get);
    COUNTING.with(|c| c.set(was_counting));
    (result, after - before)
}

/// Panics unless [`CountingAllocator`] is the global allocator, so a test
/// that forgot the `#[global_allocator]` line cannot pass by counting nothing.
pub fn assert_counter_installed() {
    let (_, n) = allocations_during(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert_eq!(
        n, 1,
        "etna_alloc_counter::CountingAllocator is not the #[global_allocator] of this test"
    );
}
