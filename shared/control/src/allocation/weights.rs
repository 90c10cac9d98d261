//! Input weighting Q_f of the allocation problems (3.4), (3.8), (3.12):
//! force weighting Q_f^f = I or power weighting Q_f^v = diag(v_w,i²)
//! (Exp. 3.1), plus a regulariser.

use super::config::ForceWeighting;
use nalgebra::Vector4;

/// Diagonal of Q_f for the measured wheel speeds `wheel_speed` (ω_w,i, rad/s).
///
/// Power weighting: Q_f^v = diag(v_w,i²) + ε I with v_w,i = r_w ω_w,i (2.5).
/// A slipping wheel turns faster for the same body motion, so its force
/// becomes expensive and is moved to the wheels that grip (Exp. 3.1); ε keeps
/// the weight positive for wheels at rest.
pub fn input_weight(
    weighting: ForceWeighting,
    wheel_speed: &[f64; 4],
    wheel_radius: f64,
    regularizer: f64,
) -> Vector4<f64> {
    match weighting {
        ForceWeighting::Force => Vector4::repeat(1.0),
        ForceWeighting::Power => Vector4::from_fn(|i, _| {
            let v = wheel_radius * wheel_speed[i];
            v * v + regularizer
        }),
    }
}

/// Power-based norm ‖f_w‖_v² = ½ f_wᵀ Q_f^v f_w of Exp. 3.1 (without ε), W·m/s
/// (N² m²/s²): the quantity Fig. 3.1 f) compares.
pub fn power_norm(force: &[f64; 4], wheel_speed: &[f64; 4], wheel_radius: f64) -> f64 {
    force
        .iter()
        .zip(wheel_speed)
        .map(|(f, w)| {
            let v = wheel_radius * w;
            0.5 * v * v * f * f
        })
        .sum()
}

/// Computed wheel power P_w = v_wᵀ f_w, W (Exp. 3.2).
pub fn wheel_power(force: &[f64; 4], wheel_speed: &[f64; 4], wheel_radius: f64) -> f64 {
    force
        .iter()
        .zip(wheel_speed)
        .map(|(f, w)| wheel_radius * w * f)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn power_weight_is_the_squared_wheel_speed_plus_epsilon() {
        let w = input_weight(ForceWeighting::Power, &[1.0, -2.0, 0.0, 3.0], 0.1, 1e-4);
        let expected = [0.01 + 1e-4, 0.04 + 1e-4, 1e-4, 0.09 + 1e-4];
        for i in 0..4 {
            assert!((w[i] - expected[i]).abs() < 1e-15);
        }
        let f = input_weight(ForceWeighting::Force, &[1.0, -2.0, 0.0, 3.0], 0.1, 1e-4);
        assert_eq!(f, Vector4::repeat(1.0));
    }

    #[test]
    fn power_norm_and_power_by_hand() {
        let f = [10.0, -5.0, 0.0, 2.0];
        let w = [1.0, 2.0, 3.0, -4.0];
        // v = (0.1, 0.2, 0.3, −0.4)
        assert!((power_norm(&f, &w, 0.1) - 0.5 * (1.0 + 1.0 + 0.0 + 0.64)).abs() < 1e-12);
        assert!((wheel_power(&f, &w, 0.1) - (1.0 - 1.0 + 0.0 - 0.8)).abs() < 1e-12);
    }
}
