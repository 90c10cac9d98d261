//! `[estimator]` of a scenario: the pose EKF (Fig. 4.1) and the slip
//! estimation (§4.1), validated at the offending key's line.

use etna_estimation::ekf::{
    AbsolutePoseInputConfig, EkfConfig, ImuInputConfig, InitialStdConfig, ProcessNoiseConfig,
    VoInputConfig, WheelOdometryInputConfig,
};
use etna_estimation::slip_adaption::SlipAdaptionConfig;
use etna_scenario::{Scenario, Section};
use serde::Deserialize;

/// `[estimator]`: publication rate, slip-aware wheel odometry, and the
/// filter's sub-tables (`[estimator.process_noise]`, `.initial_std`, `.imu`,
/// `.wheel_odometry`, `.vo`, `.absolute_pose`, `.slip_adaption`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSection {
    /// Publication rate of the pose, status and slip samples, Hz (divides 1000).
    pub rate_hz: u32,
    /// p of Eq. (4.2) for the slip-aware wheel odometry (4.1); absent: plain
    /// wheel odometry. With `slip_adaption.enabled` the starting value.
    pub slip_params: Option<[f64; 6]>,
    /// robot_localization's `two_d_mode`.
    pub two_d_mode: bool,
    /// Process noise.
    pub process_noise: ProcessNoiseConfig,
    /// Uncertainty at the first fix.
    pub initial_std: InitialStdConfig,
    /// IMU input.
    pub imu: ImuInputConfig,
    /// Wheel-odometry input.
    pub wheel_odometry: WheelOdometryInputConfig,
    /// Visual-odometry input.
    pub vo: VoInputConfig,
    /// Absolute pose fixes after the first.
    pub absolute_pose: AbsolutePoseInputConfig,
    /// Online slip-parameter adaption.
    pub slip_adaption: SlipAdaptionConfig,
}

impl Default for EstimatorSection {
    fn default() -> Self {
        Self {
            rate_hz: 100,
            slip_params: None,
            two_d_mode: false,
            process_noise: ProcessNoiseConfig::default(),
            initial_std: InitialStdConfig::default(),
            imu: ImuInputConfig::default(),
            wheel_odometry: WheelOdometryInputConfig::default(),
            vo: VoInputConfig::default(),
            absolute_pose: AbsolutePoseInputConfig::default(),
            slip_adaption: SlipAdaptionConfig::default(),
        }
    }
}

impl EstimatorSection {
    /// The filter's configuration.
    pub fn ekf_config(&self) -> EkfConfig {
        EkfConfig {
            two_d_mode: self.two_d_mode,
            process_noise: self.process_noise,
            initial_std: self.initial_std,
            imu: self.imu.clone(),
            wheel_odometry: self.wheel_odometry.clone(),
            vo: self.vo.clone(),
            absolute_pose: self.absolute_pose.clone(),
        }
    }

    /// Parses and validates `[estimator]` of `s`; errors name file:line.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let section = s.section("estimator");
        let config: Self = section.parse().map_err(|e| e.to_string())?;
        if let Some(p) = &config.slip_params {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(section
                    .error_at(
                        "slip_params",
                        format!("[estimator] `slip_params` must be finite, got {p:?}"),
                    )
                    .to_string());
            }
        }
        let wo_rate = config.wheel_odometry.rate_hz;
        if !etna_contracts::rate_divides_tick_rate(wo_rate) {
            return Err(in_table(
                &section,
                "wheel_odometry",
                "rate_hz",
                format!(
                    "[estimator] `wheel_odometry.rate_hz` = {wo_rate} must divide the tick rate, {} Hz",
                    etna_contracts::TICK_RATE_HZ
                ),
            ));
        }
        if let Err(e) = config.ekf_config().validate() {
            return Err(in_table(
                &section,
                e.table,
                e.key,
                format!("[estimator] {e}"),
            ));
        }
        if let Err((key, reason)) = config.slip_adaption.validate() {
            return Err(in_table(
                &section,
                "slip_adaption",
                key,
                format!("[estimator] `slip_adaption.{key}`: {reason}"),
            ));
        }
        Ok(config)
    }
}

/// The error at `key` of the sub-table `table` of `[estimator]`: at its line
/// under `[estimator.<table>]` (at that header if the key is not written
/// there), or at `<table>.key = …` / `<table> = { … }` written in
/// `[estimator]` itself; else where [`Section::error_at`] finds the key. A
/// key such as `rate_hz`, which the section and its sub-tables share, would
/// otherwise be placed at the section's own.
fn in_table(section: &Section, table: &str, key: &str, reason: String) -> String {
    let lines: Vec<&str> = section.text().lines().collect();
    let line = (!table.is_empty())
        .then(|| own_table_line(&lines, table, key).or_else(|| dotted_line(&lines, table, key)))
        .flatten();
    match line {
        Some(line) => etna_config::ConfigError {
            file: section.file().to_path_buf(),
            line: Some(line),
            column: Some(1),
            reason,
        }
        .to_string(),
        None => section.error_at(key, reason).to_string(),
    }
}

/// The lines after the header `header` up to the next header: (index of the
/// header, the lines).
fn table_body<'a>(lines: &'a [&'a str], header: &str) -> Option<(usize, &'a [&'a str])> {
    let h = lines.iter().position(|l| l.trim() == header)?;
    let end = (h + 1..lines.len())
        .find(|&i| lines[i].trim_start().starts_with('['))
        .unwrap_or(lines.len());
    Some((h, &lines[h + 1..end]))
}

/// 1-based line of `key` under `[estimator.<table>]`, or of that header.
fn own_table_line(lines: &[&str], table: &str, key: &str) -> Option<usize> {
    let (h, body) = table_body(lines, &format!("[estimator.{table}]"))?;
    Some(etna_config::find_key_line(&body.join("\n"), key).map_or(h + 1, |l| l + h + 1))
}

/// 1-based line of `<table>.<key> = …`, or else of the inline table
/// `<table> = { … }`, in `[estimator]`.
fn dotted_line(lines: &[&str], table: &str, key: &str) -> Option<usize> {
    let (h, body) = table_body(lines, "[estimator]")?;
    let assigns = |l: &str, name: &str| {
        l.trim_start()
            .strip_prefix(name)
            .is_some_and(|rest| rest.trim_start().starts_with('='))
    };
    let dotted = format!("{table}.{key}");
    body.iter()
        .position(|l| assigns(l, &dotted))
        .or_else(|| body.iter().position(|l| assigns(l, table)))
        .map(|i| i + h + 2)
}
