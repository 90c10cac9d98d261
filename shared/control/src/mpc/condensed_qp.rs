//! Condensing of the MPC (4.53)–(4.57) into a dense QP in the inputs
//! z = (u_mpc,k, …, u_mpc,k+N−1) ∈ ℝ^{2N}: the predicted states
//! ξ̂_{k+i} = S_i z + c_i (i = 1..N) of the LPV prediction (4.54), with
//! c_i = Φ_i ᵇξ̃_k + E_i (free response plus the NN offset E_i), are
//! substituted into the cost and the constraints.

use super::dare::solve_dare;
use super::discretisation::{zero_order_hold, DiscreteErrorSystem};
use super::error_dynamics::{
    error_system_matrix, linearised_nlc_feedforward, linearised_nlc_gain, NlcGains,
    ERROR_INPUT_MATRIX,
};
use super::DenseQp;

/// Prediction horizon N (§4.2.2).
pub const HORIZON: usize = 10;
/// Decision variables of the condensed QP, 2N.
pub const N_VARIABLES: usize = 2 * HORIZON;
/// Rows of the condensed QP at most: the two commands at each step, and the
/// three state bounds at each predicted step (the terminal box merged into
/// the last).
pub const MAX_ROWS: usize = 2 * HORIZON + 3 * HORIZON;

/// The condensed MPC QP.
pub type MpcQp = DenseQp<N_VARIABLES, MAX_ROWS>;

/// What the condensing needs besides the measured data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CondensingModel {
    /// NLC gains of A (4.48) and of the linearised law.
    pub gains: NlcGains,
    /// Sampling period Δt, s.
    pub dt: f64,
    /// Q.
    pub q: [[f64; 3]; 3],
    /// R.
    pub r: [[f64; 2]; 2],
    /// |v_x,nlc + v_x,mpc| ≤ [0], |ω_nlc + ω_mpc| ≤ [1] at every step.
    pub command_limit: [f64; 2],
    /// 𝒳 (box half-widths, inf: free).
    pub state_bound: [f64; 3],
    /// 𝒳_f (box half-widths, inf: free).
    pub terminal_bound: [f64; 3],
    /// P per cycle from the DARE of the last step (else `nominal_terminal_cost`).
    pub terminal_cost_per_cycle: bool,
    /// P of the nominal reference.
    pub nominal_terminal_cost: [[f64; 3]; 3],
}

/// The LPV prediction of one cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// (A_d, B_d) of step k+i, i = 0..N−1.
    pub systems: [DiscreteErrorSystem; HORIZON],
    /// S_i, rows of ξ̂_{k+i} as a function of z (index i−1).
    pub sensitivity: [[[f64; N_VARIABLES]; 3]; HORIZON],
    /// Φ_i ᵇξ̃_k (index i−1): the nominal prediction for z = 0.
    pub free_response: [[f64; 3]; HORIZON],
    /// c_i = free response + E_i (index i−1).
    pub offset_response: [[f64; 3]; HORIZON],
    /// P used this cycle.
    pub terminal_cost: [[f64; 3]; 3],
    /// The per-cycle DARE failed and the nominal P was used.
    pub terminal_cost_fallback: bool,
}

impl Default for Prediction {
    fn default() -> Self {
        Self {
            systems: [DiscreteErrorSystem {
                a: [[0.0; 3]; 3],
                b: [[0.0; 2]; 3],
            }; HORIZON],
            sensitivity: [[[0.0; N_VARIABLES]; 3]; HORIZON],
            free_response: [[0.0; 3]; HORIZON],
            offset_response: [[0.0; 3]; HORIZON],
            terminal_cost: [[0.0; 3]; 3],
            terminal_cost_fallback: false,
        }
    }
}

impl Prediction {
    /// ξ̂_{k+i} = S_i z + (free response or c_i), i = 1..N, into `out`.
    pub fn states(&self, z: &[f64; N_VARIABLES], with_offset: bool, out: &mut [[f64; 3]; HORIZON]) {
        for i in 0..HORIZON {
            let base = if with_offset {
                &self.offset_response[i]
            } else {
                &self.free_response[i]
            };
            let used = 2 * (i + 1);
            for a in 0..3 {
                let s: f64 = self.sensitivity[i][a][..used]
                    .iter()
                    .zip(&z[..used])
                    .map(|(x, y)| x * y)
                    .sum();
                out[i][a] = base[a] + s;
            }
        }
    }
}

/// Discretises the LPV model along the reference (4.51)–(4.52) and builds
/// the prediction; false for non-finite input.
pub fn predict(
    model: &CondensingModel,
    error: &[f64; 3],
    reference: &[[f64; 2]; HORIZON],
    nn_offset: Option<&[[f64; 3]; HORIZON]>,
    out: &mut Prediction,
) -> bool {
    let mut free = *error;
    for i in 0..HORIZON {
        let [v, w] = reference[i];
        let a = error_system_matrix(&model.gains, v, w);
        let Some(sys) = zero_order_hold(&a, &ERROR_INPUT_MATRIX, model.dt) else {
            return false;
        };
        out.systems[i] = sys;
        // S_{i+1} = A_d S_i + B_d Eᵢ, free_{i+1} = A_d free_i.
        let used = 2 * i;
        for row in 0..3 {
            let mut s_row = [0.0; N_VARIABLES];
            if i > 0 {
                let prev = &out.sensitivity[i - 1];
                for (col, sv) in s_row.iter_mut().enumerate().take(used) {
                    *sv = (0..3).map(|k| sys.a[row][k] * prev[k][col]).sum();
                }
            }
            s_row[used] = sys.b[row][0];
            s_row[used + 1] = sys.b[row][1];
            out.sensitivity[i][row] = s_row;
        }
        let next: [f64; 3] =
            std::array::from_fn(|row| (0..3).map(|k| sys.a[row][k] * free[k]).sum());
        free = next;
        out.free_response[i] = free;
        let e = nn_offset.map_or([0.0; 3], |o| o[i]);
        out.offset_response[i] = std::array::from_fn(|a| free[a] + e[a]);
    }
    out.terminal_cost = model.nominal_terminal_cost;
    out.terminal_cost_fallback = false;
    if model.terminal_cost_per_cycle {
        let last = &out.systems[HORIZON - 1];
        match solve_dare(&last.a, &last.b, &model.q, &model.r) {
            Ok((p, _)) => out.terminal_cost = p,
            Err(_) => out.terminal_cost_fallback = true,
        }
    }
    out.free_response.iter().flatten().all(|v| v.is_finite())
        && out.offset_response.iter().flatten().all(|v| v.is_finite())
}

/// Fills `qp` from the prediction: cost (4.53) as ½ zᵀ H z + gᵀ z (the
/// constant ᵇξ̃_kᵀ Q ᵇξ̃_k and c-only terms dropped), the command limits on
/// u_nlc + u_mpc (u_nlc,k measured, u_nlc,k+i linearised on ξ̂_{k+i}), 𝒳
/// (4.56) and 𝒳_f (4.57).
pub fn condense(
    model: &CondensingModel,
    prediction: &Prediction,
    u_nlc: &[f64; 2],
    reference: &[[f64; 2]; HORIZON],
    qp: &mut MpcQp,
) {
    // H = 2 (Σ_i S_iᵀ W_i S_i + blockdiag R), g = 2 Σ_i S_iᵀ W_i c_i, W_i = Q (i < N), P (i = N).
    qp.h = [[0.0; N_VARIABLES]; N_VARIABLES];
    qp.g = [0.0; N_VARIABLES];
    for i in 0..HORIZON {
        let w = if i + 1 == HORIZON {
            &prediction.terminal_cost
        } else {
            &model.q
        };
        let s = &prediction.sensitivity[i];
        let c = &prediction.offset_response[i];
        let used = 2 * (i + 1);
        let mut ws = [[0.0; N_VARIABLES]; 3];
        for a in 0..3 {
            for col in 0..used {
                ws[a][col] = (0..3).map(|k| w[a][k] * s[k][col]).sum();
            }
        }
        let wc: [f64; 3] = std::array::from_fn(|a| (0..3).map(|k| w[a][k] * c[k]).sum());
        for r in 0..used {
            for col in r..used {
                qp.h[r][col] += 2.0 * (0..3).map(|k| s[k][r] * ws[k][col]).sum::<f64>();
            }
            qp.g[r] += 2.0 * (0..3).map(|k| s[k][r] * wc[k]).sum::<f64>();
        }
    }
    for i in 0..HORIZON {
        for a in 0..2 {
            for b in 0..2 {
                qp.h[2 * i + a][2 * i + b] += 2.0 * model.r[a][b];
            }
        }
    }
    for r in 0..N_VARIABLES {
        for col in 0..r {
            qp.h[r][col] = qp.h[col][r];
        }
    }

    let mut rows = 0;
    let lim = model.command_limit;
    for i in 0..HORIZON {
        for a in 0..2 {
            let mut row = [0.0; N_VARIABLES];
            row[2 * i + a] = 1.0;
            let constant = if i == 0 {
                u_nlc[a]
            } else {
                let [v, w] = reference[i];
                let k = linearised_nlc_gain(&model.gains, v);
                let s = &prediction.sensitivity[i - 1];
                let c = &prediction.offset_response[i - 1];
                for (col, rv) in row.iter_mut().enumerate().take(2 * i) {
                    *rv += (0..3).map(|m| k[a][m] * s[m][col]).sum::<f64>();
                }
                linearised_nlc_feedforward(v, w)[a] + (0..3).map(|m| k[a][m] * c[m]).sum::<f64>()
            };
            qp.c[rows] = row;
            qp.lower[rows] = -lim[a] - constant;
            qp.upper[rows] = lim[a] - constant;
            rows += 1;
        }
    }
    for i in 0..HORIZON {
        for a in 0..3 {
            let bound = if i + 1 == HORIZON {
                model.state_bound[a].min(model.terminal_bound[a])
            } else {
                model.state_bound[a]
            };
            if bound.is_finite() {
                let c = prediction.offset_response[i][a];
                qp.c[rows] = prediction.sensitivity[i][a];
                qp.lower[rows] = -bound - c;
                qp.upper[rows] = bound - c;
                rows += 1;
            }
        }
    }
    qp.rows = rows;
}
