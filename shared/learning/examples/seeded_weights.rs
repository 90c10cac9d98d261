//! Writes an untrained weights file: [`NetworkParameters::seeded`] with every
//! target standard deviation set to `TARGET_STD` (so that NN(Γ_k) is of that
//! scale, m and rad). It exercises the LB-MPC plumbing (dnn_inference, the
//! lockstep equivalence, the benchmarks); the thesis' drives need a network
//! trained with `etna-train`.
//!
//! ```text
//! cargo run -p etna-learning --example seeded_weights -- OUT.safetensors [SEED] [TARGET_STD]
//! ```
//! (defaults: seed 1, target std 0.001). `deploy/weights/lbmpc_seeded.safetensors`
//! is `… -- deploy/weights/lbmpc_seeded.safetensors 1 0.001`.

use etna_learning::{write_weights, NetworkParameters};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: seeded_weights OUT.safetensors [SEED] [TARGET_STD]";
    let Some(out) = args.first().map(PathBuf::from) else {
        eprintln!("{usage}");
        return ExitCode::from(2);
    };
    let seed: u64 = match args.get(1).map(|s| s.parse()) {
        None => 1,
        Some(Ok(s)) => s,
        Some(Err(e)) => {
            eprintln!("SEED `{}`: {e}; {usage}", args[1]);
            return ExitCode::from(2);
        }
    };
    let target_std: f32 = match args.get(2).map(|s| s.parse()) {
        None => 1e-3,
        Some(Ok(s)) => s,
        Some(Err(e)) => {
            eprintln!("TARGET_STD `{}`: {e}; {usage}", args[2]);
            return ExitCode::from(2);
        }
    };
    let mut p = NetworkParameters::seeded(seed);
    p.target_std.iter_mut().for_each(|s| *s = target_std);
    let metadata = BTreeMap::from([
        (
            "source".to_string(),
            "seeded_weights (untrained)".to_string(),
        ),
        ("seed".to_string(), seed.to_string()),
        ("target_std".to_string(), target_std.to_string()),
    ]);
    match write_weights(&p, &metadata, &out) {
        Ok(()) => {
            println!("wrote {}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
