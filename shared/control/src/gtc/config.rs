//! Configuration of the generalized tracking controller (GTC, §3.4.2) and
//! its corner cases PD+ (3.86) and Slotine–Li (3.89).
//!
//! Default gains: Table 3.3 (Experiments 3.9 and 3.10, tracking) scaled to
//! the Jaco2. The thesis tunes them on the 7-joint KUKA LWR IV+, whose peak
//! torques (176, 176, 100, 100, 100, 38, 38) N m are about ten times the
//! Jaco2's (29, 55, 29, 15.7, 15.7, 15.7) N m of Table 2.2. The LWR's joints
//! 1–6 map onto the Jaco2's six joints, Ω_m is kept (it is a rate, 1/s, and
//! sets the convergence of η̃ in (3.97) independent of the robot), and H_m
//! is scaled by 1/10 (it is a torque per velocity):
//! Ω_m = diag(30, …, 30) 1/s, H_m = diag(5, 5, 5, 2, 1, 0.5) N m s/rad.
//! The resulting SLC contact stiffness H_m Ω_m = diag(150, 150, 150, 60, 30, 15)
//! N m/rad asks for ≈ 0.5 N m per degree at the wrist. K_m defaults to
//! γ H_m Ω_m with γ = 1, i.e. K_m,eff = 2 H_m Ω_m (3.104).

use crate::parameter::{non_negative, positive, InvalidParameter};
use serde::Deserialize;

/// Which control law of §3.4 runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Law {
    /// GTC, Eq. (3.95).
    #[default]
    Gtc,
    /// PD+, Eq. (3.86): the GTC's corner case Ω_m → 0, with its own D_m
    /// ([`GtcConfig::pd_damping`]) in place of H_m.
    PdPlus,
    /// Slotine–Li, Eq. (3.89): the GTC's corner case K_m → 0.
    Slc,
}

/// The choice of H_m in (3.95).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DampingGain {
    /// Constant diagonal H_m, N m s/rad per joint (required for V*_GTC, 3.105).
    Diagonal { values: Vec<f64> },
    /// H_m(η) = α M_m(η), Eq. (3.109); with Ω_m = α I (3.110) the storage
    /// function decays as e^(−2αt), Eq. (3.112).
    Inertia { alpha: f64 },
    /// H_m(η) = (α + β(t)) M_m(η), Eq. (3.114); β(t) ≥ 0 comes with each
    /// desired sample ([`super::GtcDesired::beta`]).
    InertiaBoosted { alpha: f64 },
}

/// The choice of K_m in (3.95).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StiffnessGain {
    /// Constant diagonal K_m ≥ 0, N m/rad per joint.
    Diagonal { values: Vec<f64> },
    /// K_m = γ H_m Ω_m with γ > −1, Eq. (3.108) (V*_GTC, 3.105, decreases).
    ScaledDamping { gamma: f64 },
    /// K_m = K_m,eff − H_m Ω_m, Eq. (3.104): the given contact stiffness
    /// K_m,eff ≥ 0 (N m/rad per joint) is what an operator feels; zero gives
    /// K_m = −H_m Ω_m (zero effective stiffness, Exp. 3.9 and 3.11).
    Effective { values: Vec<f64> },
}

/// Gains and limits of [`super::Gtc`]. Vectors have one entry per joint of
/// the arm model (six for the Jaco2).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GtcConfig {
    /// `"gtc"`, `"pd_plus"` or `"slc"`.
    pub law: Law,
    /// Diagonal of Ω_m, 1/s, Eq. (3.90). Not used by PD+ (Ω_m = 0).
    pub omega: Vec<f64>,
    /// H_m, Eq. (3.95). Not used by PD+.
    pub damping: DampingGain,
    /// K_m, Eq. (3.95). Must be absent (`None`) for the SLC (K_m = 0); for
    /// PD+ (Ω_m = 0) only `diagonal` or `effective` (both give K_m,eff).
    /// Absent from a TOML table means absent (not the Rust default's
    /// γ = 1), so `law = "slc"` needs no `stiffness` and `law = "gtc"`
    /// states its K_m.
    #[serde(default)]
    pub stiffness: Option<StiffnessGain>,
    /// D_m of PD+ (3.86), N m s/rad per joint: required for `pd_plus`,
    /// refused otherwise.
    pub pd_damping: Option<Vec<f64>>,
    /// |τ_i| ≤ this, N m. `None`: the model's joint effort limits (the URDF
    /// carries Table 2.2's peak torques).
    pub torque_limit: Option<Vec<f64>>,
    /// Reflected rotor inertia added to the diagonal of M_m, kg m² per joint,
    /// so that the controller's model matches the plant's. Default 0.02, the
    /// simulator's `joint_armature` (a placeholder for the Jaco2's harmonic
    /// drives). The URDF's link inertias alone give the wrist M_66 ≈ 6e-4
    /// kg m², so H_66 / M_66 ≈ 800 1/s with the default gains: beyond what a
    /// 1 kHz loop can realise (it goes unstable).
    pub armature: Vec<f64>,
}

impl Default for GtcConfig {
    fn default() -> Self {
        Self {
            law: Law::Gtc,
            omega: vec![30.0; 6],
            damping: DampingGain::Diagonal {
                values: vec![5.0, 5.0, 5.0, 2.0, 1.0, 0.5],
            },
            stiffness: Some(StiffnessGain::ScaledDamping { gamma: 1.0 }),
            pd_damping: None,
            torque_limit: None,
            armature: vec![0.02; 6],
        }
    }
}

fn check_len(key: &'static str, v: &[f64], n: usize) -> Result<(), InvalidParameter> {
    if v.len() == n {
        Ok(())
    } else {
        Err(InvalidParameter::new(
            key,
            format!("needs one value per joint: {n} expected, got {}", v.len()),
        ))
    }
}

fn each(
    key: &'static str,
    v: &[f64],
    n: usize,
    check: fn(&'static str, f64) -> Result<(), InvalidParameter>,
) -> Result<(), InvalidParameter> {
    check_len(key, v, n)?;
    v.iter().try_for_each(|&x| check(key, x))
}

impl GtcConfig {
    /// Checks every value for an arm of `n` joints; the error names the key.
    pub fn validate(&self, n: usize) -> Result<(), InvalidParameter> {
        each("armature", &self.armature, n, non_negative)?;
        if let Some(lim) = &self.torque_limit {
            each("torque_limit", lim, n, positive)?;
        }
        if self.law == Law::PdPlus {
            let Some(d) = &self.pd_damping else {
                return Err(InvalidParameter::new(
                    "pd_damping",
                    "law = \"pd_plus\" needs its damping D_m (one value per joint, N m s/rad)",
                ));
            };
            each("pd_damping", d, n, non_negative)?;
            return match &self.stiffness {
                None => Err(InvalidParameter::new(
                    "stiffness",
                    "law = \"pd_plus\" needs a stiffness K_m (`diagonal` or `effective`)",
                )),
                Some(StiffnessGain::ScaledDamping { .. }) => Err(InvalidParameter::new(
                    "stiffness",
                    "law = \"pd_plus\" has Ω_m = 0, so γ H_m Ω_m is zero: give K_m as \
                     `diagonal` or `effective`",
                )),
                Some(StiffnessGain::Diagonal { values } | StiffnessGain::Effective { values }) => {
                    each("values", values, n, non_negative)
                }
            };
        }
        if self.pd_damping.is_some() {
            return Err(InvalidParameter::new(
                "pd_damping",
                "is the D_m of law = \"pd_plus\" only; GTC and SLC damp with H_m (`damping`)",
            ));
        }
        each("omega", &self.omega, n, positive)?;
        match &self.damping {
            DampingGain::Diagonal { values } => each("values", values, n, positive)?,
            DampingGain::Inertia { alpha } | DampingGain::InertiaBoosted { alpha } => {
                positive("alpha", *alpha)?
            }
        }
        match (&self.law, &self.stiffness) {
            (Law::Slc, Some(_)) => Err(InvalidParameter::new(
                "stiffness",
                "law = \"slc\" has K_m = 0: remove `stiffness` (or use law = \"gtc\")",
            )),
            (Law::Gtc, None) => Err(InvalidParameter::new(
                "stiffness",
                "law = \"gtc\" needs a stiffness K_m (`diagonal`, `scaled_damping` or `effective`)",
            )),
            (_, Some(StiffnessGain::Diagonal { values } | StiffnessGain::Effective { values })) => {
                each("values", values, n, non_negative)
            }
            (_, Some(StiffnessGain::ScaledDamping { gamma })) => {
                if gamma.is_finite() && *gamma > -1.0 {
                    Ok(())
                } else {
                    Err(InvalidParameter::new(
                        "gamma",
                        format!(
                            "K_m = γ H_m Ω_m needs γ > −1 for V*_GTC to decrease (3.108), got {gamma}"
                        ),
                    ))
                }
            }
            (_, None) => Ok(()),
        }
    }

    /// The SLC baseline of these gains: the same Ω_m and H_m, K_m = 0.
    pub fn slc(&self) -> Self {
        Self {
            law: Law::Slc,
            stiffness: None,
            pd_damping: None,
            ..self.clone()
        }
    }
}
