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

/// The error at `key` inside `[estimator.<table>]` (its own header), else
/// where [`Section::error_at`] finds the key.
fn in_table(section: &Section, table: &str, key: &str, reason: String) -> String {
    let header = format!("[estimator.{table}]");
    let lines: Vec<&str> = section.text().lines().collect();
    let line = (!table.is_empty())
        .then(|| lines.iter().position(|l| l.trim() == header))
        .flatten()
        .and_then(|h| {
            let end = (h + 1..lines.len())
                .find(|&i| lines[i].trim_start().starts_with('['))
                .unwrap_or(lines.len());
            etna_config::find_key_line(&lines[h + 1..end].join("\n"), key).map(|l| l + h + 1)
        });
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
