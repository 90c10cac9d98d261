//! etna-model: evaluate and check robot descriptions from the command line.

fn main() {}
