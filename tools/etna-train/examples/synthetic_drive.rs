//! Writes a recording of the simulated error process of
//! `etna_train::synthetic_drive`, to try `etna-train` without a rover:
//!
//! ```text
//! cargo run -p etna-train --example synthetic_drive -- OUT.mcap [SECONDS] [RATE_HZ] [SEED]
//! ```

use etna_train::synthetic_drive::{simulate, write_recording, SyntheticDrive};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first().map(PathBuf::from) else {
        return Err("usage: synthetic_drive OUT.mcap [SECONDS=120] [RATE_HZ=20] [SEED=1]".into());
    };
    let number = |i: usize, default: f64| -> Result<f64, String> {
        args.get(i)
            .map_or(Ok(default), |s| s.parse().map_err(|e| format!("{s}: {e}")))
    };
    let drive =
        SyntheticDrive::of_duration(number(1, 120.0)?, number(2, 20.0)?, number(3, 1.0)? as u64);
    write_recording(&out, &simulate(&drive))?;
    println!(
        "{}: {} cycles at {} Hz",
        out.display(),
        drive.cycles,
        drive.rate_hz
    );
    Ok(())
}
