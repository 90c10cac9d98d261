//! etna service wheel_torque_interface.

fn main() {}
