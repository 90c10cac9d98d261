//! `fit` and `validate`: the IPEM calibration of a directory of drives, the
//! endpoint errors of plain and slip-aware wheel odometry, the parameter
//! files and the plots of Fig. 4.2 (integrated WO without and with slip
//! against the measured start and end points).

use crate::drives::{load_drives, LoadedDrive};
use etna_estimation::ipem::{
    calibrate, endpoint_error, predict_end_pose, Calibration, IpemOptions, ResampledSteps,
};
use etna_model::slip::{BodySlipParams, N_SLIP_PARAMS, PARAMETER_NAMES};
use etna_model::PlatformModel;
use etna_telemetry::plots::{plot_xy_layers, XyLayer, XyStyle};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// Name of the truth file `campaign` writes next to the endpoints.
pub const TRUTH_FILE: &str = "truth.json";

/// Reads the simulator's true parameters of a campaign directory, if any.
pub fn read_truth(dir: &Path) -> Result<Option<[f64; N_SLIP_PARAMS]>, String> {
    let path = dir.join(TRUTH_FILE);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    params_from_json(&v)
        .map(Some)
        .ok_or_else(|| format!("{}: needs \"p\": [six finite numbers]", path.display()))
}

fn params_from_json(v: &Value) -> Option<[f64; N_SLIP_PARAMS]> {
    let a = v.get("p")?.as_array()?;
    if a.len() != N_SLIP_PARAMS {
        return None;
    }
    let mut p = [0.0; N_SLIP_PARAMS];
    for (x, y) in p.iter_mut().zip(a) {
        *x = y.as_f64().filter(|f| f.is_finite())?;
    }
    Some(p)
}

/// Reads a parameter file `params.toml` / `params.json` (key `p`, six numbers).
pub fn read_params(path: &Path) -> Result<BodySlipParams, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let value: Value = if path.extension().is_some_and(|e| e == "json") {
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?
    } else {
        let t: toml::Table = etna_config::parse_toml(path, &text).map_err(|e| e.to_string())?;
        serde_json::to_value(t).map_err(|e| format!("{}: {e}", path.display()))?
    };
    params_from_json(&value)
        .map(BodySlipParams::new)
        .ok_or_else(|| {
            let line = etna_config::find_key_line(&text, "p")
                .map(|l| format!(":{l}"))
                .unwrap_or_default();
            format!(
                "{}{line}: needs `p` = [p1, …, p6], six finite numbers",
                path.display()
            )
        })
}

/// The odometry path of a drive from its measured start with parameters
/// `p` (Eq. 4.23 with v_plf(p), Eq. 4.28, the integration IPEM uses).
pub fn odometry_path(drive: &LoadedDrive, p: &BodySlipParams, step_s: f64) -> Vec<(f64, f64)> {
    let pv = nalgebra::SVector::<f64, N_SLIP_PARAMS>::from_row_slice(&p.p);
    let mut pose = drive.drive.start;
    let mut path = vec![(pose[0], pose[1])];
    for step in ResampledSteps::new(&drive.drive.samples, step_s) {
        let slip = step.influence * pv;
        let v = [
            step.twist[0] - slip[0],
            step.twist[1] - slip[1],
            step.twist[2] - slip[2],
        ];
        let h = step.dt;
        let (s, c) = (pose[2] + 0.5 * h * v[2]).sin_cos();
        pose[0] += h * (c * v[0] - s * v[1]);
        pose[1] += h * (s * v[0] + c * v[1]);
        pose[2] += h * v[2];
        path.push((pose[0], pose[1]));
    }
    path
}

/// Fig. 4.2 for one drive: WO without slip (dashed), with slip, the true
/// path if recorded (thin grey), measured start and end (crosses).
pub fn plot_drive(
    out: &Path,
    drive: &LoadedDrive,
    p: &BodySlipParams,
    step_s: f64,
) -> Result<(), String> {
    let plain = odometry_path(drive, &BodySlipParams::ZERO, step_s);
    let aware = odometry_path(drive, p, step_s);
    let truth: Vec<(f64, f64)> = drive
        .recording
        .ground_truth
        .iter()
        .map(|g| (g.pose[0], g.pose[1]))
        .collect();
    let m = &drive.measured;
    let ends = [(m.start[0], m.start[1]), (m.end[0], m.end[1])];
    let mut layers = vec![
        XyLayer {
            label: "WO without slip",
            points: &plain,
            style: XyStyle::Dashed,
            color: 0,
        },
        XyLayer {
            label: "WO with slip",
            points: &aware,
            style: XyStyle::Line,
            color: 2,
        },
        XyLayer {
            label: "measured start/end",
            points: &ends,
            style: XyStyle::Markers,
            color: 7,
        },
    ];
    if !truth.is_empty() {
        layers.insert(
            0,
            XyLayer {
                label: "ground truth",
                points: &truth,
                style: XyStyle::Thin,
                color: 6,
            },
        );
    }
    let file = out.join(format!("{}.png", m.name));
    plot_xy_layers(&file, &layers, &format!("drive {}", m.name)).map_err(|e| e.to_string())
}

/// All drives in one frame: slip-aware WO per drive, measured ends.
pub fn plot_overview(
    out: &Path,
    drives: &[LoadedDrive],
    p: &BodySlipParams,
    step_s: f64,
) -> Result<(), String> {
    let plain: Vec<Vec<(f64, f64)>> = drives
        .iter()
        .map(|d| odometry_path(d, &BodySlipParams::ZERO, step_s))
        .collect();
    let aware: Vec<Vec<(f64, f64)>> = drives.iter().map(|d| odometry_path(d, p, step_s)).collect();
    let ends: Vec<(f64, f64)> = drives
        .iter()
        .flat_map(|d| {
            let m = &d.measured;
            [(m.start[0], m.start[1]), (m.end[0], m.end[1])]
        })
        .collect();
    let mut layers = Vec::new();
    for (i, (a, b)) in plain.iter().zip(&aware).enumerate() {
        let first = i == 0;
        layers.push(XyLayer {
            label: if first { "WO without slip" } else { "" },
            points: a,
            style: XyStyle::Dashed,
            color: 0,
        });
        layers.push(XyLayer {
            label: if first { "WO with slip" } else { "" },
            points: b,
            style: XyStyle::Line,
            color: 2,
        });
    }
    layers.push(XyLayer {
        label: "measured start/end",
        points: &ends,
        style: XyStyle::Markers,
        color: 7,
    });
    plot_xy_layers(
        out.join("overview.png"),
        &layers,
        &format!("{} calibration drives", drives.len()),
    )
    .map_err(|e| e.to_string())
}

/// Writes the per-drive and overview plots into `dir/plots/`.
pub fn write_plots(
    dir: &Path,
    drives: &[LoadedDrive],
    p: &BodySlipParams,
    step_s: f64,
) -> Result<PathBuf, String> {
    let out = dir.join("plots");
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    for d in drives {
        plot_drive(&out, d, p, step_s)?;
    }
    plot_overview(&out, drives, p, step_s)?;
    Ok(out)
}

/// The result of `fit`.
#[derive(Debug, Clone)]
pub struct FitReport {
    /// IPEM's result.
    pub calibration: Calibration,
    /// The drives.
    pub drives: Vec<LoadedDrive>,
    /// The simulator's truth, when the directory has one.
    pub truth: Option<[f64; N_SLIP_PARAMS]>,
}

/// Calibrates the drives of `dir` (Eq. 4.16–4.17 from `p0`).
pub fn fit(
    dir: &Path,
    platform: &PlatformModel,
    options: &IpemOptions,
    p0: &BodySlipParams,
) -> Result<FitReport, String> {
    let drives = load_drives(dir, platform)?;
    let inputs: Vec<_> = drives.iter().map(|d| d.drive.clone()).collect();
    let calibration = calibrate(&inputs, options, p0).map_err(|e| e.to_string())?;
    Ok(FitReport {
        calibration,
        drives,
        truth: read_truth(dir)?,
    })
}

fn norm2(e: &[f64; 3]) -> f64 {
    e[0].hypot(e[1])
}

impl FitReport {
    /// The `--json` object.
    pub fn to_json(&self) -> Value {
        let c = &self.calibration;
        let mut v = json!({
            "p": c.p,
            "std": c.std,
            "covariance": c.covariance,
            "names": PARAMETER_NAMES,
            "jacobian": c.jacobian,
            "constraints": c.constraints,
            "variance_factor": c.variance_factor,
            "weighted_squared_residual": c.weighted_squared_residual,
            "iterations": c.iterations.iter().map(|i| json!({
                "p": i.p, "delta": i.delta, "weighted_squared_residual": i.weighted_squared_residual
            })).collect::<Vec<_>>(),
            "drives": c.drives.iter().map(|d| json!({
                "name": d.name,
                "source": d.source,
                "weight": d.weight,
                "path_length_m": d.path_length_m,
                "error_before": d.error_before,
                "error_after": d.error_after,
                "position_error_before_m": norm2(&d.error_before),
                "position_error_after_m": norm2(&d.error_after),
            })).collect::<Vec<_>>(),
        });
        if let Some(t) = self.truth {
            v["truth"] = json!(t);
            v["within_tolerance"] = json!(within_tolerance(&c.p, &t));
        }
        v
    }

    /// The human-readable table.
    pub fn table(&self) -> String {
        let c = &self.calibration;
        let mut s = format!(
            "IPEM calibration of {} drives ({} constraints, {:?} Jacobian, {} iterations)\n",
            c.drives.len(),
            c.constraints,
            c.jacobian,
            c.iterations.len()
        );
        s.push_str("param        value          std");
        if self.truth.is_some() {
            s.push_str("        truth    error");
        }
        s.push('\n');
        for i in 0..N_SLIP_PARAMS {
            s.push_str(&format!(
                "{:<6} {:>12.5} {:>12.5}",
                PARAMETER_NAMES[i], c.p[i], c.std[i]
            ));
            if let Some(t) = self.truth {
                s.push_str(&format!(" {:>12.5} {:>+8.5}", t[i], c.p[i] - t[i]));
            }
            s.push('\n');
        }
        s.push_str("drive                      length   end error before → after (position m, heading deg)\n");
        for d in &c.drives {
            s.push_str(&format!(
                "{:<24} {:>7.1} m   {:>7.3} m {:>6.2}° → {:>7.3} m {:>6.2}°\n",
                d.name,
                d.path_length_m,
                norm2(&d.error_before),
                d.error_before[2].to_degrees(),
                norm2(&d.error_after),
                d.error_after[2].to_degrees()
            ));
        }
        if let Some(t) = self.truth {
            s.push_str(&format!(
                "every parameter within 5 % or 0.002 of the truth: {}\n",
                if within_tolerance(&c.p, &t) {
                    "yes"
                } else {
                    "NO"
                }
            ));
        }
        s
    }

    /// Writes `params.toml` and `params.json` into `dir`.
    pub fn write_params(&self, dir: &Path) -> Result<(), String> {
        let c = &self.calibration;
        let list = |a: &[f64; N_SLIP_PARAMS]| a.map(|x| format!("{x:e}")).join(", ");
        let toml = format!(
            "# Body-slip parameters of Eq. (4.2), IPEM calibration (§4.1.2) of {} drives by `etna-calibrate fit`.\n\
             # p1, p2, p3 (–), p4, p5 (rad/m), p6 (–). Use: `etna-calibrate validate DIR --params params.toml`,\n\
             # or as the EKF's `[estimator] slip_params`.\n\
             p = [{}]\n\
             # 1σ of each parameter (from the weighted least squares of Eq. 4.17).\n\
             std = [{}]\n",
            c.drives.len(),
            list(&c.p),
            list(&c.std)
        );
        let path = dir.join("params.toml");
        std::fs::write(&path, toml).map_err(|e| format!("{}: {e}", path.display()))?;
        let path = dir.join("params.json");
        let json = json!({ "p": c.p, "std": c.std, "covariance": c.covariance });
        std::fs::write(&path, format!("{json:#}\n")).map_err(|e| format!("{}: {e}", path.display()))
    }
}

/// The acceptance: every parameter within 5 % or 0.002 absolute of
/// the truth, whichever is larger.
pub fn within_tolerance(p: &[f64; N_SLIP_PARAMS], truth: &[f64; N_SLIP_PARAMS]) -> bool {
    p.iter()
        .zip(truth)
        .all(|(a, b)| (a - b).abs() <= (0.05 * b.abs()).max(0.002))
}

/// Endpoint errors of one drive under plain and slip-aware WO.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveValidation {
    /// Name.
    pub name: String,
    /// Odometry path length, m.
    pub path_length_m: f64,
    /// Measured minus predicted end pose without slip (x, y, θ).
    pub plain: [f64; 3],
    /// The same with slip-aware WO.
    pub slip_aware: [f64; 3],
}

/// Endpoint errors of every drive of `dir` with `p` against p = 0.
pub fn validate(
    dir: &Path,
    platform: &PlatformModel,
    p: &BodySlipParams,
) -> Result<(Vec<LoadedDrive>, Vec<DriveValidation>), String> {
    let drives = load_drives(dir, platform)?;
    let rows = drives
        .iter()
        .map(|d| DriveValidation {
            name: d.measured.name.clone(),
            path_length_m: d.drive.odometry_path_length(),
            plain: endpoint_error(
                &d.drive.end,
                &predict_end_pose(&d.drive, &BodySlipParams::ZERO),
            ),
            slip_aware: endpoint_error(&d.drive.end, &predict_end_pose(&d.drive, p)),
        })
        .collect();
    Ok((drives, rows))
}

/// RMS of the position errors.
pub fn rms_position(errors: impl Iterator<Item = [f64; 3]>) -> f64 {
    let (sum, n) = errors.fold((0.0, 0usize), |(s, n), e| {
        (s + e[0] * e[0] + e[1] * e[1], n + 1)
    });
    (sum / n.max(1) as f64).sqrt()
}

/// The `validate` table.
pub fn validation_table(rows: &[DriveValidation]) -> String {
    let mut s = String::from(
        "drive                      length   plain WO end error        slip-aware WO end error\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{:<24} {:>7.1} m   {:>7.3} m {:>7.2}°     {:>7.3} m {:>7.2}°\n",
            r.name,
            r.path_length_m,
            norm2(&r.plain),
            r.plain[2].to_degrees(),
            norm2(&r.slip_aware),
            r.slip_aware[2].to_degrees()
        ));
    }
    let length: f64 = rows.iter().map(|r| r.path_length_m).sum();
    let sum = |f: &dyn Fn(&DriveValidation) -> f64| rows.iter().map(f).sum::<f64>();
    s.push_str(&format!(
        "total {:.1} m: position error RMS {:.3} m → {:.3} m, sum {:.3} m → {:.3} m ({:.2} % → {:.2} % of the distance)\n",
        length,
        rms_position(rows.iter().map(|r| r.plain)),
        rms_position(rows.iter().map(|r| r.slip_aware)),
        sum(&|r| norm2(&r.plain)),
        sum(&|r| norm2(&r.slip_aware)),
        100.0 * sum(&|r| norm2(&r.plain)) / length.max(1e-9),
        100.0 * sum(&|r| norm2(&r.slip_aware)) / length.max(1e-9),
    ));
    s
}

/// The `validate --json` object.
pub fn validation_json(rows: &[DriveValidation]) -> Value {
    json!({
        "drives": rows.iter().map(|r| json!({
            "name": r.name,
            "path_length_m": r.path_length_m,
            "plain": r.plain,
            "slip_aware": r.slip_aware,
            "plain_position_error_m": norm2(&r.plain),
            "slip_aware_position_error_m": norm2(&r.slip_aware),
        })).collect::<Vec<_>>(),
        "rms_position_error_plain_m": rms_position(rows.iter().map(|r| r.plain)),
        "rms_position_error_slip_aware_m": rms_position(rows.iter().map(|r| r.slip_aware)),
    })
}
