//! The MPC of §4.2.1 on top of the NLC: an immutable [`MpcModel`], a
//! preallocated [`MpcWorkspace`], and [`solve`], which per cycle
//! discretises the LPV error model along the reference, condenses
//! (4.53)–(4.57) and solves the QP exactly — without heap allocation.
//! The command is u_cmd = u_nlc + u_mpc, Eq. (4.45).

use super::condensed_qp::{
    condense, predict, CondensingModel, MpcQp, Prediction, HORIZON, MAX_ROWS, N_VARIABLES,
};
use super::config::{MpcConfig, TerminalCost};
use super::dare::solve_dare;
use super::discretisation::zero_order_hold;
use super::error_dynamics::{error_system_matrix, NlcGains, ERROR_INPUT_MATRIX};
use super::goldfarb_idnani::{GoldfarbIdnani, QpSettings, QpStatus};
use crate::nlc::NlcConfig;
use crate::parameter::{positive, InvalidParameter};

/// Outcome of one MPC cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MpcStatus {
    /// The QP was solved; u_mpc is its first input.
    Optimal,
    /// 𝒳 / 𝒳_f cannot be met: u_mpc = 0 (NLC alone this cycle).
    Infeasible,
    /// The solver's iteration limit was hit: u_mpc = 0.
    MaxIterations,
    /// Non-finite error, command, reference or NN offset: u_mpc = 0.
    InvalidInput,
}

/// Result of one MPC cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcSolution {
    /// u_mpc,k = (v_x,mpc, ω_mpc), the first input of the optimal sequence
    /// (zero unless `status` is `Optimal`).
    pub u_mpc: [f64; 2],
    /// u_cmd = u_nlc + u_mpc, Eq. (4.45).
    pub u_cmd: [f64; 2],
    /// The optimal input sequence u_mpc,k..k+N−1 (zeros unless `Optimal`).
    pub u_sequence: [[f64; 2]; HORIZON],
    /// Nominal predicted errors ξ̂_{k+1..k+N} of (4.50) under `u_sequence`,
    /// *without* the NN offset (what `LbmpcStatus.predicted` logs and what
    /// the DNN's targets are taken against).
    pub predicted: [[f64; 3]; HORIZON],
    /// The prediction the MPC optimised: `predicted` + E_i.
    pub predicted_with_offset: [[f64; 3]; HORIZON],
    /// Why the cycle ended as it did.
    pub status: MpcStatus,
    /// Active-set changes of the QP solver.
    pub iterations: usize,
    /// Constraints active at the optimum.
    pub active_constraints: usize,
    /// Max-norm KKT residual of the QP solution (0 unless `Optimal`).
    pub kkt_residual: f64,
    /// The per-cycle DARE failed (e.g. standstill), nominal P used.
    pub terminal_cost_fallback: bool,
}

/// The immutable MPC model.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcModel {
    config: MpcConfig,
    condensing: CondensingModel,
}

impl MpcModel {
    /// Builds the model for the NLC it sits on and the controller period Δt
    /// (s); the total command is limited to the NLC's output limits
    /// (`max_v_x`, `max_omega`: the platform velocity and yaw-rate limits).
    pub fn new(config: &MpcConfig, nlc: &NlcConfig, dt: f64) -> Result<Self, InvalidParameter> {
        config.validate()?;
        nlc.validate()?;
        positive("dt", dt)?;
        let gains = NlcGains::of(nlc);
        let [v, w] = config.nominal_reference;
        let nominal = zero_order_hold(&error_system_matrix(&gains, v, w), &ERROR_INPUT_MATRIX, dt)
            .ok_or_else(|| InvalidParameter::new("dt", "gives a non-finite discretisation"))?;
        let (p, _) = solve_dare(&nominal.a, &nominal.b, &config.q, &config.r).map_err(|e| {
            InvalidParameter::new(
                "nominal_reference",
                format!("the DARE of the nominal reference has no stabilising solution ({e:?})"),
            )
        })?;
        Ok(Self {
            config: *config,
            condensing: CondensingModel {
                gains,
                dt,
                q: config.q,
                r: config.r,
                command_limit: [nlc.max_v_x, nlc.max_omega],
                state_bound: config.state_bound,
                terminal_bound: config.terminal_bound,
                terminal_cost_per_cycle: config.terminal_cost == TerminalCost::DarePerCycle,
                nominal_terminal_cost: p,
            },
        })
    }

    /// The configuration in use.
    pub fn config(&self) -> &MpcConfig {
        &self.config
    }

    /// Δt, s.
    pub fn dt(&self) -> f64 {
        self.condensing.dt
    }

    /// P of the nominal reference.
    pub fn nominal_terminal_cost(&self) -> &[[f64; 3]; 3] {
        &self.condensing.nominal_terminal_cost
    }

    /// What the condensing uses (for benchmarks and tests).
    pub fn condensing(&self) -> &CondensingModel {
        &self.condensing
    }
}

/// Preallocated per-cycle storage of the MPC.
#[derive(Debug, Clone)]
pub struct MpcWorkspace {
    prediction: Prediction,
    qp: MpcQp,
    solver: GoldfarbIdnani<N_VARIABLES, MAX_ROWS>,
}

impl MpcWorkspace {
    /// Storage for `model`.
    pub fn new(model: &MpcModel) -> Self {
        Self {
            prediction: Prediction::default(),
            qp: MpcQp::default(),
            solver: GoldfarbIdnani::new(QpSettings {
                max_iterations: model.config.max_iterations,
                ..QpSettings::default()
            }),
        }
    }

    /// The QP of the last cycle (for benchmarks and reference solvers).
    pub fn qp(&self) -> &MpcQp {
        &self.qp
    }

    /// The prediction of the last cycle.
    pub fn prediction(&self) -> &Prediction {
        &self.prediction
    }

    /// The QP solver (solution and multipliers of the last cycle).
    pub fn solver(&self) -> &GoldfarbIdnani<N_VARIABLES, MAX_ROWS> {
        &self.solver
    }
}

/// One MPC cycle, (4.47)–(4.57): `error` is ᵇξ̃_k (4.34), `u_nlc` the NLC
/// output of this cycle (4.44), `reference` (v_x,des, ω_des) at k … k+N−1,
/// `nn_offset` the NN term of (4.54) as the additive offsets E_i of
/// ξ̂_{k+i}, i = 1..N (row i−1). Allocation-free.
pub fn solve(
    model: &MpcModel,
    ws: &mut MpcWorkspace,
    error: &[f64; 3],
    u_nlc: &[f64; 2],
    reference: &[[f64; 2]; HORIZON],
    nn_offset: Option<&[[f64; 3]; HORIZON]>,
) -> MpcSolution {
    let mut out = MpcSolution {
        u_mpc: [0.0; 2],
        u_cmd: *u_nlc,
        u_sequence: [[0.0; 2]; HORIZON],
        predicted: [[0.0; 3]; HORIZON],
        predicted_with_offset: [[0.0; 3]; HORIZON],
        status: MpcStatus::InvalidInput,
        iterations: 0,
        active_constraints: 0,
        kkt_residual: 0.0,
        terminal_cost_fallback: false,
    };
    if !prepare(model, ws, error, u_nlc, reference, nn_offset) {
        return out;
    }
    out.terminal_cost_fallback = ws.prediction.terminal_cost_fallback;
    let outcome = ws.solver.solve(&ws.qp);
    out.iterations = outcome.iterations;
    out.status = match outcome.status {
        QpStatus::Optimal => MpcStatus::Optimal,
        QpStatus::Infeasible => MpcStatus::Infeasible,
        QpStatus::MaxIterations => MpcStatus::MaxIterations,
        QpStatus::InvalidProblem => MpcStatus::InvalidInput,
    };
    let zero = [0.0; N_VARIABLES];
    let z = if out.status == MpcStatus::Optimal {
        out.active_constraints = outcome.active;
        out.kkt_residual = ws
            .qp
            .kkt_residual(ws.solver.solution(), ws.solver.multipliers())
            .max();
        ws.solver.solution()
    } else {
        &zero
    };
    for i in 0..HORIZON {
        out.u_sequence[i] = [z[2 * i], z[2 * i + 1]];
    }
    out.u_mpc = out.u_sequence[0];
    out.u_cmd = [u_nlc[0] + out.u_mpc[0], u_nlc[1] + out.u_mpc[1]];
    ws.prediction.states(z, false, &mut out.predicted);
    ws.prediction
        .states(z, true, &mut out.predicted_with_offset);
    out
}

/// The first half of [`solve`]: discretisation and condensing into
/// [`MpcWorkspace::qp`]; false for non-finite input.
pub fn prepare(
    model: &MpcModel,
    ws: &mut MpcWorkspace,
    error: &[f64; 3],
    u_nlc: &[f64; 2],
    reference: &[[f64; 2]; HORIZON],
    nn_offset: Option<&[[f64; 3]; HORIZON]>,
) -> bool {
    let finite = error.iter().chain(u_nlc).all(|v| v.is_finite())
        && reference.iter().flatten().all(|v| v.is_finite())
        && nn_offset.is_none_or(|o| o.iter().flatten().all(|v| v.is_finite()));
    if !finite
        || !predict(
            &model.condensing,
            error,
            reference,
            nn_offset,
            &mut ws.prediction,
        )
    {
        return false;
    }
    condense(
        &model.condensing,
        &ws.prediction,
        u_nlc,
        reference,
        &mut ws.qp,
    );
    true
}

/// The nominal prediction ξ̂_{k+1..k+N} of the NLC alone (u_mpc = 0), e.g.
/// for logging in NLC mode. Allocation-free; zeros for non-finite input.
pub fn predict_without_mpc(
    model: &MpcModel,
    error: &[f64; 3],
    reference: &[[f64; 2]; HORIZON],
) -> [[f64; 3]; HORIZON] {
    let mut out = [[0.0; 3]; HORIZON];
    let mut e = *error;
    for (i, r) in reference.iter().enumerate() {
        let a = error_system_matrix(&model.condensing.gains, r[0], r[1]);
        let Some(sys) = zero_order_hold(&a, &ERROR_INPUT_MATRIX, model.condensing.dt) else {
            return [[0.0; 3]; HORIZON];
        };
        e = std::array::from_fn(|row| (0..3).map(|k| sys.a[row][k] * e[k]).sum());
        out[i] = e;
    }
    out
}
