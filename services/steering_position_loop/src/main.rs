//! etna service steering_position_loop.

fn main() {}
