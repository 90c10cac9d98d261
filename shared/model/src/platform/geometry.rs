//! The platform model: geometry and actuator limits of a platform with
//! `N_WHEELS` centred, independently steered wheels (§2.2.1, Table 2.2).

use etna_config::ConfigError;
use serde::Deserialize;
use std::path::Path;

/// Number of wheels of the LRU platform.
pub const N_WHEELS: usize = 4;

/// Actuator limits of the platform, Table 2.2 (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformLimits {
    /// |φ_i| ≤ this, rad (±150°).
    pub steering_angle: f64,
    /// |φ̇_i| ≤ this, rad/s (±80 °/s).
    pub steering_rate: f64,
    /// |ω_w,i| ≤ this, rad/s (±360 °/s).
    pub wheel_speed: f64,
    /// |τ_w,i| ≤ this, N m (±25 N m peak).
    pub wheel_torque: f64,
}

/// Immutable platform model, built once from TOML.
#[derive(Debug, Clone, PartialEq)]
pub struct PlatformModel {
    /// Steering-axis positions (l_x,i, l_y,i) in the body frame, m.
    pub wheel_positions: [[f64; 2]; N_WHEELS],
    /// Wheel radius r_w, m, Eq. (2.5).
    pub wheel_radius: f64,
    /// Platform mass, kg.
    pub mass: f64,
    /// Yaw inertia about the platform centre, kg m².
    pub yaw_inertia: f64,
    /// Actuator limits.
    pub limits: PlatformLimits,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LimitsFile {
    steering_angle_deg: f64,
    steering_rate_deg_s: f64,
    wheel_speed_deg_s: f64,
    wheel_torque_nm: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlatformFile {
    wheel_positions: [[f64; 2]; N_WHEELS],
    wheel_radius: f64,
    mass: f64,
    yaw_inertia: f64,
    limits: LimitsFile,
}

impl PlatformModel {
    /// The LRU defaults of `config/platform/lru.toml` (placeholder geometry,
    /// Table 2.2 limits).
    pub fn lru() -> Self {
        Self::from_toml_str(
            Path::new("<built-in lru>"),
            include_str!("../../../../config/platform/lru.toml"),
        )
        .expect("built-in platform description is valid")
    }

    /// Loads and validates a platform description.
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new(path, format!("cannot read file: {e}")))?;
        Self::from_toml_str(path, &text)
    }

    /// Parses and validates a platform description (`file` names it in errors).
    pub fn from_toml_str(file: &Path, text: &str) -> Result<Self, ConfigError> {
        let raw: PlatformFile = etna_config::parse_toml(file, text)?;
        let positive = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(ConfigError::at_key(
                    file,
                    text,
                    key,
                    format!("`{key}` must be finite and > 0, got {v}"),
                ))
            }
        };
        let model = Self {
            wheel_positions: raw.wheel_positions,
            wheel_radius: positive("wheel_radius", raw.wheel_radius)?,
            mass: positive("mass", raw.mass)?,
            yaw_inertia: positive("yaw_inertia", raw.yaw_inertia)?,
            limits: PlatformLimits {
                steering_angle: positive("steering_angle_deg", raw.limits.steering_angle_deg)?
                    .to_radians(),
                steering_rate: positive("steering_rate_deg_s", raw.limits.steering_rate_deg_s)?
                    .to_radians(),
                wheel_speed: positive("wheel_speed_deg_s", raw.limits.wheel_speed_deg_s)?
                    .to_radians(),
                wheel_torque: positive("wheel_torque_nm", raw.limits.wheel_torque_nm)?,
            },
        };
        if model.limits.steering_angle < std::f64::consts::FRAC_PI_2 {
            // Flip selection needs at least ±90° to reach every wheel direction.
            return Err(ConfigError::at_key(
                file,
                text,
                "steering_angle_deg",
                "`steering_angle_deg` must be ≥ 90 so that every driving direction is reachable",
            ));
        }
        for (i, p) in model.wheel_positions.iter().enumerate() {
            if !p.iter().all(|v| v.is_finite()) || p[0].hypot(p[1]) < 1e-3 {
                return Err(ConfigError::at_key(
                    file,
                    text,
                    "wheel_positions",
                    format!("`wheel_positions[{i}]` = {p:?} must be finite and away from the platform centre"),
                ));
            }
        }
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn built_in_lru_matches_table_2_2() {
        let m = PlatformModel::lru();
        assert!((m.limits.steering_rate - 80f64.to_radians()).abs() < 1e-12);
        assert!((m.limits.steering_angle - 150f64.to_radians()).abs() < 1e-12);
        assert!((m.limits.wheel_speed - 360f64.to_radians()).abs() < 1e-12);
        assert_eq!(m.limits.wheel_torque, 25.0);
        assert_eq!(m.mass, 42.0);
    }

    #[test]
    fn negative_radius_is_refused_with_its_line() {
        let text = include_str!("../../../../config/platform/lru.toml")
            .replace("wheel_radius = 0.1", "wheel_radius = -0.1");
        let err = PlatformModel::from_toml_str(Path::new("p.toml"), &text).unwrap_err();
        assert!(err.reason.contains("wheel_radius"), "{err}");
        assert!(err.line.is_some());
    }
}
