//! The counter sees this thread's allocations and nobody else's.

use etna_alloc_counter::{allocations_during, assert_counter_installed, CountingAllocator};
use std::hint::black_box;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn counts_own_allocations_nested_and_not_other_threads() {
    assert_counter_installed();
    let (len, n) = allocations_during(|| {
        let mut v: Vec<u64> = black_box(Vec::with_capacity(1));
        v.push(1);
        v.push(2); // grows: one realloc
        let (_, inner) = allocations_during(|| black_box(Box::new(3u8)));
        assert_eq!(inner, 1);
        v.len()
    });
    assert_eq!((len, n), (2, 3));

    let (_, n) = allocations_during(|| {
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        let other = std::thread::spawn(move || {
            rx.recv().unwrap();
            let v: Vec<Vec<u8>> = (0..100).map(|i| vec![0; i + 1]).collect();
            done_tx.send(black_box(v).len()).unwrap();
        });
        let before = allocations_during(|| ()).1;
        tx.send(()).unwrap();
        assert_eq!(done_rx.recv().unwrap(), 100);
        other.join().unwrap();
        before
    });
    // The spawn and the channels allocate on this thread; the other thread's
    // 101 allocations must not be among them.
    assert!(n < 50, "{n} allocations counted");
    assert_eq!(allocations_during(|| black_box(1 + 1)).1, 0);
}
