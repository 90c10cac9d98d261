//! Joint-space PD around a held position for the 6-DOF Jaco2 arm, with an
//! optional gravity torque feed-forward:
//! τ = g(η) + K (η_hold − η) − D η̇, clipped to the peak torques of Table 2.2.
//!
//! With g equal to the arm's gravity torque of (2.25), this is the classic
//! PD + gravity compensation regulator, whose closed loop is passive and
//! asymptotically stable for K, D > 0 (the energy ½ η̇ᵀ M η̇ + ½ η̃ᵀ K η̃
//! decreases by η̇ᵀ D η̇). It is the arm's "hold" controller until the
//! whole-body controllers of Chapter 3 take over.

use crate::parameter::{non_negative, positive, wrap_angle, InvalidParameter};
use serde::Deserialize;

/// Joints of the Jaco2 (j2n6).
pub const JACO2_JOINTS: usize = 6;

/// Gains and limits of the joint PD.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointPdConfig {
    /// K, N m/rad per joint. Default (60, 120, 60, 15, 15, 10): a 5° error
    /// asks for ≈ 10–20 % of each joint's peak torque, stiff enough to hold
    /// a pose against payload changes without saturating on small errors.
    pub stiffness: [f64; JACO2_JOINTS],
    /// D, N m s/rad per joint. Default (6, 12, 6, 1, 1, 0.6): ≈ 0.1 K, i.e.
    /// a 0.1 s damping time constant. The reflected rotor inertia of the
    /// Jaco2's harmonic drives dominates the link inertia at the wrist, so
    /// this is well damped without relying on the link inertias.
    pub damping: [f64; JACO2_JOINTS],
    /// |τ_i| ≤ this, N m. Default Table 2.2 peak torques (29, 55, 29, 15.7, 15.7, 15.7).
    pub torque_limit: [f64; JACO2_JOINTS],
    /// Continuous joints: the position error is wrapped to (−π, π]. Default:
    /// joints 1, 4, 5, 6 (Table 2.2: joints 2 and 3 are limited).
    pub continuous: [bool; JACO2_JOINTS],
}

impl Default for JointPdConfig {
    fn default() -> Self {
        Self {
            stiffness: [60.0, 120.0, 60.0, 15.0, 15.0, 10.0],
            damping: [6.0, 12.0, 6.0, 1.0, 1.0, 0.6],
            torque_limit: [29.0, 55.0, 29.0, 15.7, 15.7, 15.7],
            continuous: [true, false, false, true, true, true],
        }
    }
}

impl JointPdConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        for i in 0..JACO2_JOINTS {
            non_negative("stiffness", self.stiffness[i])?;
            non_negative("damping", self.damping[i])?;
            positive("torque_limit", self.torque_limit[i])?;
        }
        Ok(())
    }
}

/// Output of one PD step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointPdOutput {
    /// Commanded joint torques, N m, within the limits.
    pub torque: [f64; JACO2_JOINTS],
    /// Per joint: the torque limit was active.
    pub saturated: [bool; JACO2_JOINTS],
}

/// Joint PD regulator around a held position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointPd {
    config: JointPdConfig,
    hold: [f64; JACO2_JOINTS],
}

impl JointPd {
    /// A regulator holding `hold` (rad).
    pub fn new(
        config: &JointPdConfig,
        hold: &[f64; JACO2_JOINTS],
    ) -> Result<Self, InvalidParameter> {
        config.validate()?;
        Ok(Self {
            config: *config,
            hold: *hold,
        })
    }

    /// Moves the held position (e.g. to the measured one when taking over).
    pub fn set_hold(&mut self, hold: &[f64; JACO2_JOINTS]) {
        self.hold = *hold;
    }

    /// The held position, rad.
    pub fn hold(&self) -> &[f64; JACO2_JOINTS] {
        &self.hold
    }

    /// τ = g + K (η_hold − η) − D η̇, clipped. A non-finite input gives zero
    /// torque on that joint's PD term (gravity alone, if finite).
    pub fn step(
        &self,
        q: &[f64; JACO2_JOINTS],
        qd: &[f64; JACO2_JOINTS],
        gravity: Option<&[f64; JACO2_JOINTS]>,
    ) -> JointPdOutput {
        let c = &self.config;
        let mut out = JointPdOutput {
            torque: [0.0; JACO2_JOINTS],
            saturated: [false; JACO2_JOINTS],
        };
        for i in 0..JACO2_JOINTS {
            let raw = self.hold[i] - q[i];
            let e = if c.continuous[i] {
                wrap_angle(raw)
            } else {
                raw
            };
            let pd = c.stiffness[i] * e - c.damping[i] * qd[i];
            let g = gravity.map_or(0.0, |g| g[i]);
            let g = if g.is_finite() { g } else { 0.0 };
            let tau = if pd.is_finite() { g + pd } else { g };
            let lim = c.torque_limit[i];
            out.torque[i] = tau.clamp(-lim, lim);
            out.saturated[i] = tau.abs() > lim;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pd() -> JointPd {
        JointPd::new(&JointPdConfig::default(), &[0.0, 3.0, 3.0, 0.0, 0.0, 0.0]).unwrap()
    }

    #[test]
    fn torque_is_stiffness_times_error_minus_damping_plus_gravity() {
        let p = pd();
        let q = [0.01, 3.02, 2.95, 0.0, 0.1, -0.05];
        let qd = [0.0, 0.1, 0.0, 0.2, 0.0, 0.0];
        let g = [0.0, 19.055753, -6.918439, -1.184096, 1.019035, 0.0];
        let out = p.step(&q, &qd, Some(&g));
        let expected = [
            -60.0 * 0.01,
            19.055753 + 120.0 * (-0.02) - 12.0 * 0.1,
            -6.918439 + 60.0 * 0.05,
            -1.184096 - 1.0 * 0.2,
            1.019035 - 15.0 * 0.1,
            10.0 * 0.05,
        ];
        for (i, (t, e)) in out.torque.iter().zip(&expected).enumerate() {
            assert!((t - e).abs() < 1e-12, "joint {i}");
        }
        assert_eq!(out.saturated, [false; 6]);
    }

    #[test]
    fn torques_are_clipped_to_table_2_2() {
        let p = pd();
        let out = p.step(&[-1.0, 1.0, 5.0, 2.0, 2.0, 2.0], &[0.0; 6], None);
        assert_eq!(out.torque, [29.0, 55.0, -29.0, -15.7, -15.7, -15.7]);
        assert_eq!(out.saturated, [true; 6]);
    }

    #[test]
    fn continuous_joints_take_the_short_way_limited_ones_do_not() {
        let cfg = JointPdConfig {
            continuous: [true, false, false, true, true, true],
            ..JointPdConfig::default()
        };
        let p = JointPd::new(&cfg, &[3.1, 0.5, 0.0, 0.0, 0.0, 0.0]).unwrap();
        // Joint 1 at −3.1: error wraps to −0.0832 (short way), not +6.2.
        let out = p.step(&[-3.1, 5.5, 0.0, 0.0, 0.0, 0.0], &[0.0; 6], None);
        let e1 = 3.1 - (-3.1) - 2.0 * std::f64::consts::PI;
        assert!((out.torque[0] - 60.0 * e1).abs() < 1e-9);
        // Joint 2 (limited) at 5.5 from 0.5: full −5 rad error → saturated at −55.
        assert_eq!(out.torque[1], -55.0);
    }

    #[test]
    fn one_joint_closed_loop_dissipates_energy_and_converges() {
        // Link inertia 0.3 kg m², gravity compensated exactly: η̈ = τ_pd / I.
        let p = JointPd::new(&JointPdConfig::default(), &[0.0; 6]).unwrap();
        let inertia = 0.3;
        let (mut q, mut qd) = (0.2f64, 0.0f64);
        let dt = 1e-3;
        let energy = |q: f64, qd: f64| 0.5 * inertia * qd * qd + 0.5 * 120.0 * q * q;
        let e0 = energy(q, qd);
        for _ in 0..3000 {
            let mut qs = [0.0; 6];
            let mut qds = [0.0; 6];
            qs[1] = q;
            qds[1] = qd;
            let tau = p.step(&qs, &qds, None).torque[1];
            // Semi-implicit Euler (symplectic, no numerical energy gain).
            qd += tau / inertia * dt;
            q += qd * dt;
            let e = energy(q, qd);
            assert!(
                e <= e0 * (1.0 + 1e-9),
                "energy grew above its initial value: {e0} -> {e}"
            );
        }
        assert!(energy(q, qd) < 1e-6 * e0, "q={q} qd={qd}");
    }

    #[test]
    fn bad_config_is_refused_by_key() {
        let mut c = JointPdConfig::default();
        c.torque_limit[3] = 0.0;
        assert_eq!(JointPd::new(&c, &[0.0; 6]).unwrap_err().key, "torque_limit");
    }
}
