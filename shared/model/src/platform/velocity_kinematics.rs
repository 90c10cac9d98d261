//! Velocity kinematics of a platform with centred, independently steered
//! wheels, §2.2.1, Eq. (2.6)–(2.8) and (2.14)–(2.17).
//!
//! Sign convention (used by every function here and by the steering loop):
//! a steering angle φ_i is measured from the body x axis towards the body y
//! axis (counter-clockwise seen from above), φ_i = atan2(v_y,i, v_x,i) ∈ (−π, π],
//! and the wheel speed returned with it is the non-negative root of (2.8).
//! The "−" root of (2.8) is the same motion with the wheel turned by π and
//! rolling backwards; choosing between the two (steering range ±150°, least
//! travel) is the steering loop's job (`etna_control::steering`).
//!
//! All functions are pure and allocation-free.

use super::geometry::{PlatformModel, N_WHEELS};

/// Body velocity v_plf = (v_x, v_y, ω) in the body frame, Eq. (2.2): m/s, m/s, rad/s.
pub type BodyVelocity = [f64; 3];

/// Velocity of one wheel centre in the body frame, Eq. (2.6), m/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelVelocity {
    /// v_x,i = v_x − l_y,i ω.
    pub vx: f64,
    /// v_y,i = v_y + l_x,i ω.
    pub vy: f64,
}

impl WheelVelocity {
    /// |v_w,i|, the magnitude of (2.8).
    pub fn speed(&self) -> f64 {
        self.vx.hypot(self.vy)
    }
}

/// Steering angle and translational wheel speed of one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelSteering {
    /// φ_i ∈ (−π, π], rad. 0 when the wheel does not move (the direction is
    /// undefined there; callers decide by `speed` whether to hold a setpoint).
    pub angle: f64,
    /// v_w,i ≥ 0, m/s (positive root of (2.8) or (2.17)).
    pub speed: f64,
}

/// Wheel velocity components of every wheel, Eq. (2.6).
pub fn wheel_velocities(model: &PlatformModel, v_plf: &BodyVelocity) -> [WheelVelocity; N_WHEELS] {
    let [vx, vy, omega] = *v_plf;
    let mut out = [WheelVelocity { vx: 0.0, vy: 0.0 }; N_WHEELS];
    for (w, &[lx, ly]) in out.iter_mut().zip(model.wheel_positions.iter()) {
        w.vx = vx - ly * omega;
        w.vy = vy + lx * omega;
    }
    out
}

/// Steering angles (2.7) with the four-quadrant arctangent and wheel speeds
/// (2.8) (positive root) for a body velocity.
pub fn wheel_steering(model: &PlatformModel, v_plf: &BodyVelocity) -> [WheelSteering; N_WHEELS] {
    let mut out = [WheelSteering {
        angle: 0.0,
        speed: 0.0,
    }; N_WHEELS];
    for (o, w) in out.iter_mut().zip(wheel_velocities(model, v_plf).iter()) {
        // atan2(0, 0) = 0 in Rust: a standing wheel gets angle 0, never NaN.
        o.angle = w.vy.atan2(w.vx);
        o.speed = w.speed();
    }
    out
}

/// The kinematic steering parameters φ = (β, κ) and the tangential velocity ν of (2.14).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringParameters {
    /// Lateral driving angle β, rad.
    pub beta: f64,
    /// Path curvature κ, 1/m.
    pub kappa: f64,
    /// Tangential velocity ν, m/s (sign = travel direction along β).
    pub nu: f64,
}

/// The result of inverting (2.14), Eq. (2.15).
///
/// (β, κ, ν) cannot express a rotation on the spot (v_x = v_y = 0, ω ≠ 0):
/// κ = ω/ν would be infinite. That motion is valid (the ICR is the platform
/// centre) and is reported as [`MotionMode::PureRotation`]; its wheel
/// commands come from the body velocity directly ([`wheel_steering`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionMode {
    /// |(v_x, v_y)| above the threshold: (β, κ, ν) with ν > 0 and β = atan2(v_y, v_x).
    Translating(SteeringParameters),
    /// |(v_x, v_y)| below the threshold, |ω| above it: rotation about the centre.
    PureRotation {
        /// Yaw rate ω, rad/s.
        omega: f64,
    },
    /// Both below the threshold: no motion, steering undefined.
    Standstill,
}

/// Inverts (2.14) according to (2.15), choosing the positive root ν > 0
/// together with the four-quadrant β = atan2(v_y, v_x) ∈ (−π, π] (the pairing
/// the thesis prescribes after (3.85)). `threshold` (m/s for the translation,
/// rad/s for ω) decides the singular cases v_x = v_y = 0.
pub fn steering_parameters(v_plf: &BodyVelocity, threshold: f64) -> MotionMode {
    let [vx, vy, omega] = *v_plf;
    let nu = vx.hypot(vy);
    if nu > threshold {
        MotionMode::Translating(SteeringParameters {
            beta: vy.atan2(vx),
            kappa: omega / nu,
            nu,
        })
    } else if omega.abs() > threshold {
        MotionMode::PureRotation { omega }
    } else {
        MotionMode::Standstill
    }
}

/// Body velocity from (β, κ, ν), Eq. (2.14).
pub fn body_velocity(p: &SteeringParameters) -> BodyVelocity {
    [p.beta.cos() * p.nu, p.beta.sin() * p.nu, p.kappa * p.nu]
}

/// Steering angles (2.16) and wheel speeds (2.17) (positive root) from (β, κ, ν).
///
/// The factor ν is kept inside the arctangent of (2.16): for ν < 0 the wheels
/// point along the actual travel direction, exactly as (2.7) would give for
/// the body velocity (2.14). For ν = 0 the angles of ν = +0 are returned, so
/// the steering can be pre-positioned for a configuration before moving;
/// a wheel at the ICR (both terms of (2.16) zero) gets angle 0 and speed 0.
pub fn wheel_steering_from_parameters(
    model: &PlatformModel,
    p: &SteeringParameters,
) -> [WheelSteering; N_WHEELS] {
    let (sb, cb) = p.beta.sin_cos();
    let sign = if p.nu < 0.0 { -1.0 } else { 1.0 };
    let mut out = [WheelSteering {
        angle: 0.0,
        speed: 0.0,
    }; N_WHEELS];
    for (o, &[lx, ly]) in out.iter_mut().zip(model.wheel_positions.iter()) {
        let a = sb + lx * p.kappa;
        let b = cb - ly * p.kappa;
        o.angle = (sign * a).atan2(sign * b);
        o.speed = p.nu.abs() * a.hypot(b);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    fn model() -> PlatformModel {
        PlatformModel::lru()
    }

    #[test]
    fn wheel_velocity_components_match_hand_values() {
        // v = (0.2, 0.1, 0.5); FL at (0.35, 0.33): (0.2 − 0.165, 0.1 + 0.175).
        let w = wheel_velocities(&model(), &[0.2, 0.1, 0.5]);
        assert!((w[0].vx - 0.035).abs() < 1e-15);
        assert!((w[0].vy - 0.275).abs() < 1e-15);
        // RR at (−0.35, −0.33): (0.2 + 0.165, 0.1 − 0.175).
        assert!((w[3].vx - 0.365).abs() < 1e-15);
        assert!((w[3].vy + 0.075).abs() < 1e-15);
    }

    #[test]
    fn straight_driving_steers_all_wheels_along_the_velocity() {
        let s = wheel_steering(&model(), &[0.0, 0.3, 0.0]);
        for w in s {
            assert!((w.angle - FRAC_PI_2).abs() < 1e-15);
            assert!((w.speed - 0.3).abs() < 1e-15);
        }
        // Backwards: atan2 gives π, never −π, and the speed stays positive.
        for w in wheel_steering(&model(), &[-0.3, 0.0, 0.0]) {
            assert_eq!(w.angle, PI);
            assert!((w.speed - 0.3).abs() < 1e-15);
        }
    }

    #[test]
    fn rotation_on_the_spot_steers_wheels_tangentially() {
        // ω = 1: FL velocity (−0.33, 0.35), angle atan2(0.35, −0.33).
        let s = wheel_steering(&model(), &[0.0, 0.0, 1.0]);
        assert!((s[0].angle - 0.35f64.atan2(-0.33)).abs() < 1e-15);
        assert!((s[0].speed - 0.35f64.hypot(0.33)).abs() < 1e-15);
        // RR at (−0.35, −0.33): velocity (0.33, −0.35).
        assert!((s[3].angle - (-0.35f64).atan2(0.33)).abs() < 1e-15);
    }

    #[test]
    fn standing_wheel_gets_zero_angle_not_nan() {
        for w in wheel_steering(&model(), &[0.0, 0.0, 0.0]) {
            assert_eq!(w.angle, 0.0);
            assert_eq!(w.speed, 0.0);
        }
    }

    #[test]
    fn parameters_of_a_diagonal_arc() {
        match steering_parameters(&[0.3, 0.3, 0.2], 1e-6) {
            MotionMode::Translating(p) => {
                assert!((p.beta - FRAC_PI_4).abs() < 1e-15);
                assert!((p.nu - 0.3 * 2f64.sqrt()).abs() < 1e-15);
                assert!((p.kappa - 0.2 / (0.3 * 2f64.sqrt())).abs() < 1e-15);
            }
            other => panic!("expected translating, got {other:?}"),
        }
    }

    #[test]
    fn singular_cases_are_explicit() {
        assert_eq!(
            steering_parameters(&[0.0, 0.0, 0.4], 1e-6),
            MotionMode::PureRotation { omega: 0.4 }
        );
        assert_eq!(
            steering_parameters(&[1e-9, -1e-9, 1e-9], 1e-6),
            MotionMode::Standstill
        );
    }

    #[test]
    fn parameters_round_trip_away_from_the_singularity() {
        let cases = [
            [0.3, 0.0, 0.0],
            [-0.2, 0.1, 0.5],
            [0.05, -0.4, -1.0],
            [-0.3, -0.3, 0.3],
            [0.0, 0.2, -0.7],
        ];
        for v in cases {
            let MotionMode::Translating(p) = steering_parameters(&v, 1e-6) else {
                panic!("{v:?} must be translating");
            };
            let back = body_velocity(&p);
            for (a, b) in back.iter().zip(&v) {
                assert!((a - b).abs() < 1e-14, "{v:?} -> {back:?}");
            }
        }
        // β, κ, ν → v → β, κ, ν for ν > 0, β ∈ (−π, π].
        let p = SteeringParameters {
            beta: -2.5,
            kappa: 1.3,
            nu: 0.25,
        };
        let MotionMode::Translating(q) = steering_parameters(&body_velocity(&p), 1e-6) else {
            panic!()
        };
        assert!((q.beta - p.beta).abs() < 1e-14);
        assert!((q.kappa - p.kappa).abs() < 1e-13);
        assert!((q.nu - p.nu).abs() < 1e-15);
    }

    #[test]
    fn parameter_form_equals_body_velocity_form() {
        // (2.16)–(2.17) must agree with (2.7)–(2.8) applied to (2.14), also for ν < 0.
        let m = model();
        for p in [
            SteeringParameters {
                beta: 0.3,
                kappa: 0.8,
                nu: 0.3,
            },
            SteeringParameters {
                beta: -1.2,
                kappa: -2.0,
                nu: -0.2,
            },
            SteeringParameters {
                beta: 2.9,
                kappa: 0.0,
                nu: 0.1,
            },
        ] {
            let a = wheel_steering_from_parameters(&m, &p);
            let b = wheel_steering(&m, &body_velocity(&p));
            for i in 0..N_WHEELS {
                let d = crate::angle::wrap_angle(a[i].angle - b[i].angle);
                assert!(d.abs() < 1e-12, "wheel {i}: {:?} vs {:?}", a[i], b[i]);
                assert!((a[i].speed - b[i].speed).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn zero_nu_still_positions_the_steering() {
        let m = model();
        let p = SteeringParameters {
            beta: 0.0,
            kappa: 1.0,
            nu: 0.0,
        };
        let s = wheel_steering_from_parameters(&m, &p);
        // FL: atan2(0.35, 1 − 0.33).
        assert!((s[0].angle - 0.35f64.atan2(0.67)).abs() < 1e-15);
        assert_eq!(s[0].speed, 0.0);
    }
}
