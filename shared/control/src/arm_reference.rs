//! Desired joint motion of the arm (`[arm.reference]` of a scenario): the
//! η_des(t), η̇_des(t), η̈_des(t) the GTC (3.95) tracks. The planner samples
//! it every tick; it is a pure function of time and the centre pose.

use crate::parameter::{positive, InvalidParameter};
use serde::Deserialize;
use std::f64::consts::PI;

/// `[arm.reference]`.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ArmReferenceConfig {
    /// No reference is published (the arm can only hold).
    #[default]
    None,
    /// Constant η_des = `q` (Exp. 3.11 regulates the initial configuration);
    /// without `q`, the pose measured when the planner started.
    Setpoint {
        #[serde(default)]
        q: Option<Vec<f64>>,
    },
    /// η_des,i(t) = c_i + a_i (1 − cos(2π (t − t₀)/T_i)) / 2 for t ≥ t₀
    /// (c_i before): every joint leaves the centre c with zero velocity and
    /// swings between c_i and c_i + a_i (Exp. 3.9 and 3.10). Without
    /// `center`, c is the pose measured when the planner started.
    Sinusoid {
        #[serde(default)]
        center: Option<Vec<f64>>,
        /// a_i, rad (sign gives the direction).
        amplitude: Vec<f64>,
        /// T_i, s.
        period_s: Vec<f64>,
        /// t₀, s since the run started.
        #[serde(default)]
        start_s: f64,
    },
}

/// One sample of the desired motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointReference<const N: usize> {
    pub q: [f64; N],
    pub qd: [f64; N],
    pub qdd: [f64; N],
}

impl ArmReferenceConfig {
    /// Checks every value for an arm of `n` joints; the error names the key.
    pub fn validate(&self, n: usize) -> Result<(), InvalidParameter> {
        let len = |key: &'static str, v: &[f64]| {
            if v.len() != n {
                return Err(InvalidParameter::new(
                    key,
                    format!("needs one value per joint: {n} expected, got {}", v.len()),
                ));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(InvalidParameter::new(key, format!("{x} is not finite")));
            }
            Ok(())
        };
        match self {
            Self::None => Ok(()),
            Self::Setpoint { q } => q.as_deref().map_or(Ok(()), |q| len("q", q)),
            Self::Sinusoid {
                center,
                amplitude,
                period_s,
                start_s,
            } => {
                if let Some(c) = center {
                    len("center", c)?;
                }
                len("amplitude", amplitude)?;
                len("period_s", period_s)?;
                period_s.iter().try_for_each(|t| positive("period_s", *t))?;
                if !(start_s.is_finite() && *start_s >= 0.0) {
                    return Err(InvalidParameter::new(
                        "start_s",
                        format!("must be ≥ 0, got {start_s}"),
                    ));
                }
                Ok(())
            }
        }
    }

    /// True if a reference is published.
    pub fn is_some(&self) -> bool {
        !matches!(self, Self::None)
    }

    /// The centre pose the configuration gives, if any (else the measured one is used).
    pub fn configured_center(&self) -> Option<&[f64]> {
        match self {
            Self::None => None,
            Self::Setpoint { q } => q.as_deref(),
            Self::Sinusoid { center, .. } => center.as_deref(),
        }
    }

    /// The desired motion at time `t` (s) around `center` (rad, one per
    /// joint; the configured centre takes precedence). Joints beyond the
    /// configuration's length keep the centre.
    pub fn sample<const N: usize>(&self, t: f64, center: &[f64; N]) -> JointReference<N> {
        let mut r = JointReference {
            q: *center,
            qd: [0.0; N],
            qdd: [0.0; N],
        };
        if let Some(c) = self.configured_center() {
            for (q, c) in r.q.iter_mut().zip(c) {
                *q = *c;
            }
        }
        if let Self::Sinusoid {
            amplitude,
            period_s,
            start_s,
            ..
        } = self
        {
            let tau = t - start_s;
            if tau > 0.0 {
                for i in 0..N.min(amplitude.len()) {
                    let w = 2.0 * PI / period_s[i];
                    let (s, c) = (w * tau).sin_cos();
                    r.q[i] += amplitude[i] * (1.0 - c) / 2.0;
                    r.qd[i] = amplitude[i] * w * s / 2.0;
                    r.qdd[i] = amplitude[i] * w * w * c / 2.0;
                }
            }
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sinusoid() -> ArmReferenceConfig {
        ArmReferenceConfig::Sinusoid {
            center: None,
            amplitude: vec![0.4, -0.2],
            period_s: vec![4.0, 2.0],
            start_s: 1.0,
        }
    }

    #[test]
    fn sinusoid_starts_at_the_centre_at_rest_and_its_derivatives_match_finite_differences() {
        let r = sinusoid();
        let c = [0.5, 1.0];
        let before = r.sample(0.5, &c);
        assert_eq!(before.q, c);
        assert_eq!(before.qd, [0.0, 0.0]);
        let at = r.sample(1.0 + 1e-9, &c);
        assert!((at.q[0] - 0.5).abs() < 1e-12 && at.qd[0].abs() < 1e-8);
        // Half a period later joint 1 is at c + a.
        let half = r.sample(3.0, &c);
        assert!((half.q[0] - 0.9).abs() < 1e-12);
        let h = 1e-6;
        for t in [1.3, 2.7, 4.1] {
            let (m, p, s) = (r.sample(t - h, &c), r.sample(t + h, &c), r.sample(t, &c));
            for i in 0..2 {
                let qd = (p.q[i] - m.q[i]) / (2.0 * h);
                let qdd = (p.qd[i] - m.qd[i]) / (2.0 * h);
                assert!((qd - s.qd[i]).abs() < 1e-6, "q̇ joint {i} at {t}");
                assert!((qdd - s.qdd[i]).abs() < 1e-5, "q̈ joint {i} at {t}");
            }
        }
    }

    #[test]
    fn configured_centre_wins_over_the_measured_one() {
        let r = ArmReferenceConfig::Setpoint {
            q: Some(vec![0.1, 0.2]),
        };
        assert_eq!(r.sample(3.0, &[9.0, 9.0]).q, [0.1, 0.2]);
    }

    #[test]
    fn bad_values_name_their_key() {
        let r = ArmReferenceConfig::Sinusoid {
            center: None,
            amplitude: vec![0.1],
            period_s: vec![1.0, 1.0],
            start_s: 0.0,
        };
        assert_eq!(r.validate(2).unwrap_err().key, "amplitude");
        let r = ArmReferenceConfig::Sinusoid {
            center: None,
            amplitude: vec![0.1, 0.1],
            period_s: vec![1.0, 0.0],
            start_s: 0.0,
        };
        assert_eq!(r.validate(2).unwrap_err().key, "period_s");
        let r = ArmReferenceConfig::Setpoint {
            q: Some(vec![f64::NAN, 0.0]),
        };
        assert_eq!(r.validate(2).unwrap_err().key, "q");
    }
}
