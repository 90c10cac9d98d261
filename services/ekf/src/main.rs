//! etna service ekf.

fn main() {}
