//! `[controller.mpc]`: weights, constraint sets and terminal cost of the
//! MPC (4.53)–(4.57). The NLC gains and the command limits come from
//! [`crate::nlc::NlcConfig`] (one place for each constant).

use crate::parameter::{positive, InvalidParameter};
use serde::Deserialize;

/// How the terminal weight P of (4.53) is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum TerminalCost {
    /// DARE of the last horizon step's (A_d, B_d), every cycle (LPV); the
    /// nominal P when that pair has no stabilising solution.
    #[default]
    DarePerCycle,
    /// DARE of the nominal reference, once when the model is built.
    DareNominal,
}

/// MPC settings (§4.2.1, §4.2.2 defaults).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcConfig {
    /// State weight Q, symmetric positive semi-definite. Default I (§4.2.2).
    pub q: [[f64; 3]; 3],
    /// Input weight R, symmetric positive definite. Default 10 I (§4.2.2).
    pub r: [[f64; 2]; 2],
    /// 𝒳 of (4.56): |ᵇx̃| ≤ b₀ (m), |ᵇỹ| ≤ b₁ (m), |θ̃| ≤ b₂ (rad) on the
    /// predicted states ξ̂_{k+1..k+N} (ξ̂_k is measured, not decided);
    /// `inf` leaves an axis free. Default: all free.
    pub state_bound: [f64; 3],
    /// 𝒳_f of (4.57), a box on ξ̂_{k+N} like `state_bound` (the tighter of
    /// the two applies there). Default: all free.
    pub terminal_bound: [f64; 3],
    /// Terminal cost P. Default: DARE per cycle.
    pub terminal_cost: TerminalCost,
    /// (v_x,des m/s, ω_des rad/s) of the nominal DARE. Default (0.3, 0), the
    /// §4.2.2 driving speed on a straight line.
    pub nominal_reference: [f64; 2],
    /// Active-set changes allowed per QP solve. Default 500.
    pub max_iterations: usize,
}

impl Default for MpcConfig {
    fn default() -> Self {
        Self {
            q: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            r: [[10.0, 0.0], [0.0, 10.0]],
            state_bound: [f64::INFINITY; 3],
            terminal_bound: [f64::INFINITY; 3],
            terminal_cost: TerminalCost::DarePerCycle,
            nominal_reference: [0.3, 0.0],
            max_iterations: 500,
        }
    }
}

impl MpcConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        symmetric("q", &self.q)?;
        symmetric("r", &self.r)?;
        // Q ⪰ 0: all principal minors of a 3×3 symmetric matrix ≥ 0 is the
        // exact test; checked through the Cholesky of Q + εI instead.
        if !cholesky_ok(&self.q, 1e-12) {
            return Err(InvalidParameter::new("q", "must be positive semi-definite"));
        }
        if !cholesky_ok(&self.r, 0.0) {
            return Err(InvalidParameter::new("r", "must be positive definite"));
        }
        for (key, b) in [
            ("state_bound", &self.state_bound),
            ("terminal_bound", &self.terminal_bound),
        ] {
            if b.iter().any(|v| v.is_nan() || *v <= 0.0) {
                return Err(InvalidParameter::new(
                    key,
                    format!("each bound must be > 0 (inf: none), got {b:?}"),
                ));
            }
        }
        let [v, w] = self.nominal_reference;
        positive("nominal_reference", v)?;
        if !w.is_finite() {
            return Err(InvalidParameter::new(
                "nominal_reference",
                format!("ω_des must be finite, got {w}"),
            ));
        }
        if self.max_iterations == 0 {
            return Err(InvalidParameter::new("max_iterations", "must be ≥ 1"));
        }
        Ok(())
    }
}

fn symmetric<const D: usize>(key: &'static str, m: &[[f64; D]; D]) -> Result<(), InvalidParameter> {
    for i in 0..D {
        for j in 0..D {
            if !m[i][j].is_finite() || (m[i][j] - m[j][i]).abs() > 1e-12 * (1.0 + m[i][j].abs()) {
                return Err(InvalidParameter::new(
                    key,
                    format!("must be finite and symmetric, got {m:?}"),
                ));
            }
        }
    }
    Ok(())
}

/// Cholesky of M + shift·I succeeds (M symmetric).
fn cholesky_ok<const D: usize>(m: &[[f64; D]; D], shift: f64) -> bool {
    let mut l = [[0.0; D]; D];
    for i in 0..D {
        for k in 0..=i {
            let mut s = m[i][k] + if i == k { shift } else { 0.0 };
            for j in 0..k {
                s -= l[i][j] * l[k][j];
            }
            if i == k {
                if s.is_nan() || s <= 0.0 {
                    return false;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][k] = s / l[k][k];
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_thesis_values_and_valid() {
        let c = MpcConfig::default();
        c.validate().unwrap();
        assert_eq!(c.r[0][0], 10.0);
        assert_eq!(c.q[2][2], 1.0);
    }

    #[test]
    fn bad_values_are_refused_by_key() {
        let c = MpcConfig {
            r: [[1.0, 2.0], [2.0, 1.0]],
            ..MpcConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "r");
        let mut c = MpcConfig::default();
        c.q[0][1] = 0.5;
        assert_eq!(c.validate().unwrap_err().key, "q");
        let mut c = MpcConfig::default();
        c.state_bound[1] = 0.0;
        assert_eq!(c.validate().unwrap_err().key, "state_bound");
        let c = MpcConfig {
            nominal_reference: [0.0, 0.0],
            ..MpcConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().key, "nominal_reference");
        // Q = 0 (no state weight) is semi-definite and allowed.
        let c = MpcConfig {
            q: [[0.0; 3]; 3],
            ..MpcConfig::default()
        };
        c.validate().unwrap();
    }
}
