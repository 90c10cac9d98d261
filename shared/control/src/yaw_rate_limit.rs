//! The yaw-rate limit of the low-level platform velocity controller
//! (§2.1.4): the steering and wheel loops clip the commanded ω of
//! v_plf,cmd to ±1 rad/s before Eq. (2.5)–(2.8), keeping v_x and v_y —
//! the limit the Strange Eight hits in Exp. 4.2 (Fig. 4.13). Both loops
//! apply the same clip, so the steering and the wheel speeds stay consistent.

use etna_model::platform::velocity_kinematics::BodyVelocity;

/// |ω| of the platform velocity command ≤ this, rad/s (Exp. 4.2, Fig. 4.13).
pub const MAX_YAW_RATE: f64 = 1.0;

/// v_plf,cmd with ω clipped to ±[`MAX_YAW_RATE`]; v_x, v_y unchanged
/// (a non-finite ω stays non-finite, for the loops to refuse).
pub fn limit_yaw_rate(v: &BodyVelocity) -> BodyVelocity {
    let omega = if v[2].is_finite() {
        v[2].clamp(-MAX_YAW_RATE, MAX_YAW_RATE)
    } else {
        v[2]
    };
    [v[0], v[1], omega]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_only_the_yaw_rate() {
        assert_eq!(limit_yaw_rate(&[0.3, 0.0, -1.4]), [0.3, 0.0, -1.0]);
        assert_eq!(limit_yaw_rate(&[0.3, 0.1, 1.2]), [0.3, 0.1, 1.0]);
        assert_eq!(limit_yaw_rate(&[0.3, 0.0, 0.5]), [0.3, 0.0, 0.5]);
        assert!(limit_yaw_rate(&[0.3, 0.0, f64::NAN])[2].is_nan());
    }
}
