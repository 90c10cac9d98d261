//! Metrics of the platform torque interface (§3.1.2, Exp. 3.1 and 3.2) from
//! a recording: the commanded wheel forces f_w = τ_w / r_w (`wheel_cmd` in
//! torque mode), the measured wheel speeds and steering (`platform_state`)
//! and the commanded body wrench (`platform_wrench`).
//!
//! * power norm ‖f_w‖²_v = ½ f_wᵀ Q_f^v f_w with Q_f^v = diag(v_w,i²) (Fig. 3.1 f);
//! * force error F̃_x = F_x,des − Σ f_w,i cos φ_i (Fig. 3.2 c);
//! * wheel power P_w = v_wᵀ f_w and energy E_w = ∫ P_w dt (Fig. 3.2 e, f);
//! * the share of the force carried by the rear wheels 3 and 4.

use etna_contracts::drive_mode;
use etna_model::PlatformModel;
use etna_telemetry::mcap_reader::Recording;
use etna_telemetry::plots::plot_time_series;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Time series of the torque interface, one entry per torque-mode command.
#[derive(Debug, Clone, Default)]
pub struct AllocationSeries {
    /// t, s.
    pub t: Vec<f64>,
    /// Commanded wheel forces f_w, N.
    pub force: Vec<[f64; 4]>,
    /// Measured wheel surface speeds v_w = r_w ω_w, m/s.
    pub wheel_velocity: Vec<[f64; 4]>,
    /// F_x,des of the commanded body wrench, N (NaN for a reduced wrench).
    pub fx_desired: Vec<f64>,
    /// Realised F_x = Σ f_w,i cos φ_i, N.
    pub fx: Vec<f64>,
    /// P_w = v_wᵀ f_w, W.
    pub power: Vec<f64>,
    /// ½ f_wᵀ diag(v_w²) f_w.
    pub power_norm: Vec<f64>,
}

/// Summary of an [`AllocationSeries`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AllocationMetrics {
    /// Torque-mode commands evaluated.
    pub samples: u64,
    /// Mean of ½ f_wᵀ Q_f^v f_w over the run.
    pub mean_power_norm: f64,
    /// Largest power norm.
    pub max_power_norm: f64,
    /// E_w = ∫ P_w dt, J.
    pub wheel_energy_j: f64,
    /// ∫ max(P_w, 0) dt: energy drawn by the wheels, J.
    pub wheel_energy_drawn_j: f64,
    /// RMS of F̃_x = F_x,des − F_x, N (body wrench commands only).
    pub rms_force_error_x_n: f64,
    /// Largest |F̃_x|, N.
    pub max_force_error_x_n: f64,
    /// Largest |F_x,des|, N.
    pub max_force_desired_x_n: f64,
    /// Σ|f_3| + |f_4| over Σ|f_i|: the rear wheels' share of the force.
    pub rear_force_share: f64,
    /// The same share over the samples where the rear wheels spin more than
    /// 3 % faster than the front wheels while driving (rear wheels slipping).
    pub rear_force_share_rear_slipping: f64,
    /// Samples with the rear wheels slipping.
    pub rear_slipping_samples: u64,
}

fn json(payload: &[u8], what: &str) -> Result<serde_json::Value, String> {
    serde_json::from_slice(payload).map_err(|e| format!("{what} message is not JSON: {e}"))
}

fn array4(v: &serde_json::Value, key: &str) -> Option<[f64; 4]> {
    let a = v.get(key)?.as_array()?;
    let mut out = [0.0; 4];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64()?;
    }
    (a.len() == 4).then_some(out)
}

fn tick(v: &serde_json::Value) -> Option<u64> {
    v.pointer("/header/tick")?.as_u64()
}

/// The series of a recording, `None` if it has no torque-mode wheel command.
pub fn series(
    recording: &Recording,
    platform: &PlatformModel,
) -> Result<Option<AllocationSeries>, String> {
    let r = platform.wheel_radius;
    let mut states = BTreeMap::new();
    for m in recording.on_topic("etna/hal/platform_state") {
        let v = json(&m.payload, "platform_state")?;
        if let (Some(k), Some(speed), Some(steer)) = (
            tick(&v),
            array4(&v, "wheel_speed"),
            array4(&v, "steering_angle"),
        ) {
            states.insert(k, (speed, steer));
        }
    }
    let mut wrenches = BTreeMap::new();
    for m in recording.on_topic("etna/rtc/platform_wrench") {
        let v = json(&m.payload, "platform_wrench")?;
        let kind = v.get("kind").and_then(|k| k.as_u64()).unwrap_or(0);
        let fx = v.pointer("/wrench/0").and_then(|x| x.as_f64());
        if let (Some(k), Some(fx)) = (tick(&v), fx) {
            wrenches.insert(k, if kind == 0 { fx } else { f64::NAN });
        }
    }
    let mut s = AllocationSeries::default();
    for m in recording.on_topic("etna/hal/wheel_cmd") {
        let v = json(&m.payload, "wheel_cmd")?;
        let mode = v.get("mode").and_then(|x| x.as_u64()).unwrap_or(0);
        let (Some(k), Some(torque)) = (tick(&v), array4(&v, "torque")) else {
            continue;
        };
        if mode != u64::from(drive_mode::TORQUE) {
            continue;
        }
        let Some((speed, steer)) = states.get(&k) else {
            continue;
        };
        // The command of tick k answers the wrench published before k.
        let fx_des = wrenches
            .range(..k)
            .next_back()
            .map_or(f64::NAN, |(_, f)| *f);
        let force = torque.map(|t| t / r);
        let vw = speed.map(|w| w * r);
        let fx: f64 = (0..4).map(|i| force[i] * steer[i].cos()).sum();
        let power: f64 = (0..4).map(|i| vw[i] * force[i]).sum();
        let norm: f64 = 0.5
            * (0..4)
                .map(|i| vw[i] * vw[i] * force[i] * force[i])
                .sum::<f64>();
        s.t.push(etna_contracts::seconds_from_ticks(k));
        s.force.push(force);
        s.wheel_velocity.push(vw);
        s.fx_desired.push(fx_des);
        s.fx.push(fx);
        s.power.push(power);
        s.power_norm.push(norm);
    }
    Ok((!s.t.is_empty()).then_some(s))
}

impl AllocationSeries {
    /// The summary metrics.
    pub fn metrics(&self) -> AllocationMetrics {
        let n = self.t.len();
        let dt = etna_contracts::TICK_S;
        let mean = |v: &[f64]| {
            if v.is_empty() {
                0.0
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let errors: Vec<f64> = self
            .fx_desired
            .iter()
            .zip(&self.fx)
            .filter(|(d, _)| d.is_finite())
            .map(|(d, f)| d - f)
            .collect();
        let (mut rear, mut all) = (0.0, 0.0);
        let (mut rear_slip, mut all_slip, mut slipping) = (0.0, 0.0, 0u64);
        for (f, v) in self.force.iter().zip(&self.wheel_velocity) {
            let r = f[2].abs() + f[3].abs();
            let a = f.iter().map(|x| x.abs()).sum::<f64>();
            rear += r;
            all += a;
            let front_speed = v[0].abs().max(v[1].abs());
            let rear_speed = v[2].abs().min(v[3].abs());
            // Driving (power into the ground), rear faster than front.
            let driving = (0..4).map(|i| f[i] * v[i]).sum::<f64>() > 0.0;
            if driving && front_speed > 0.01 && rear_speed > 1.03 * front_speed {
                rear_slip += r;
                all_slip += a;
                slipping += 1;
            }
        }
        AllocationMetrics {
            samples: n as u64,
            mean_power_norm: mean(&self.power_norm),
            max_power_norm: self.power_norm.iter().copied().fold(0.0, f64::max),
            wheel_energy_j: self.power.iter().sum::<f64>() * dt,
            wheel_energy_drawn_j: self.power.iter().map(|p| p.max(0.0)).sum::<f64>() * dt,
            rms_force_error_x_n: mean(&errors.iter().map(|e| e * e).collect::<Vec<_>>()).sqrt(),
            max_force_error_x_n: errors.iter().map(|e| e.abs()).fold(0.0, f64::max),
            max_force_desired_x_n: self
                .fx_desired
                .iter()
                .filter(|d| d.is_finite())
                .map(|d| d.abs())
                .fold(0.0, f64::max),
            rear_force_share: if all > 0.0 { rear / all } else { 0.0 },
            rear_force_share_rear_slipping: if all_slip > 0.0 {
                rear_slip / all_slip
            } else {
                0.0
            },
            rear_slipping_samples: slipping,
        }
    }

    /// Running energy E_w(t) = ∫₀ᵗ P_w dτ, J.
    pub fn energy(&self) -> Vec<(f64, f64)> {
        let mut e = 0.0;
        self.t
            .iter()
            .zip(&self.power)
            .map(|(t, p)| {
                e += p * etna_contracts::TICK_S;
                (*t, e)
            })
            .collect()
    }

    /// Writes the plots of Fig. 3.1/3.2 for one run into `out_dir`.
    pub fn plot(&self, out_dir: &Path) -> Result<(), String> {
        let pick = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
            (0..self.t.len())
                .step_by(10)
                .map(|k| (self.t[k], f(k)))
                .collect()
        };
        let forces: Vec<Vec<(f64, f64)>> = (0..4).map(|i| pick(&|k| self.force[k][i])).collect();
        let speeds: Vec<Vec<(f64, f64)>> = (0..4)
            .map(|i| pick(&|k| self.wheel_velocity[k][i]))
            .collect();
        let names = ["wheel 1", "wheel 2", "wheel 3", "wheel 4"];
        let series = |v: &[Vec<(f64, f64)>]| -> Vec<(String, Vec<(f64, f64)>)> {
            names
                .iter()
                .zip(v)
                .map(|(n, s)| (n.to_string(), s.clone()))
                .collect()
        };
        let draw = |file: &str, s: &[(String, Vec<(f64, f64)>)], title: &str, unit: &str| {
            let refs: Vec<(&str, &[(f64, f64)])> =
                s.iter().map(|(n, p)| (n.as_str(), p.as_slice())).collect();
            plot_time_series(out_dir.join(file), &refs, title, unit).map_err(|e| e.to_string())
        };
        draw(
            "wheel_forces.png",
            &series(&forces),
            "Commanded wheel forces f_w",
            "force [N]",
        )?;
        draw(
            "wheel_velocities.png",
            &series(&speeds),
            "Measured wheel velocities v_w",
            "velocity [m/s]",
        )?;
        let fx_des = pick(&|k| self.fx_desired[k]);
        let fx = pick(&|k| self.fx[k]);
        let err = pick(&|k| self.fx_desired[k] - self.fx[k]);
        draw(
            "force_x.png",
            &[
                ("F_x,des".into(), fx_des),
                ("F_x = Σ f_i cos φ_i".into(), fx),
                ("F̃_x".into(), err),
            ],
            "Commanded and realised force in x",
            "force [N]",
        )?;
        draw(
            "wheel_power.png",
            &[
                ("P_w".into(), pick(&|k| self.power[k])),
                ("½ f_wᵀ Q_f^v f_w".into(), pick(&|k| self.power_norm[k])),
            ],
            "Wheel power and power norm",
            "power [W]",
        )?;
        draw(
            "wheel_energy.png",
            &[("E_w".into(), self.energy())],
            "Wheel energy E_w = ∫ P_w dt",
            "energy [J]",
        )?;
        Ok(())
    }
}

/// Computes the allocation metrics of `recording` and, for a run in torque
/// mode, writes `allocation_metrics.json`, the plots, and adds them as
/// `allocation` to the `metrics.json` in `out_dir`.
pub fn write(
    recording: &Recording,
    platform: &PlatformModel,
    out_dir: &Path,
) -> Result<Option<AllocationMetrics>, String> {
    let Some(s) = series(recording, platform)? else {
        return Ok(None);
    };
    let m = s.metrics();
    s.plot(out_dir)?;
    let value = serde_json::to_value(m).map_err(|e| e.to_string())?;
    crate::metrics_file::write_metrics_block(out_dir, "allocation", &value)?;
    Ok(Some(m))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_of_a_hand_made_series() {
        let s = AllocationSeries {
            t: vec![0.0, 0.001],
            force: vec![[10.0, 10.0, 0.0, 0.0], [10.0, 10.0, 10.0, 10.0]],
            wheel_velocity: vec![[0.1, 0.1, 0.0, 0.0], [0.1, 0.1, 0.3, 0.3]],
            fx_desired: vec![20.0, 50.0],
            fx: vec![20.0, 40.0],
            power: vec![2.0, 8.0],
            power_norm: vec![1.0, 10.0],
        };
        let m = s.metrics();
        assert_eq!(m.samples, 2);
        assert!((m.mean_power_norm - 5.5).abs() < 1e-12);
        assert!((m.wheel_energy_j - 0.01).abs() < 1e-12);
        assert!((m.max_force_error_x_n - 10.0).abs() < 1e-12);
        assert!((m.rms_force_error_x_n - 50f64.sqrt()).abs() < 1e-12);
        assert!((m.rear_force_share - 20.0 / 60.0).abs() < 1e-12);
        // Second sample: rear wheels at 0.3 m/s against 0.1 m/s in front, driving.
        assert_eq!(m.rear_slipping_samples, 1);
        assert!((m.rear_force_share_rear_slipping - 0.5).abs() < 1e-12);
        assert_eq!(s.energy().last().unwrap().1, 0.01);
    }
}
