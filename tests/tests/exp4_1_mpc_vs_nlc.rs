//! Exp. 4.1 (§4.2.2, Fig. 4.9, 4.10 b, 4.14) on the physics simulator, PEL
//! sand box with the 15° slope, 0.3 m/s, pose feedback from ground truth:
//! the linear MPC on the NLC (Eq. 4.45, N = 10, Q = I, R = 10 I) reduces the
//! translational RMSE after 20 s by at least 40 % against the NLC alone
//! (thesis gains K_x = 0.045, K_y = 3.529, K_θ = 1.258), on the
//! figure-of-eight and on the strange eight.
//!
//! In-process lockstep runs of 80 s (20 s settling, then about one lap) of
//! the `exp4_1_{nlc,mpc}.toml` scenarios (3 laps in full); the strange eight
//! replaces the scenario's `[trajectory]`. Two runs at a time.

use etna_tests::{payloads_by_channel, run_deploy, workspace};
use std::path::{Path, PathBuf};
use std::time::Duration;

const DURATION_S: &str = "80";

/// The scenario `exp4_1_<controller>.toml`, on the strange eight if asked.
fn scenario(dir: &Path, controller: &str, strange_eight: bool) -> PathBuf {
    let path = workspace().join(format!("deploy/scenarios/exp4_1_{controller}.toml"));
    if !strange_eight {
        return path;
    }
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text.find("[trajectory]\n").expect("a [trajectory] section");
    let end = start
        + text[start..]
            .find("\n\n")
            .expect("a blank line after [trajectory]");
    let replaced = format!(
        "{}[trajectory]\nkind = \"strange_eight\"\n{}",
        &text[..start],
        &text[end..]
    );
    let out = dir.join(format!("exp4_1_{controller}_strange_eight.toml"));
    std::fs::write(&out, replaced).unwrap();
    out
}

/// RMSE after 20 s and the number of MPC status samples of one run.
fn run(scenario: &Path, out: &Path) -> (f64, usize) {
    std::fs::create_dir_all(out).unwrap();
    let (status, log, _) = run_deploy(
        &[
            "sim",
            scenario.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--duration",
            DURATION_S,
        ],
        out,
        Duration::from_secs(400),
    );
    assert!(status.success(), "{}:\n{log}", scenario.display());
    let text = std::fs::read_to_string(out.join("metrics.json")).unwrap();
    let m: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rmse = m["rmse_translation_m"]
        .as_f64()
        .expect("rmse_translation_m");
    let statuses = payloads_by_channel(&out.join("recording.mcap"), u64::MAX)
        .get("etna/obc/lbmpc")
        .map_or(0, Vec::len);
    (rmse, statuses)
}

#[test]
fn mpc_reduces_the_rmse_by_40_percent_on_the_figure_of_eight_and_the_strange_eight() {
    let dir = tempfile::tempdir().unwrap();
    for (name, strange) in [("figure_eight", false), ("strange_eight", true)] {
        let nlc = scenario(dir.path(), "nlc", strange);
        let mpc = scenario(dir.path(), "mpc", strange);
        let (out_nlc, out_mpc) = (
            dir.path().join(format!("{name}_nlc")),
            dir.path().join(format!("{name}_mpc")),
        );
        let ((rmse_nlc, status_nlc), (rmse_mpc, status_mpc)) = std::thread::scope(|s| {
            let a = s.spawn(|| run(&nlc, &out_nlc));
            let b = s.spawn(|| run(&mpc, &out_mpc));
            (a.join().unwrap(), b.join().unwrap())
        });
        let reduction = 1.0 - rmse_mpc / rmse_nlc;
        println!(
            "{name}: RMSE NLC {rmse_nlc:.4} m, MPC {rmse_mpc:.4} m, reduction {:.1} %",
            100.0 * reduction
        );
        // The NLC kind publishes no MPC status; the MPC one every 0.1 s.
        assert_eq!(status_nlc, 0);
        assert!(status_mpc >= 790, "{name}: {status_mpc} MPC cycles in 80 s");
        // The NLC is not hopeless (the thesis' NLC tracks within decimetres) …
        assert!(rmse_nlc < 0.6, "{name}: NLC RMSE {rmse_nlc}");
        // … and the MPC removes at least 40 % of its error (thesis: ~40 %).
        assert!(
            reduction >= 0.4,
            "{name}: MPC {rmse_mpc} m vs NLC {rmse_nlc} m is only {:.1} % lower",
            100.0 * reduction
        );
    }
}
