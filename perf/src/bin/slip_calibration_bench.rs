//! Compute time of the IPEM slip calibration (§4.1.2, Eq. 4.16–4.17) of the
//! synthetic 19-drive campaign (`etna_estimation::ipem::synthetic`, 5–40 m,
//! odometry at 50 Hz resampled to the 0.01 s step), with the analytic
//! (4.30) and the numeric (4.31) parameter Jacobian, beside a baseline
//! measured in the same run: one plain integration pass of the campaign
//! (Eq. 4.23 with v_plf(p), resampling included) at Table 4.1.
//!
//! ```text
//! slip_calibration_bench [--json] [--smoke] [--quick]
//! ```
//! Repetitions: full 10, quick 4, smoke 1 (the baseline 5× as many). The
//! campaign generation is not timed. Budget (issue #11): calibration of the
//! 19-drive campaign ≤ 1 s (the default, analytic Jacobian).

use clap::Parser;
use etna_estimation::ipem::synthetic::{etna_campaign, CampaignSpec};
use etna_estimation::ipem::{
    calibrate, predict_end_pose, Calibration, IpemOptions, JacobianMethod, DEFAULT_EPSILON,
};
use etna_model::slip::{BodySlipParams, TABLE_4_1};
use etna_perf::bench_line::emit;
use etna_perf::bench_mode::BenchMode;
use serde_json::json;
use std::hint::black_box;
use std::time::Instant;

/// Budget: calibration of the 19-drive campaign, s.
const BUDGET_S: f64 = 1.0;

#[derive(Parser, Debug)]
#[command(about = "Compute time of the IPEM slip calibration of the 19-drive campaign")]
struct Args {
    #[command(flatten)]
    mode: BenchMode,
}

struct Timing {
    median_s: f64,
    max_s: f64,
}

fn time_runs(repeats: usize, mut f: impl FnMut() -> f64) -> Timing {
    let mut runs = Vec::with_capacity(repeats);
    let mut sink = 0.0;
    for _ in 0..repeats {
        let t0 = Instant::now();
        sink += f();
        runs.push(t0.elapsed().as_secs_f64());
    }
    black_box(sink);
    runs.sort_by(f64::total_cmp);
    Timing {
        median_s: runs[runs.len() / 2],
        max_s: runs[runs.len() - 1],
    }
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let repeats = args.mode.pick(10, 4, 1);
    let campaign = etna_campaign(&CampaignSpec::default());
    let drives = black_box(&campaign.drives);
    let steps: usize = drives
        .iter()
        .map(|d| ((d.samples.last().map_or(0.0, |s| s.t) - d.samples[0].t) / 0.01).ceil() as usize)
        .sum();
    let length: f64 = drives.iter().map(|d| d.odometry_path_length()).sum();

    let table = BodySlipParams::TABLE_4_1;
    let baseline = time_runs(5 * repeats, || {
        drives.iter().map(|d| predict_end_pose(d, &table)[0]).sum()
    });
    let mut results: Vec<(&str, &str, Timing, Option<Calibration>)> = Vec::new();
    for (key, label, jacobian) in [
        (
            "analytic",
            "calibration, analytic Jacobian (4.30)",
            JacobianMethod::Analytic,
        ),
        (
            "numeric",
            "calibration, numeric Jacobian (4.31)",
            JacobianMethod::Numeric {
                epsilon: DEFAULT_EPSILON,
            },
        ),
    ] {
        let options = IpemOptions {
            jacobian,
            ..IpemOptions::default()
        };
        let mut last = None;
        let t = time_runs(repeats, || {
            match calibrate(drives, &options, &BodySlipParams::ZERO) {
                Ok(c) => {
                    let x = c.p[0];
                    last = Some(c);
                    x
                }
                Err(e) => {
                    eprintln!("slip_calibration_bench: {e}");
                    f64::NAN
                }
            }
        });
        results.push((key, label, t, last));
    }

    let mut md = format!(
        "IPEM calibration of the synthetic 19-drive campaign ({length:.0} m of odometry, {steps} integration steps of 0.01 s per pass; \
         α = 0.7, 5 iterations, from p = 0, Table 4.1 truth, endpoint noise 1 cm / 2 mrad). Baseline: one plain integration pass of the \
         campaign (resampling included), {:.2} ms median.\n\n\
         | step | median ms | max ms | ratio to one pass | budget |\n|---|---|---|---|---|\n",
        1e3 * baseline.median_s
    );
    md.push_str(&format!(
        "| one integration pass (baseline) | {:.2} | {:.2} | 1.00 | – |\n",
        1e3 * baseline.median_s,
        1e3 * baseline.max_s
    ));
    let mut json_rows = vec![
        json!({"step": "integration_pass", "median_s": baseline.median_s, "max_s": baseline.max_s}),
    ];
    let mut budgets = Vec::new();
    let mut ok = baseline.median_s.is_finite() && baseline.median_s > 0.0;
    for (key, label, t, cal) in &results {
        let ratio = t.median_s / baseline.median_s;
        let budget = if *key == "analytic" {
            format!("≤ {BUDGET_S} s")
        } else {
            "– (the analytic form is the default)".into()
        };
        md.push_str(&format!(
            "| {label} | {:.1} | {:.1} | {ratio:.1} | {budget} |\n",
            1e3 * t.median_s,
            1e3 * t.max_s
        ));
        // |p − p_true| / max(|p_true|, 0.04): relative, floored for the small p4, p5.
        let max_rel_error = cal.as_ref().map(|c| {
            c.p.iter()
                .zip(TABLE_4_1)
                .map(|(p, q)| (p - q).abs() / q.abs().max(0.04))
                .fold(0.0, f64::max)
        });
        json_rows.push(
            json!({"step": key, "label": label, "median_s": t.median_s, "max_s": t.max_s,
                              "ratio_to_pass": ratio, "p": cal.as_ref().map(|c| c.p),
                              "max_relative_error": max_rel_error}),
        );
        if *key == "analytic" {
            budgets.push(json!({"what": "IPEM calibration of the 19-drive campaign (analytic Jacobian), median",
                                "value": t.median_s, "budget": budget, "met": t.median_s <= BUDGET_S}));
        }
        ok &= cal.is_some() && t.median_s.is_finite();
    }
    if let Some((_, _, _, Some(c))) = results.first() {
        md.push_str(&format!(
            "\nCalibrated p = ({}) against Table 4.1 ({}).\n",
            c.p.iter()
                .map(|x| format!("{x:.4}"))
                .collect::<Vec<_>>()
                .join(", "),
            TABLE_4_1
                .iter()
                .map(|x| format!("{x:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let v = json!({
        "bench": "slip_calibration",
        "title": "Compute: IPEM slip calibration (19 drives)",
        "smoke": args.mode.smoke,
        "repeats": repeats,
        "drives": drives.len(),
        "integration_steps_per_pass": steps,
        "odometry_length_m": length,
        "rows": json_rows,
        "budgets": budgets,
        "markdown": md,
    });
    emit(&v, args.mode.json);
    if ok {
        std::process::ExitCode::SUCCESS
    } else {
        eprintln!("slip_calibration_bench: a calibration produced no result");
        std::process::ExitCode::FAILURE
    }
}
