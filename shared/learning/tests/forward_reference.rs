//! The fast forward pass against a straightforward f64 implementation of the
//! same network (PyTorch's LSTM equations, loops over the row-major
//! parameters), and its freedom from allocation.

// The reference is written as the textbook loops on purpose.
#![allow(clippy::needless_range_loop)]

use etna_learning::{
    Network, NetworkParameters, Workspace, DENSE, FEATURES, HIDDEN, INPUTS, OUTPUTS, SEQUENCE,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts the allocations of the current thread.
struct CountingAllocator;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|a| a.set(a.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

fn allocations() -> u64 {
    ALLOCATIONS.with(|a| a.get())
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

/// NN(Γ) in f64, written from the PyTorch documentation of `nn.LSTM` and
/// `nn.Linear`, without any of the fast path's rearrangements.
fn reference(p: &NetworkParameters, input: &[f32; INPUTS]) -> [f64; OUTPUTS] {
    let f = |v: &[f32], i: usize| f64::from(v[i]);
    let mut h = [0.0f64; HIDDEN];
    let mut c = [0.0f64; HIDDEN];
    for t in 0..SEQUENCE {
        let mut x = [0.0f64; FEATURES];
        for i in 0..FEATURES {
            x[i] =
                (f64::from(input[t * FEATURES + i]) - f(&p.feature_mean, i)) / f(&p.feature_std, i);
        }
        let mut gates = [0.0f64; 4 * HIDDEN];
        for (j, g) in gates.iter_mut().enumerate() {
            let mut s = f(&p.lstm_bias_ih, j) + f(&p.lstm_bias_hh, j);
            for i in 0..FEATURES {
                s += f(&p.lstm_weight_ih, j * FEATURES + i) * x[i];
            }
            for k in 0..HIDDEN {
                s += f(&p.lstm_weight_hh, j * HIDDEN + k) * h[k];
            }
            *g = s;
        }
        for k in 0..HIDDEN {
            let i_gate = sigmoid(gates[k]);
            let f_gate = sigmoid(gates[HIDDEN + k]);
            let g_gate = gates[2 * HIDDEN + k].tanh();
            let o_gate = sigmoid(gates[3 * HIDDEN + k]);
            c[k] = f_gate * c[k] + i_gate * g_gate;
            h[k] = o_gate * c[k].tanh();
        }
    }
    let mut y = [0.0f64; DENSE];
    for (m, ym) in y.iter_mut().enumerate() {
        let mut s = f(&p.dense1_bias, m);
        for k in 0..HIDDEN {
            s += f(&p.dense1_weight, m * HIDDEN + k) * h[k];
        }
        *ym = s.max(0.0);
    }
    let mut out = [0.0f64; OUTPUTS];
    for (o, z) in out.iter_mut().enumerate() {
        let mut s = f(&p.dense2_bias, o);
        for m in 0..DENSE {
            s += f(&p.dense2_weight, o * DENSE + m) * y[m];
        }
        *z = s * f(&p.target_std, o) + f(&p.target_mean, o);
    }
    out
}

/// A deterministic pseudo-random stream in [−1, 1).
struct Stream(u64);
impl Stream {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
}

/// Parameters as a trained network has them: PyTorch-initialised weights
/// scaled up (saturating some gates), feature statistics of the physical
/// features (errors of cm, velocities of 0.3 m/s, angles of a few degrees)
/// and targets of cm.
fn trained_like(seed: u64) -> NetworkParameters {
    let mut p = NetworkParameters::seeded(seed);
    let mut s = Stream(seed ^ 0x5eed);
    for w in p
        .lstm_weight_ih
        .iter_mut()
        .chain(p.dense1_weight.iter_mut())
    {
        *w *= 3.0;
    }
    for i in 0..FEATURES {
        p.feature_mean[i] = 0.3 * s.next();
        p.feature_std[i] = 0.01 + 0.2 * s.next().abs();
    }
    for o in 0..OUTPUTS {
        p.target_mean[o] = 0.01 * s.next();
        p.target_std[o] = 0.005 + 0.05 * s.next().abs();
    }
    p
}

fn input_for(p: &NetworkParameters, seed: u64) -> [f32; INPUTS] {
    let mut s = Stream(seed);
    std::array::from_fn(|i| {
        let f = i % FEATURES;
        p.feature_mean[f] + 2.0 * p.feature_std[f] * s.next()
    })
}

#[test]
fn the_fast_forward_pass_matches_the_f64_reference_to_1e_6() {
    let mut worst = 0.0f64;
    let mut worst_standardised = 0.0f64;
    for seed in 1..=20u64 {
        let p = trained_like(seed);
        let net = Network::new(&p).unwrap();
        let mut ws = Workspace::new();
        for case in 0..10 {
            let input = input_for(&p, 1000 * seed + case);
            let mut out = [0.0f32; OUTPUTS];
            net.forward(&mut ws, &input, &mut out);
            let expected = reference(&p, &input);
            for o in 0..OUTPUTS {
                let e = (f64::from(out[o]) - expected[o]).abs();
                worst = worst.max(e);
                worst_standardised = worst_standardised.max(e / f64::from(p.target_std[o]));
            }
        }
    }
    assert!(worst < 1e-6, "max |fast − reference| = {worst:e}");
    // In standardised units (before × target_std) f32 keeps 1e-5.
    assert!(
        worst_standardised < 1e-5,
        "standardised: {worst_standardised:e}"
    );
}

#[test]
fn a_workspace_reused_gives_the_same_answer_as_a_fresh_one() {
    let p = trained_like(7);
    let net = Network::new(&p).unwrap();
    let mut ws = Workspace::new();
    let (a, b) = (input_for(&p, 1), input_for(&p, 2));
    let mut out = [0.0f32; OUTPUTS];
    net.forward(&mut ws, &a, &mut out);
    net.forward(&mut ws, &b, &mut out);
    assert_eq!(out, net.predict(&b));
    assert_ne!(net.predict(&a), net.predict(&b));
}

#[test]
fn the_forward_pass_does_not_allocate() {
    let p = trained_like(3);
    let net = Network::new(&p).unwrap();
    let input = input_for(&p, 3);
    let mut ws = Workspace::new();
    let mut out = [0.0f32; OUTPUTS];
    net.forward(&mut ws, &input, &mut out);
    let before = allocations();
    for _ in 0..100 {
        net.forward(&mut ws, &input, &mut out);
    }
    let _ = net.predict(&input);
    assert_eq!(allocations() - before, 0);
    // The counter counts: building a network allocates.
    let _again = Network::new(&p).unwrap();
    assert!(allocations() > before);
}
