//! `etna-deploy sweep SCENARIO… --out DIR`: runs scenarios that differ in
//! a gain, each in process into `DIR/<name>/`, and compares them in
//! `DIR/sweep.md` / `sweep.json`. For GTC runs it also plots the joint
//! RMSE against K_m / H_m (joint 1), as Fig. 3.24 b does for Exp. 3.9; for
//! whole-body tracking runs it tabulates the end-effector RMSE per task
//! coordinate, as Fig. 3.15 does for Exp. 3.7's two platform interfaces.

use crate::sim::{run_scenario, SimOptions};
use etna_control::arm_section::ArmSection;
use etna_control::gtc::{DampingGain, GtcConfig, Law, StiffnessGain};
use etna_telemetry::plots::plot_lines;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One run of a sweep.
#[derive(Debug, Clone, Serialize)]
pub struct SweepRow {
    /// Scenario name.
    pub name: String,
    /// The scenario file.
    pub scenario: PathBuf,
    /// K_m / H_m of joint 1, 1/s (GTC with a diagonal H_m only).
    pub km_over_hm: Option<f64>,
    /// Platform tracking RMSE (translation), m.
    pub platform_rmse_m: f64,
    /// Arm RMSE of ‖η̃‖, rad.
    pub arm_rmse_position_rad: Option<f64>,
    /// Arm RMSE of ‖η̃̇‖, rad/s.
    pub arm_rmse_velocity_rad_s: Option<f64>,
    /// Whole-body tracking: end-effector RMSE per task coordinate (m, m, m,
    /// deg, deg, deg), then of the translation (m) and rotation (deg) norms.
    pub ee_rmse: Option<([f64; 6], f64, f64)>,
}

/// K_m / H_m of joint 1 of a GTC configuration with a diagonal H_m, 1/s.
pub fn km_over_hm(g: &GtcConfig) -> Option<f64> {
    if g.law == Law::PdPlus {
        return None;
    }
    let DampingGain::Diagonal { values: h } = &g.damping else {
        return None;
    };
    let (h, omega) = (*h.first()?, *g.omega.first()?);
    Some(match &g.stiffness {
        None => 0.0,
        Some(StiffnessGain::Diagonal { values }) => values.first()? / h,
        Some(StiffnessGain::ScaledDamping { gamma }) => gamma * omega,
        Some(StiffnessGain::Effective { values }) => (values.first()? - h * omega) / h,
    })
}

/// Runs every scenario and writes the comparison into `out`.
pub fn sweep(scenarios: &[PathBuf], out: &Path) -> Result<Vec<SweepRow>, String> {
    if scenarios.is_empty() {
        return Err("give at least one scenario".into());
    }
    let mut rows = Vec::new();
    for path in scenarios {
        let s = etna_scenario::Scenario::load(path).map_err(|e| e.to_string())?;
        let arm: ArmSection = s.section("arm").parse().map_err(|e| e.to_string())?;
        let dir = out.join(&s.run.name);
        if rows.iter().any(|r: &SweepRow| r.name == s.run.name) {
            return Err(format!(
                "{}: a second scenario named {:?} would overwrite {}",
                path.display(),
                s.run.name,
                dir.display()
            ));
        }
        let r = run_scenario(&SimOptions {
            scenario: path.clone(),
            out_dir: dir.clone(),
            duration_s: None,
            trajectory: None,
        })
        .map_err(|e| format!("{}: {e}", path.display()))?;
        println!("{}: results in {}", s.run.name, dir.display());
        rows.push(SweepRow {
            name: s.run.name.clone(),
            scenario: path.clone(),
            km_over_hm: arm.gtc.as_ref().and_then(km_over_hm),
            platform_rmse_m: r.metrics.rmse_translation_m,
            arm_rmse_position_rad: r.arm.as_ref().map(|a| a.rmse_position_rad),
            arm_rmse_velocity_rad_s: r.arm.as_ref().map(|a| a.rmse_velocity_rad_s),
            ee_rmse: r.whole_body_tracking.as_ref().map(|w| {
                (
                    w.rmse_per_coordinate,
                    w.rmse_translation_m,
                    w.rmse_rotation_deg,
                )
            }),
        });
    }
    write(&rows, out)?;
    Ok(rows)
}

fn write(rows: &[SweepRow], out: &Path) -> Result<(), String> {
    let fmt = |v: Option<f64>, d: usize| v.map_or("–".to_string(), |v| format!("{v:.d$}"));
    let mut md = String::from(
        "| scenario | K_m / H_m (joint 1) [1/s] | platform RMSE [m] | arm RMSE ‖η̃‖ [rad] | arm RMSE ‖η̃̇‖ [rad/s] |\n|---|---|---|---|---|\n",
    );
    for r in rows {
        md += &format!(
            "| {} | {} | {:.4} | {} | {} |\n",
            r.name,
            fmt(r.km_over_hm, 1),
            r.platform_rmse_m,
            fmt(r.arm_rmse_position_rad, 5),
            fmt(r.arm_rmse_velocity_rad_s, 5)
        );
    }
    if rows.iter().any(|r| r.ee_rmse.is_some()) {
        md += "\nEnd-effector RMSE per coordinate (Fig. 3.15):\n\n| scenario | x̃ [cm] | ỹ [cm] | z̃ [cm] | ψ̃ [°] | θ̃ [°] | ϕ̃ [°] | translation [cm] | rotation [°] |\n|---|---|---|---|---|---|---|---|---|\n";
        for r in rows {
            if let Some((c, t, rot)) = r.ee_rmse {
                md += &format!(
                    "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
                    r.name,
                    c[0] * 100.0,
                    c[1] * 100.0,
                    c[2] * 100.0,
                    c[3],
                    c[4],
                    c[5],
                    t * 100.0,
                    rot
                );
            }
        }
    }
    std::fs::write(out.join("sweep.md"), md).map_err(|e| format!("sweep.md: {e}"))?;
    let json = serde_json::to_string_pretty(rows).map_err(|e| e.to_string())?;
    std::fs::write(out.join("sweep.json"), json + "\n").map_err(|e| format!("sweep.json: {e}"))?;
    let mut points: Vec<(f64, f64, f64)> = rows
        .iter()
        .filter_map(|r| {
            Some((
                r.km_over_hm?,
                r.arm_rmse_position_rad?,
                r.arm_rmse_velocity_rad_s?,
            ))
        })
        .collect();
    if points.len() >= 2 {
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let pos: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.1)).collect();
        let vel: Vec<(f64, f64)> = points.iter().map(|p| (p.0, p.2)).collect();
        plot_lines(
            out.join("arm_rmse_vs_km.png"),
            &[
                ("RMSE of the joint position error norm [rad]", &pos),
                ("RMSE of the joint velocity error norm [rad/s]", &vel),
            ],
            "Exp. 3.9: joint tracking RMSE against K_m (Fig. 3.24 b)",
            "K_m / H_m of joint 1 [1/s]",
            "RMSE",
        )
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn km_over_hm_of_each_stiffness_form() {
        let base = GtcConfig {
            damping: DampingGain::Diagonal {
                values: vec![5.0; 6],
            },
            ..GtcConfig::default()
        };
        let with = |k: Option<StiffnessGain>| GtcConfig {
            stiffness: k,
            ..base.clone()
        };
        assert_eq!(km_over_hm(&with(None)), Some(0.0));
        assert_eq!(
            km_over_hm(&with(Some(StiffnessGain::Diagonal {
                values: vec![50.0; 6]
            }))),
            Some(10.0)
        );
        assert_eq!(
            km_over_hm(&with(Some(StiffnessGain::ScaledDamping { gamma: 0.5 }))),
            Some(15.0)
        );
        // K_m = K_eff − H Ω: K_eff = 0 gives −Ω.
        assert_eq!(
            km_over_hm(&with(Some(StiffnessGain::Effective {
                values: vec![0.0; 6]
            }))),
            Some(-30.0)
        );
    }
}
