//! etna service planner.

fn main() {}
