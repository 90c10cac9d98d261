//! Nonlinear tracking controller after Kanayama et al. [Kan+90], §4.2.1:
//! body-frame tracking errors (4.34) and the control law (4.44).

use crate::parameter::{non_negative, positive, InvalidParameter};
use crate::trajectory::Reference;
use serde::Deserialize;

/// Gains and output limits of the NLC.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NlcConfig {
    /// k_x, 1/s. Default 0.045 (§4.2.2).
    pub k_x: f64,
    /// k_y, 1/m². Default 3.529 (§4.2.2).
    pub k_y: f64,
    /// k_θ. Default 1.258 (§4.2.2, given there in 1/m).
    pub k_theta: f64,
    /// Multiply the heading term by v_x,des, ω = ω_des − v_x,des (k_y ỹ + k_θ sin θ̃),
    /// as in [Kan+90] and as the unit 1/m of k_θ in §4.2.2 suggests. Default
    /// false: Eq. (4.44) as printed, k_θ sin θ̃ in rad/s.
    pub heading_gain_scales_with_speed: bool,
    /// |v_x,nlc| ≤ this, m/s. Default 0.6 (twice the §4.2.2 driving speed,
    /// within the 0.628 m/s the wheel speed limit allows for straight driving).
    pub max_v_x: f64,
    /// |ω_nlc| ≤ this, rad/s. Default 1.0 (the low-level yaw rate limit, Exp. 4.2).
    pub max_omega: f64,
}

impl Default for NlcConfig {
    fn default() -> Self {
        Self {
            k_x: 0.045,
            k_y: 3.529,
            k_theta: 1.258,
            heading_gain_scales_with_speed: false,
            max_v_x: 0.6,
            max_omega: 1.0,
        }
    }
}

impl NlcConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        non_negative("k_x", self.k_x)?;
        non_negative("k_y", self.k_y)?;
        non_negative("k_theta", self.k_theta)?;
        positive("max_v_x", self.max_v_x)?;
        positive("max_omega", self.max_omega)?;
        Ok(())
    }
}

/// Output of one NLC step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NlcOutput {
    /// u_nlc = (v_x,nlc, ω_nlc) after the output limits, m/s, rad/s, Eq. (4.44).
    pub u: [f64; 2],
    /// ᵇξ̃ = (ᵇx̃, ᵇỹ, θ̃), Eq. (4.34); θ̃ wrapped to (−π, π].
    pub error: [f64; 3],
    /// One of the output limits was active.
    pub saturated: bool,
}

/// Body-frame tracking error ᵇξ̃ of the pose ξ = (x, y, θ) w.r.t. the
/// reference, Eq. (4.34): the rotation by the *actual* heading θ.
pub fn body_frame_error(pose: &[f64; 3], reference: &Reference) -> [f64; 3] {
    let dx = pose[0] - reference.x;
    let dy = pose[1] - reference.y;
    let (s, c) = pose[2].sin_cos();
    let dtheta = crate::parameter::wrap_angle(pose[2] - reference.theta);
    [c * dx + s * dy, -s * dx + c * dy, dtheta]
}

/// The Kanayama tracking controller (stateless apart from its configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KanayamaNlc {
    config: NlcConfig,
}

impl KanayamaNlc {
    /// Builds the controller from a validated configuration.
    pub fn new(config: &NlcConfig) -> Result<Self, InvalidParameter> {
        config.validate()?;
        Ok(Self { config: *config })
    }

    /// The configuration in use.
    pub fn config(&self) -> &NlcConfig {
        &self.config
    }

    /// Control law (4.44) for the pose ξ and the reference (ξ_des, v_x,des, ω_des).
    /// The MPC correction of (4.45) is added by the caller.
    pub fn step(&self, pose: &[f64; 3], reference: &Reference) -> NlcOutput {
        let c = &self.config;
        let e = body_frame_error(pose, reference);
        let v_des = reference.v;
        let heading_gain = if c.heading_gain_scales_with_speed {
            c.k_theta * v_des
        } else {
            c.k_theta
        };
        let v = v_des * e[2].cos() - c.k_x * e[0];
        let w = reference.omega - c.k_y * v_des * e[1] - heading_gain * e[2].sin();
        let v_lim = v.clamp(-c.max_v_x, c.max_v_x);
        let w_lim = w.clamp(-c.max_omega, c.max_omega);
        NlcOutput {
            u: [v_lim, w_lim],
            error: e,
            saturated: v_lim != v || w_lim != w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{Circle, FigureEight, FigureEightConfig, PlatformTrajectory};

    fn reference(x: f64, y: f64, theta: f64, v: f64, omega: f64) -> Reference {
        Reference {
            t: 0.0,
            x,
            y,
            theta,
            v,
            omega,
        }
    }

    #[test]
    fn body_error_and_law_match_hand_values() {
        let nlc = KanayamaNlc::new(&NlcConfig::default()).unwrap();
        // Robot at (1, 2, π/2), reference at (1, 1.9, π/2 − 0.1), v = 0.3, ω = 0.2.
        let pose = [1.0, 2.0, std::f64::consts::FRAC_PI_2];
        let r = reference(1.0, 1.9, std::f64::consts::FRAC_PI_2 - 0.1, 0.3, 0.2);
        let out = nlc.step(&pose, &r);
        // Rotation by θ = 90°: (dx, dy) = (0, 0.1) → (ᵇx̃, ᵇỹ) = (0.1, 0).
        assert!((out.error[0] - 0.1).abs() < 1e-12);
        assert!(out.error[1].abs() < 1e-12);
        assert!((out.error[2] - 0.1).abs() < 1e-12);
        let v = 0.3 * 0.1f64.cos() - 0.045 * 0.1;
        let w = 0.2 - 1.258 * 0.1f64.sin();
        assert!((out.u[0] - v).abs() < 1e-12);
        assert!((out.u[1] - w).abs() < 1e-12);
        assert!(!out.saturated);
    }

    #[test]
    fn outputs_are_limited() {
        let nlc = KanayamaNlc::new(&NlcConfig::default()).unwrap();
        let out = nlc.step(&[0.0, -1.0, 0.0], &reference(0.0, 0.0, 0.0, 0.3, 0.0));
        // ω = −3.529 · 0.3 · (−1) = 1.06 > 1.
        assert_eq!(out.u[1], 1.0);
        assert!(out.saturated);
        let out = nlc.step(&[-20.0, 0.0, 0.0], &reference(0.0, 0.0, 0.0, 0.3, 0.0));
        assert_eq!(out.u[0], 0.6);
    }

    #[test]
    fn heading_error_is_wrapped() {
        let e = body_frame_error(&[0.0, 0.0, 3.1], &reference(0.0, 0.0, -3.1, 0.0, 0.0));
        assert!((e[2] - (6.2 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
    }

    /// Unicycle (4.33), integrated exactly over each 20 ms step (constant inputs).
    fn unicycle_step(pose: &mut [f64; 3], u: [f64; 2], dt: f64) {
        let [v, w] = u;
        let th = pose[2];
        if w.abs() < 1e-9 {
            pose[0] += v * dt * th.cos();
            pose[1] += v * dt * th.sin();
        } else {
            pose[0] += v / w * ((th + w * dt).sin() - th.sin());
            pose[1] -= v / w * ((th + w * dt).cos() - th.cos());
        }
        pose[2] += w * dt;
    }

    fn closed_loop(traj: &dyn PlatformTrajectory, start: [f64; 3], t_end: f64) -> (f64, f64) {
        let nlc = KanayamaNlc::new(&NlcConfig::default()).unwrap();
        let dt = 0.02;
        let mut pose = start;
        let mut max_after_20 = 0.0f64;
        let mut last = 0.0;
        let steps = (t_end / dt).round() as usize;
        for k in 0..steps {
            let r = traj.sample(k as f64 * dt);
            let out = nlc.step(&pose, &r);
            let err = out.error[0].hypot(out.error[1]);
            if k as f64 * dt >= 20.0 {
                max_after_20 = max_after_20.max(err);
            }
            last = err;
            unicycle_step(&mut pose, out.u, dt);
        }
        (max_after_20, last)
    }

    #[test]
    fn converges_to_a_circle_from_an_offset() {
        // Circle of radius 1.5 m at 0.3 m/s, robot 0.3 m outside and 0.3 rad off.
        let circle = Circle::new(1.5, 0.3, 2);
        let (_, last) = closed_loop(&circle, [0.0, -0.3, -0.3], circle.duration());
        assert!(last < 0.01, "final error {last}");
    }

    #[test]
    fn tracks_the_figure_eight_within_2_cm_after_20_s() {
        let eight = FigureEight::new(&FigureEightConfig::default()).unwrap();
        // Start 10 cm beside the reference with a 0.1 rad heading error.
        let (max_after_20, _) = closed_loop(&eight, [0.0, 0.1, 0.1], 60.0);
        assert!(max_after_20 <= 0.02, "max error after 20 s: {max_after_20}");
    }
}
