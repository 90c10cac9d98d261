//! Must-show of issue #11: a calibration campaign on the simulator with
//! known p (exact Eq. 4.2 slip on the etna map), fitted by IPEM, recovers
//! every parameter within 5 % or 0.002, for Table 4.1 and two other sets;
//! and the CLI's refusals and `--json` shape.
//!
//! Test-sized campaign (the debug profile must stay well under a minute):
//! nine drives of 7–14 m at 0.5 m/s, car-like and crab-like, placed by the
//! campaign generator where their effect dominates, endpoints measured with
//! 5 mm / 0.1° noise. The full 19-drive campaign runs by hand
//! (`deploy/scenarios/calibration_campaign.toml`).

use etna_calibrate::campaign::Campaign;
use etna_calibrate::campaign_run::{run_drive, write_outputs};
use etna_calibrate::generator::{self, car, crab, CampaignOptions, DriveDesign, Purpose};
use etna_calibrate::report::{self, within_tolerance};
use etna_estimation::ipem::{IpemOptions, JacobianMethod, DEFAULT_EPSILON};
use etna_hal_sim::physics::Terrain;
use etna_model::slip::BodySlipParams;
use etna_model::PlatformModel;
use std::path::Path;
use std::process::Command;

const SPEED: f64 = 0.5;
const STRAIGHT: f64 = f64::INFINITY;

fn test_drives() -> Vec<DriveDesign> {
    let d = |name, purpose, segments| DriveDesign {
        name,
        purpose,
        segments,
        weight: 1.0,
    };
    vec![
        d("up", Purpose::Uphill, vec![car(8.0, STRAIGHT)]),
        d("down", Purpose::Downhill, vec![car(8.0, STRAIGHT)]),
        d("across", Purpose::Across, vec![car(8.0, STRAIGHT)]),
        d("flat", Purpose::Flat, vec![car(8.0, STRAIGHT)]),
        d("crab_across", Purpose::Across, vec![crab(7.0, 90.0)]),
        d("left", Purpose::Flat, vec![car(9.0, 3.0)]),
        d("right", Purpose::Flat, vec![car(9.0, -3.5)]),
        d("slope_right", Purpose::Across, vec![car(8.0, -5.0)]),
        d(
            "mixed",
            Purpose::Mixed,
            vec![car(5.0, STRAIGHT), car(5.0, 6.0), crab(4.0, 45.0)],
        ),
    ]
}

/// Writes a test-sized campaign with truth `p` into `dir`; returns its file.
fn write_campaign(dir: &Path, p: [f64; 6]) -> std::path::PathBuf {
    let placed = generator::place_drives(&Terrain::etna(), &test_drives(), SPEED).unwrap();
    let profiles = dir.join("profiles");
    std::fs::create_dir_all(&profiles).unwrap();
    for d in &placed {
        std::fs::write(
            profiles.join(format!("{}.csv", d.design.name)),
            generator::profile_text(d, SPEED),
        )
        .unwrap();
    }
    let options = CampaignOptions {
        name: "test_campaign".into(),
        terrain: "etna".into(),
        truth: p,
        speed: SPEED,
        position_noise: 0.005,
        heading_noise_deg: 0.1,
        seed: 3,
        profile_dir: "profiles".into(),
    };
    let text =
        generator::campaign_text(&options, &placed).replace("settle_s = 2.0", "settle_s = 0.5");
    let file = dir.join("campaign.toml");
    std::fs::write(&file, text).unwrap();
    file
}

fn run_campaign(file: &Path, out: &Path) {
    let campaign = Campaign::load(file).unwrap();
    let runs: Vec<_> = (0..campaign.drives.len())
        .map(|i| run_drive(&campaign, i, out).unwrap())
        .collect();
    write_outputs(&campaign, &runs, out).unwrap();
}

fn fit(out: &Path, jacobian: JacobianMethod) -> report::FitReport {
    let options = IpemOptions {
        jacobian,
        ..IpemOptions::default()
    };
    report::fit(out, &PlatformModel::lru(), &options, &BodySlipParams::ZERO).unwrap()
}

// One test per parameter set, so that the test harness runs them side by
// side (each is a campaign of simulated drives, ~30 s in debug).

#[test]
fn a_campaign_with_known_p_recovers_table_4_1_and_the_cli_reports_it() {
    recovers(0, etna_model::slip::TABLE_4_1);
}

#[test]
fn a_campaign_with_known_p_recovers_a_loose_soil_set() {
    recovers(1, [0.4, 0.036, 0.35, 0.012, -0.008, 0.12]);
}

#[test]
fn a_campaign_with_known_p_recovers_a_firm_soil_set() {
    recovers(2, [0.9, 0.2, 0.15, -0.02, 0.015, 0.03]);
}

/// Runs a test-sized campaign with truth `truth` and checks the fit; set 0
/// also compares the Jacobians and checks the CLI.
fn recovers(k: usize, truth: [f64; 6]) {
    let bin = env!("CARGO_BIN_EXE_etna-calibrate");
    let dir = tempfile::tempdir().unwrap();
    let file = write_campaign(dir.path(), truth);
    let out = dir.path().join("out");
    run_campaign(&file, &out);
    let analytic = fit(&out, JacobianMethod::Analytic);
    let p = analytic.calibration.p;
    println!(
        "set {k}: truth {truth:?}\n        fitted {p:?}\n        std {:?}",
        analytic.calibration.std
    );
    assert!(within_tolerance(&p, &truth), "set {k}: {p:?} vs {truth:?}");
    for d in &analytic.calibration.drives {
        let (before, after) = (
            d.error_before[0].hypot(d.error_before[1]),
            d.error_after[0].hypot(d.error_after[1]),
        );
        assert!(
            after < 0.05 && after < before,
            "{}: {before} → {after} m",
            d.name
        );
    }
    if k == 0 {
        // The analytic (4.30) and numeric (4.31) Jacobians agree.
        let numeric = fit(
            &out,
            JacobianMethod::Numeric {
                epsilon: DEFAULT_EPSILON,
            },
        );
        for (a, n) in p.iter().zip(numeric.calibration.p) {
            assert!(
                (a - n).abs() < 1e-6,
                "analytic {p:?} vs numeric {:?}",
                numeric.calibration.p
            );
        }
        // The CLI: fit --json has the documented shape and writes the parameter files;
        // validate reads them back and shows slip-aware WO beating plain WO.
        let o = Command::new(bin)
            .args(["fit", "--json", "--no-plots"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["p"].as_array().unwrap().len(), 6);
        assert_eq!(v["std"].as_array().unwrap().len(), 6);
        assert_eq!(v["covariance"].as_array().unwrap().len(), 6);
        assert_eq!(v["drives"].as_array().unwrap().len(), test_drives().len());
        assert_eq!(v["within_tolerance"], true);
        assert!((v["p"][0].as_f64().unwrap() - p[0]).abs() < 1e-12);
        let o = Command::new(bin)
            .args(["validate", "--json"])
            .arg(&out)
            .arg("--params")
            .arg(out.join("params.toml"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let plain = v["rms_position_error_plain_m"].as_f64().unwrap();
        let aware = v["rms_position_error_slip_aware_m"].as_f64().unwrap();
        assert!(aware < 0.1 * plain, "{aware} vs {plain}");
        assert!(out.join("plots/overview.png").exists() && out.join("plots/up.png").exists());
    }
}

fn refusal(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_etna-calibrate"))
        .args(args)
        .output()
        .unwrap();
    assert!(!o.status.success(), "{args:?} was accepted");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_campaign_with_a_loop_or_too_few_drives_and_endpoints_with_nan_are_refused_at_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("line.csv"),
        "t,v_x,v_y,omega\n0,0.3,0,0\n20,0.3,0,0\n",
    )
    .unwrap();
    let t = std::f64::consts::TAU / 0.3;
    std::fs::write(
        d.join("circle.csv"),
        format!("t,v_x,v_y,omega\n0,0.3,0,0.3\n{t},0.3,0,0.3\n"),
    )
    .unwrap();
    let head = "[campaign]\nname = \"c\"\nposition_noise = 0.02\nheading_noise_deg = 0.5\n";
    let drive = |name: &str, profile: &str| {
        format!(
            "\n[[drive]]\nname = \"{name}\"\nprofile = \"{profile}\"\nstart = [10.0, 10.0, 0.0]\n"
        )
    };
    let looped = d.join("loop.toml");
    std::fs::write(
        &looped,
        format!(
            "{head}{}{}",
            drive("a", "line.csv"),
            drive("o", "circle.csv")
        ),
    )
    .unwrap();
    let e = refusal(&[
        "campaign",
        looped.to_str().unwrap(),
        "--out",
        d.join("o1").to_str().unwrap(),
    ]);
    assert!(
        e.contains(&format!("{}:11:", looped.display())) && e.contains("closes a loop"),
        "{e}"
    );
    let few = d.join("few.toml");
    std::fs::write(&few, format!("{head}{}", drive("a", "line.csv"))).unwrap();
    let e = refusal(&[
        "campaign",
        few.to_str().unwrap(),
        "--out",
        d.join("o2").to_str().unwrap(),
    ]);
    assert!(
        e.contains(&format!("{}:6:", few.display())) && e.contains("at least 2 drives"),
        "{e}"
    );

    let csv = d.join("endpoints.csv");
    std::fs::write(
        &csv,
        format!(
            "{}\na,a.mcap,0,10,0,0,0,3,0,0,0.02,0.01,1\nb,b.mcap,0,10,0,0,0,NaN,0,0,0.02,0.01,1\n",
            etna_calibrate::endpoints::ENDPOINTS_HEADER
        ),
    )
    .unwrap();
    let e = refusal(&["fit", d.to_str().unwrap()]);
    assert!(
        e.contains(&format!("{}:3: column `end_x`", csv.display())),
        "{e}"
    );
    // A recording without the channels a fit needs is refused naming them.
    std::fs::write(
        &csv,
        format!(
            "{}\na,a.mcap,0,10,0,0,0,3,0,0,0.02,0.01,1\n",
            etna_calibrate::endpoints::ENDPOINTS_HEADER
        ),
    )
    .unwrap();
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(d.join("a.mcap")).unwrap(),
    ))
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let e = refusal(&["fit", d.to_str().unwrap()]);
    assert!(
        e.contains("endpoints.csv:2")
            && e.contains("etna/hal/platform_state")
            && e.contains("etna/hal/imu"),
        "{e}"
    );
}
