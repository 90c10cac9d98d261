//! The kinematic stability condition (3.36) for the platform, solved
//! analytically, Eq. (3.83)–(3.85).

use super::config::PassivityTrackingConfig;
use super::reference_motion::ReferenceMotion;
use crate::parameter::wrap_angle;

/// Reference values (ν_ref, φ_ref = (β_ref, κ_ref)) and their rates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct KinematicReference {
    /// ν_ref, m/s, Eq. (3.83) with the positive sign.
    pub nu: f64,
    /// β_ref, rad, Eq. (3.85) (four-quadrant).
    pub beta: f64,
    /// κ_ref, 1/m, Eq. (3.84).
    pub kappa: f64,
    /// ν̇_ref along the measured motion, m/s².
    pub nu_dot: f64,
    /// β̇_ref, rad/s.
    pub beta_dot: f64,
    /// κ̇_ref, 1/(m s).
    pub kappa_dot: f64,
    /// Rover-frame errors (ᵇx̃, ᵇỹ, θ̃) of ξ − ξ_des.
    pub error_body: [f64; 3],
    /// The steering reference is held because |ν_ref| fell below the threshold.
    pub holding: bool,
    /// |ν_ref| was limited to the maximum reference speed.
    pub saturated: bool,
}

impl KinematicReference {
    /// v_plf,ref = Σ(φ_ref) ν_ref, the body velocity of the velocity-interface
    /// variant (3.54).
    pub fn body_velocity(&self) -> [f64; 3] {
        let (s, c) = self.beta.sin_cos();
        [c * self.nu, s * self.nu, self.kappa * self.nu]
    }
}

/// Solver of (3.83)–(3.85) with the steering hold near ν_ref → 0.
///
/// With u = R_z(θ)ᵀ ξ̇_des,xy − Ω_xy ᵇξ̃_xy and w = ω_des − Ω_θ θ̃, the
/// condition R_z Σ(φ_ref) ν_ref = ξ̇_des − Ω ξ̃ (rover-frame errors, as in
/// the thesis) gives ν_ref = |u|, β_ref = atan2(u_y, u_x), κ_ref = w/ν_ref.
/// The rates follow from u̇ and ẇ along the measured motion (θ̇ and the body
/// velocity): they are what v̇_ref and Ṡ in (3.35) need, and what the
/// steering loop receives as feed-forward.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicStability {
    omega: [f64; 3],
    min_speed: f64,
    max_speed: f64,
    held_beta: f64,
    held_kappa: f64,
}

impl KinematicStability {
    /// From validated gains.
    pub fn new(config: &PassivityTrackingConfig) -> Self {
        Self {
            omega: config.omega,
            min_speed: config.min_reference_speed,
            max_speed: config.max_reference_speed,
            held_beta: 0.0,
            held_kappa: 0.0,
        }
    }

    /// Sets the steering reference held while ν_ref is below the threshold
    /// (e.g. the measured (β, κ) at start).
    pub fn hold(&mut self, beta: f64, kappa: f64) {
        self.held_beta = beta;
        self.held_kappa = kappa;
    }

    /// Solves (3.83)–(3.85) at the pose ξ = (x, y, θ) with measured body
    /// velocity ᵇv = (v_x, v_y, ω) against the desired motion.
    pub fn solve(
        &mut self,
        pose: &[f64; 3],
        body_velocity: &[f64; 3],
        desired: &ReferenceMotion,
    ) -> KinematicReference {
        let [ox, oy, oth] = self.omega;
        let (st, ct) = pose[2].sin_cos();
        let rot_t = |v: [f64; 2]| [ct * v[0] + st * v[1], -st * v[0] + ct * v[1]];
        let e = rot_t([pose[0] - desired.pose[0], pose[1] - desired.pose[1]]);
        let e_theta = wrap_angle(pose[2] - desired.pose[2]);
        let a = rot_t([desired.velocity[0], desired.velocity[1]]);
        let a_dot_world = rot_t([desired.acceleration[0], desired.acceleration[1]]);
        let theta_dot = body_velocity[2];
        // u = Rᵀa − Ω ᵇe; d/dt Rᵀ = −θ̇ J Rᵀ with J = [[0, −1], [1, 0]].
        let u = [a[0] - ox * e[0], a[1] - oy * e[1]];
        let j = |z: [f64; 2]| [-z[1], z[0]];
        let ja = j(a);
        let je = j(e);
        // d/dt ᵇe = −θ̇ J ᵇe + ᵇv_xy − Rᵀ a.
        let e_dot = [
            -theta_dot * je[0] + body_velocity[0] - a[0],
            -theta_dot * je[1] + body_velocity[1] - a[1],
        ];
        let u_dot = [
            -theta_dot * ja[0] + a_dot_world[0] - ox * e_dot[0],
            -theta_dot * ja[1] + a_dot_world[1] - oy * e_dot[1],
        ];
        let w = desired.velocity[2] - oth * e_theta;
        let w_dot = desired.acceleration[2] - oth * (theta_dot - desired.velocity[2]);

        let norm = u[0].hypot(u[1]);
        let mut out = KinematicReference {
            error_body: [e[0], e[1], e_theta],
            ..KinematicReference::default()
        };
        if norm >= self.min_speed {
            out.nu = norm;
            out.beta = u[1].atan2(u[0]);
            out.kappa = w / norm;
            out.nu_dot = (u[0] * u_dot[0] + u[1] * u_dot[1]) / norm;
            out.beta_dot = (u[0] * u_dot[1] - u[1] * u_dot[0]) / (norm * norm);
            out.kappa_dot = (w_dot - out.kappa * out.nu_dot) / norm;
            self.held_beta = out.beta;
            self.held_kappa = out.kappa;
        } else {
            // β, κ are undefined at ν_ref = 0: keep the last steering and
            // move along it with the projection of u (may be negative).
            let (sb, cb) = self.held_beta.sin_cos();
            out.beta = self.held_beta;
            out.kappa = self.held_kappa;
            out.nu = u[0] * cb + u[1] * sb;
            out.nu_dot = u_dot[0] * cb + u_dot[1] * sb;
            out.holding = true;
        }
        if out.nu.abs() > self.max_speed {
            out.nu = self.max_speed.copysign(out.nu);
            out.nu_dot = 0.0;
            out.saturated = true;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn desired(pose: [f64; 3], velocity: [f64; 3]) -> ReferenceMotion {
        ReferenceMotion {
            pose,
            velocity,
            acceleration: [0.0; 3],
        }
    }

    /// R_z Σ(φ_ref) ν_ref must equal ξ̇_des − R_z Ω ᵇξ̃ (3.36) componentwise.
    #[test]
    fn solution_satisfies_the_kinematic_stability_condition() {
        let config = PassivityTrackingConfig {
            omega: [0.3, 0.2, 0.5],
            ..PassivityTrackingConfig::default()
        };
        let mut ks = KinematicStability::new(&config);
        let cases = [
            ([0.1, -0.05, 0.2], [0.0, 0.0, 0.1], [0.05, 0.02, 0.03]),
            ([1.0, 2.0, -2.5], [1.2, 1.9, -2.4], [-0.1, 0.2, -0.3]),
            ([0.0, 0.0, 3.0], [0.3, 0.0, -3.0], [0.2, -0.1, 0.0]),
        ];
        for (pose, des, vel) in cases {
            let d = desired(des, vel);
            let r = ks.solve(&pose, &[0.0; 3], &d);
            assert!(!r.holding && !r.saturated);
            assert!(r.nu > 0.0, "positive sign with atan2");
            let bv = r.body_velocity();
            let (s, c) = pose[2].sin_cos();
            let world = [c * bv[0] - s * bv[1], s * bv[0] + c * bv[1], bv[2]];
            let e = r.error_body;
            let omega_e_world = [
                c * config.omega[0] * e[0] - s * config.omega[1] * e[1],
                s * config.omega[0] * e[0] + c * config.omega[1] * e[1],
                config.omega[2] * e[2],
            ];
            for i in 0..3 {
                let rhs = vel[i] - omega_e_world[i];
                assert!(
                    (world[i] - rhs).abs() < 1e-12,
                    "row {i}: {} vs {rhs}",
                    world[i]
                );
            }
        }
    }

    /// The rates are the time derivatives along a motion (finite differences).
    #[test]
    fn rates_match_finite_differences_along_a_motion() {
        let config = PassivityTrackingConfig::default();
        let mut ks = KinematicStability::new(&config);
        // Robot moving with a constant body velocity; reference accelerating on a circle.
        let body = [0.08, 0.01, 0.05];
        let state = |t: f64| {
            let theta = 0.1 + body[2] * t;
            // Exact pose of a constant-twist motion from the origin.
            let (x, y) = if body[2].abs() > 1e-12 {
                let w = body[2];
                (
                    (body[0] * ((theta).sin() - 0.1f64.sin())
                        + body[1] * ((theta).cos() - 0.1f64.cos()))
                        / w,
                    (-body[0] * ((theta).cos() - 0.1f64.cos())
                        + body[1] * ((theta).sin() - 0.1f64.sin()))
                        / w,
                )
            } else {
                (0.0, 0.0)
            };
            [x, y, theta]
        };
        let reference = |t: f64| {
            let (radius, rate) = (2.0, 0.04 + 0.01 * t);
            let phase = 0.04 * t + 0.005 * t * t;
            let (s, c) = phase.sin_cos();
            ReferenceMotion {
                pose: [radius * s + 0.05, radius * (1.0 - c) - 0.03, phase + 0.02],
                velocity: [radius * c * rate, radius * s * rate, rate],
                acceleration: [
                    radius * (-s * rate * rate + c * 0.01),
                    radius * (c * rate * rate + s * 0.01),
                    0.01,
                ],
            }
        };
        let h = 1e-5;
        for k in 0..10 {
            let t = 0.5 + k as f64;
            let r0 = ks.solve(&state(t - h), &body, &reference(t - h));
            let r1 = ks.solve(&state(t + h), &body, &reference(t + h));
            let r = ks.solve(&state(t), &body, &reference(t));
            let fd = |a: f64, b: f64| (b - a) / (2.0 * h);
            assert!((r.nu_dot - fd(r0.nu, r1.nu)).abs() < 1e-6, "ν̇ at {t}");
            assert!((r.beta_dot - fd(r0.beta, r1.beta)).abs() < 1e-6, "β̇ at {t}");
            assert!(
                (r.kappa_dot - fd(r0.kappa, r1.kappa)).abs() < 1e-5,
                "κ̇ at {t}"
            );
        }
    }

    #[test]
    fn steering_is_held_near_zero_reference_speed_and_speed_is_limited() {
        let config = PassivityTrackingConfig::default();
        let mut ks = KinematicStability::new(&config);
        let moving = ks.solve(&[0.0; 3], &[0.0; 3], &desired([0.0; 3], [0.0, 0.1, 0.02]));
        assert!((moving.beta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let stopped = ks.solve(&[0.0; 3], &[0.0; 3], &desired([0.0; 3], [0.0, 0.001, 0.0]));
        assert!(stopped.holding);
        assert_eq!(stopped.beta, moving.beta);
        assert_eq!(stopped.kappa, moving.kappa);
        assert!((stopped.nu - 0.001).abs() < 1e-12);
        let fast = ks.solve(&[0.0; 3], &[0.0; 3], &desired([0.0; 3], [2.0, 0.0, 0.0]));
        assert!(fast.saturated && fast.nu == config.max_reference_speed);
    }
}
