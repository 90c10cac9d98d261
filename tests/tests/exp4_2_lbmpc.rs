//! Exp. 4.2 (§4.2.2, Fig. 4.11, 4.12, 4.14) in a CI-sized form, physics
//! simulator, PEL sand box with the 15° slope, figure-of-eight at 0.3 m/s:
//!
//! - Drive 1: the MPC (`exp4_1_mpc.toml`) records the training data;
//! - `etna-train` trains the residual network on it;
//! - Drive 2: LB-MPC open loop (`exp4_2_lbmpc_open.toml`): the DNN's
//!   predictions explain the MPC's prediction errors (R² per component)
//!   and, not being used, leave the drive identical to Drive 1;
//! - Drive 3: LB-MPC closed loop (`exp4_2_lbmpc_closed.toml`): the
//!   translational RMSE after 20 s is at least 15 % below Drive 1's.
//!
//! 80 s drives (20 s settling, then about one lap) instead of the
//! scenarios' 190 s; the weights reach lbmpc by `ETNA_LBMPC_WEIGHTS`.
//! Lockstep, so nothing here depends on the machine's speed.

use etna_tests::{bin, run_deploy_with_env, workspace};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const DURATION_S: &str = "80";

/// Runs `scenario` for 80 s into `out`, with `env`; returns its metrics.json.
fn drive(scenario: &str, out: &Path, env: &[(&str, &Path)]) -> serde_json::Value {
    std::fs::create_dir_all(out).unwrap();
    let (status, log, _) = run_deploy_with_env(
        &[
            "sim",
            scenario,
            "--out",
            out.to_str().unwrap(),
            "--duration",
            DURATION_S,
        ],
        env,
        out,
        Duration::from_secs(600),
    );
    assert!(status.success(), "{scenario}:\n{log}");
    serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap()
}

fn number(m: &serde_json::Value, key: &str) -> f64 {
    m[key].as_f64().unwrap_or_else(|| panic!("no {key} in {m}"))
}

#[test]
fn trained_on_the_mpc_drive_the_dnn_explains_its_errors_and_closed_loop_lowers_the_rmse_by_15_percent(
) {
    let dir = tempfile::tempdir().unwrap();
    let d1 = dir.path().join("drive1_mpc");
    let m1 = drive("deploy/scenarios/exp4_1_mpc.toml", &d1, &[]);
    let rmse_mpc = number(&m1, "rmse_translation_m");

    let weights = dir.path().join("residual.safetensors");
    let out = Command::new(bin("etna-train"))
        .arg(d1.join("recording.mcap"))
        .arg("--out")
        .arg(&weights)
        .arg("--quiet")
        .current_dir(workspace())
        .output()
        .expect("etna-train runs");
    let log =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "etna-train:\n{log}");
    println!("{log}");

    let env = [("ETNA_LBMPC_WEIGHTS", weights.as_path())];
    let (m2, m3) = std::thread::scope(|s| {
        let open = s.spawn(|| {
            drive(
                "deploy/scenarios/exp4_2_lbmpc_open.toml",
                &dir.path().join("drive2_open"),
                &env,
            )
        });
        let closed = s.spawn(|| {
            drive(
                "deploy/scenarios/exp4_2_lbmpc_closed.toml",
                &dir.path().join("drive3_closed"),
                &env,
            )
        });
        (open.join().unwrap(), closed.join().unwrap())
    });
    let rmse_open = number(&m2, "rmse_translation_m");
    let rmse_closed = number(&m3, "rmse_translation_m");
    let p = &m2["lbmpc_prediction"];
    println!(
        "RMSE: MPC {rmse_mpc:.4} m, LB-MPC open {rmse_open:.4} m, closed {rmse_closed:.4} m ({:.1} % lower); open-loop prediction {p}",
        100.0 * (1.0 - rmse_closed / rmse_mpc)
    );

    // Open loop: the predictions are logged, not used.
    assert_eq!(
        rmse_open, rmse_mpc,
        "the open-loop drive differs from the MPC drive"
    );
    // They explain most of the MPC's next-step prediction errors (Fig. 4.11).
    let r2: Vec<f64> = (0..3)
        .map(|a| p["r2_next_step"][a].as_f64().unwrap_or(f64::NAN))
        .collect();
    // 80 s at 10 Hz, less 20 s settling and the last N cycles (no target): 590.
    assert!(p["cycles"].as_u64().unwrap() >= 550, "{p}");
    assert!(r2.iter().all(|r| *r >= 0.5), "R² next step {r2:?}: {p}");
    // Closed loop: at least 15 % lower RMSE than the MPC (Fig. 4.12, 4.14).
    assert!(
        rmse_closed <= 0.85 * rmse_mpc,
        "LB-MPC {rmse_closed} m against MPC {rmse_mpc} m"
    );
    // The closed-loop drive used the DNN every cycle after the warm-up.
    assert!(
        m3["lbmpc_prediction"]["cycles"].as_u64().unwrap() >= 550,
        "{m3}"
    );
}
