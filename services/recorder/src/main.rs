//! etna service recorder.

fn main() {}
