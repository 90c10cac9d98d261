//! etna service lbmpc.

fn main() {}
