//! What the arm-loop tests share: the Jaco2 at rest in its Home pose and mode requests.

#![allow(dead_code)]

use etna_contracts::{flags, ArmModeCmd, ArmState, Sample};

/// Jaco2 "Home" (the simulator's default initial pose).
pub const HOME: [f64; 6] = [4.8046852, 2.92482, 1.002, 4.2031852, 1.4458, 1.3233];

/// The arm at rest at Home, measured at `tick`.
pub fn state(tick: u64) -> ArmState {
    let mut s = ArmState::zeroed();
    s.header.flags = flags::VALID;
    s.header.tick = tick;
    s.n_joints = 6;
    s.q[..6].copy_from_slice(&HOME);
    s
}

/// A request for `mode` with id `id`.
pub fn request(mode: u32, id: u32) -> ArmModeCmd {
    let mut c = ArmModeCmd::zeroed();
    c.header.flags = flags::VALID;
    c.mode = mode;
    c.request_id = id;
    c
}
