//! The passivity-based tracking control law (3.35) for the platform
//! subsystem, with the storage function (3.40).

use super::config::PassivityTrackingConfig;
use super::kinematic_stability::{KinematicReference, KinematicStability};
use super::reduced_platform_dynamics::ReducedPlatformDynamics;
use super::reference_motion::ReferenceMotion;
use crate::parameter::InvalidParameter;
use etna_model::PlatformModel;

/// Slip speed below which the Coulomb part of τ_wgc is smoothed, m/s.
const WGC_SMOOTHING_SPEED: f64 = 0.005;

/// Measured platform state the controller needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackingFeedback {
    /// ξ = (x, y, θ), world frame.
    pub pose: [f64; 3],
    /// ᵇv_plf = (v_x, v_y, ω), body frame (wheel odometry, Eq. 2.9).
    pub body_velocity: [f64; 3],
}

/// Output of one step of (3.35).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PassivityTorqueOutput {
    /// ν_ref, φ_ref and rates: the steering reference and the velocity-mode command.
    pub reference: KinematicReference,
    /// Reduced platform wrench τ = τ^r_plf = Sᵀ τ_plf, N (the torque interface
    /// realises it with (3.12)–(3.14)).
    pub tau: f64,
    /// Measured ν (energy-metric projection on Σ(φ_ref)), m/s.
    pub nu: f64,
    /// Velocity error s = ν − ν_ref (3.37), m/s.
    pub s: f64,
    /// Damping H(q, φ_ref) = 2ζ √(SᵀKS m), N s/m.
    pub damping: f64,
    /// Reduced mass M(φ_ref), kg.
    pub mass: f64,
    /// The compensated wheel–ground term τ_wgc (3.33), N.
    pub wgc: f64,
    /// Storage function V_v (3.40), J.
    pub storage: f64,
}

/// Passivity-based tracking controller of the platform, Eq. (3.35)–(3.37)
/// with φ_ref from (3.83)–(3.85):
///
/// τ = M ν̇_ref + C ν_ref − τ_wgc − H s − Sᵀ K ξ̃.
///
/// Sᵀ K ξ̃ is evaluated with the rover-frame errors, Σ(φ_ref)ᵀ K ᵇξ̃, which
/// equals the world-frame R_z Σ form for isotropic gains (K_x = K_y); the
/// Lyapunov property of Proposition 1, V̇_v = −H s² − ᵇξ̃ᵀ K Ω ᵇξ̃ ≤ 0 in
/// free motion, then holds exactly.
#[derive(Debug, Clone, PartialEq)]
pub struct PlatformPassivityController {
    config: PassivityTrackingConfig,
    dynamics: ReducedPlatformDynamics,
    kinematics: KinematicStability,
}

impl PlatformPassivityController {
    /// From the platform model and gains (validated here).
    pub fn new(
        platform: &PlatformModel,
        config: &PassivityTrackingConfig,
    ) -> Result<Self, InvalidParameter> {
        config.validate()?;
        Ok(Self {
            config: *config,
            dynamics: ReducedPlatformDynamics::new(platform),
            kinematics: KinematicStability::new(config),
        })
    }

    /// The gains.
    pub fn config(&self) -> &PassivityTrackingConfig {
        &self.config
    }

    /// The reduced platform model used by the law.
    pub fn dynamics(&self) -> &ReducedPlatformDynamics {
        &self.dynamics
    }

    /// Steering held until ν_ref exceeds the threshold.
    pub fn hold_steering(&mut self, beta: f64, kappa: f64) {
        self.kinematics.hold(beta, kappa);
    }

    /// Nominal wheel–ground generalized force τ_wgc(ν) of (3.33): rolling
    /// resistance against the motion, N.
    pub fn wheel_ground_force(&self, nu: f64) -> f64 {
        -(self.config.rolling_resistance * (nu / WGC_SMOOTHING_SPEED).tanh()
            + self.config.viscous_resistance * nu)
    }

    /// H = 2ζ √(SᵀKS m) with SᵀKS = K_x cos²β + K_y sin²β + K_θ κ² (Exp. 3.6).
    pub fn damping(&self, beta: f64, kappa: f64) -> f64 {
        let [kx, ky, kt] = self.config.stiffness;
        let (s, c) = beta.sin_cos();
        let sks = kx * c * c + ky * s * s + kt * kappa * kappa;
        2.0 * self.config.damping_ratio * (sks * self.config.system_mass).sqrt()
    }

    /// Storage function (3.40): V_v = ½ M(φ_ref) s² + ½ ᵇξ̃ᵀ K ᵇξ̃.
    pub fn storage(&self, mass: f64, s: f64, error_body: &[f64; 3]) -> f64 {
        let k = self.config.stiffness;
        0.5 * mass * s * s
            + 0.5
                * (k[0] * error_body[0].powi(2)
                    + k[1] * error_body[1].powi(2)
                    + k[2] * error_body[2].powi(2))
    }

    /// One step of (3.35).
    pub fn step(
        &mut self,
        feedback: &TrackingFeedback,
        desired: &ReferenceMotion,
    ) -> PassivityTorqueOutput {
        let r = self
            .kinematics
            .solve(&feedback.pose, &feedback.body_velocity, desired);
        let mass = self.dynamics.mass_matrix(r.kappa);
        let coriolis = self.dynamics.coriolis(r.kappa, r.kappa_dot);
        let nu = self
            .dynamics
            .project_velocity(r.beta, r.kappa, &feedback.body_velocity);
        let s = nu - r.nu;
        let damping = self.damping(r.beta, r.kappa);
        let wgc = self.wheel_ground_force(nu);
        let [kx, ky, kt] = self.config.stiffness;
        let (sb, cb) = r.beta.sin_cos();
        let e = r.error_body;
        let stiffness_term = cb * kx * e[0] + sb * ky * e[1] + r.kappa * kt * e[2];
        let tau = mass * r.nu_dot + coriolis * r.nu - wgc - damping * s - stiffness_term;
        PassivityTorqueOutput {
            reference: r,
            tau,
            nu,
            s,
            damping,
            mass,
            wgc,
            storage: self.storage(mass, s, &e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{PlatformTrajectory, Sinusoid, SinusoidConfig};

    /// The ideal platform of Assumption 5 (φ ≡ φ_ref) with the nominal
    /// wheel–ground force of the controller's own model (τ_wgc exact):
    /// M(κ) ν̇ + C(κ, κ̇) ν = τ + τ_wgc(ν), ξ̇ = R_z Σ(φ) ν.
    struct IdealPlatform {
        pose: [f64; 3],
        nu: f64,
    }

    fn body_velocity(r: &KinematicReference, nu: f64) -> [f64; 3] {
        let (s, c) = r.beta.sin_cos();
        [c * nu, s * nu, r.kappa * nu]
    }

    /// Derivative of (x, y, θ, ν) under the closed loop at time t.
    fn closed_loop(
        ctrl: &mut PlatformPassivityController,
        desired: &ReferenceMotion,
        pose: [f64; 3],
        nu: f64,
    ) -> ([f64; 4], PassivityTorqueOutput) {
        // φ ≡ φ_ref: the measured body velocity is Σ(φ_ref) ν, which the
        // kinematic solution itself depends on; iterate to the fixed point.
        let mut bv = [nu, 0.0, 0.0];
        let mut out = ctrl.step(
            &TrackingFeedback {
                pose,
                body_velocity: bv,
            },
            desired,
        );
        for _ in 0..50 {
            let next = body_velocity(&out.reference, nu);
            let delta = (0..3).map(|i| (next[i] - bv[i]).abs()).fold(0.0, f64::max);
            bv = next;
            out = ctrl.step(
                &TrackingFeedback {
                    pose,
                    body_velocity: bv,
                },
                desired,
            );
            if delta < 1e-15 {
                break;
            }
        }
        let r = out.reference;
        let d = ctrl.dynamics();
        let nu_dot = (out.tau + ctrl.wheel_ground_force(nu)
            - d.coriolis(r.kappa, r.kappa_dot) * nu)
            / d.mass_matrix(r.kappa);
        let (st, ct) = pose[2].sin_cos();
        (
            [
                ct * bv[0] - st * bv[1],
                st * bv[0] + ct * bv[1],
                bv[2],
                nu_dot,
            ],
            out,
        )
    }

    /// Lyapunov check of Proposition 1: along a free-motion run on ideal
    /// ground with exact τ_wgc, V_v (3.40) never increases and its rate
    /// matches (3.42), V̇_v = −H s² − ᵇξ̃ᵀ K Ω ᵇξ̃.
    #[test]
    fn storage_function_never_increases_in_free_motion() {
        let platform = PlatformModel::lru();
        let config = PassivityTrackingConfig {
            rolling_resistance: 6.0,
            viscous_resistance: 4.0,
            ..PassivityTrackingConfig::default()
        };
        let mut ctrl = PlatformPassivityController::new(&platform, &config).unwrap();
        let traj = Sinusoid::new(&SinusoidConfig::default()).unwrap();
        let desired_at =
            |t: f64| ReferenceMotion::from_sampler(|t| Some(traj.sample(t)), t, 1e-4).unwrap();
        // From t = 1 s: the reference speed steps from 0 at t = 0, an
        // impulsive ν̇_des the discrete check cannot resolve.
        let mut t = 1.0;
        let d0 = desired_at(t);
        // Start off the trajectory: 8 cm behind, 5 cm to the side, 0.1 rad off, at rest.
        let mut plant = IdealPlatform {
            pose: [d0.pose[0] - 0.08, d0.pose[1] + 0.05, d0.pose[2] + 0.1],
            nu: 0.0,
        };
        let dt = 1e-3;
        let steps = 20_000;
        let (_, first) = closed_loop(&mut ctrl, &d0, plant.pose, plant.nu);
        let v_start = first.storage;
        let mut v_prev = v_start;
        let mut max_rate_error = 0.0f64;
        for _ in 0..steps {
            // Classical RK4 on (x, y, θ, ν).
            let state = [plant.pose[0], plant.pose[1], plant.pose[2], plant.nu];
            let eval = |ctrl: &mut PlatformPassivityController, t: f64, x: [f64; 4]| {
                closed_loop(ctrl, &desired_at(t), [x[0], x[1], x[2]], x[3])
            };
            let add = |x: [f64; 4], k: [f64; 4], h: f64| {
                [
                    x[0] + h * k[0],
                    x[1] + h * k[1],
                    x[2] + h * k[2],
                    x[3] + h * k[3],
                ]
            };
            let (k1, out) = eval(&mut ctrl, t, state);
            let (k2, _) = eval(&mut ctrl, t + dt / 2.0, add(state, k1, dt / 2.0));
            let (k3, _) = eval(&mut ctrl, t + dt / 2.0, add(state, k2, dt / 2.0));
            let (k4, _) = eval(&mut ctrl, t + dt, add(state, k3, dt));
            let mut next = state;
            for i in 0..4 {
                next[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
            plant.pose = [next[0], next[1], next[2]];
            plant.nu = next[3];
            t += dt;
            assert!(
                !out.reference.holding && !out.reference.saturated,
                "at t = {t}"
            );
            let (_, now) = eval(&mut ctrl, t, next);
            assert!(
                now.storage <= v_prev + 1e-12 * v_start,
                "V_v increased at t = {t}: {} -> {}",
                v_prev,
                now.storage
            );
            // (3.42) against the measured rate, midpoint of the step.
            let k = config.stiffness;
            let predicted = |o: &PassivityTorqueOutput| {
                let e = o.reference.error_body;
                -o.damping * o.s * o.s
                    - (k[0] * config.omega[0] * e[0] * e[0]
                        + k[1] * config.omega[1] * e[1] * e[1]
                        + k[2] * config.omega[2] * e[2] * e[2])
            };
            let rate = (now.storage - v_prev) / dt;
            let expected = 0.5 * (predicted(&out) + predicted(&now));
            max_rate_error = max_rate_error.max((rate - expected).abs() / v_start);
            v_prev = now.storage;
        }
        assert!(v_prev < 0.2 * v_start, "V_v decays: {v_start} -> {v_prev}");
        assert!(max_rate_error < 1e-4, "V̇ matches (3.42): {max_rate_error}");
        // The robot is on the trajectory after 20 s of free motion.
        let d = desired_at(t);
        let err = (plant.pose[0] - d.pose[0]).hypot(plant.pose[1] - d.pose[1]);
        assert!(err < 0.02, "tracking error {err}");
    }

    #[test]
    fn damping_follows_exp_3_6() {
        let ctrl = PlatformPassivityController::new(
            &PlatformModel::lru(),
            &PassivityTrackingConfig::default(),
        )
        .unwrap();
        // Straight driving: SᵀKS = K_x = 1500 N/m, H = 2·0.5·√(1500·42).
        assert!((ctrl.damping(0.0, 0.0) - (1500.0f64 * 42.0).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn invalid_gains_are_refused_by_key() {
        let bad = PassivityTrackingConfig {
            damping_ratio: -1.0,
            ..PassivityTrackingConfig::default()
        };
        let err = PlatformPassivityController::new(&PlatformModel::lru(), &bad).unwrap_err();
        assert_eq!(err.key, "damping_ratio");
    }
}
