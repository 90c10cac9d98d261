//! etna service arm_torque_loop.

fn main() {}
