//! Where the DNN term NN(Γ_k) of (4.54) comes from. In a process graph the
//! node asks `dnn_inference` over iceoryx2 with a deadline
//! ([`ServiceResidual`]); in the in-process runner it runs the same network
//! directly ([`LocalResidual`]), so both give the same numbers. Either
//! answers `None` when it has no answer in time: the cycle then runs the
//! plain MPC (counted, said in diagnostics).

use etna_contracts::LBMPC_HORIZON;
use etna_learning::{Network, NnClient, Workspace, INPUTS, OUTPUTS};
use etna_runtime::{ClockMode, StepContext};
use std::time::Duration;

/// Γ_k of (4.58), row-major (sequence × feature), oldest γ first.
pub type FeatureMatrix = [f32; INPUTS];

/// NN(Γ_k), step-major (Δx̂, Δŷ, Δθ̂ of step 1, then step 2, …).
pub type Residual = [f64; 3 * LBMPC_HORIZON];

const _: () = assert!(OUTPUTS == 3 * LBMPC_HORIZON);

/// A source of the DNN residual.
pub trait ResidualSource: Send {
    /// NN(Γ_k) of `features`, or `None` when late or absent. `ctx.clock`
    /// says whether the wall-time deadline applies (real time) or the
    /// answer is waited for (lockstep: a lockstep run must not depend on
    /// how fast the machine is).
    fn predict(&mut self, ctx: &StepContext, features: &FeatureMatrix) -> Option<Residual>;
    /// What the source is, for diagnostics.
    fn describe(&self) -> &'static str;
}

fn widen(out: &[f32; OUTPUTS]) -> Residual {
    std::array::from_fn(|i| f64::from(out[i]))
}

/// No network configured: every LB-MPC cycle is a plain MPC cycle.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoResidual;

impl ResidualSource for NoResidual {
    fn predict(&mut self, _ctx: &StepContext, _features: &FeatureMatrix) -> Option<Residual> {
        None
    }
    fn describe(&self) -> &'static str {
        "none: no [controller.lbmpc] weights"
    }
}

/// The network in this process (the in-process runner).
pub struct LocalResidual {
    network: Network,
    workspace: Box<Workspace>,
    out: [f32; OUTPUTS],
}

impl LocalResidual {
    /// The network of `weights` (safetensors, validated on load).
    pub fn load(weights: &std::path::Path) -> Result<Self, String> {
        let network = etna_learning::load_weights(weights).map_err(|e| e.to_string())?;
        Ok(Self::new(network))
    }

    /// Runs `network`.
    pub fn new(network: Network) -> Self {
        Self {
            network,
            workspace: Box::new(Workspace::new()),
            out: [0.0; OUTPUTS],
        }
    }
}

impl ResidualSource for LocalResidual {
    fn predict(&mut self, _ctx: &StepContext, features: &FeatureMatrix) -> Option<Residual> {
        self.network
            .forward(&mut self.workspace, features, &mut self.out);
        Some(widen(&self.out))
    }
    fn describe(&self) -> &'static str {
        "in-process network"
    }
}

/// Waiting for `dnn_inference` in a lockstep run: long enough for any
/// machine, short enough that a dead server does not hang the graph.
const LOCKSTEP_NN_WAIT: Duration = Duration::from_secs(10);

/// `dnn_inference` over iceoryx2 request-response (`etna/obc/nn`).
pub struct ServiceResidual {
    client: NnClient,
    deadline: Duration,
}

impl ServiceResidual {
    /// A client of `dnn_inference` answering within `deadline` (real time).
    pub fn connect(deadline: Duration) -> Result<Self, String> {
        Ok(Self {
            client: NnClient::connect("lbmpc_nn_client", etna_contracts::SourceId::Lbmpc)?,
            deadline,
        })
    }

    /// `client` answering within `deadline` (a benchmark or test gives it
    /// a configuration of its own).
    pub fn with_client(client: NnClient, deadline: Duration) -> Self {
        Self { client, deadline }
    }

    /// What the client counted so far.
    pub fn client_counters(&self) -> etna_learning::NnClientCounters {
        self.client.counters()
    }
}

impl ResidualSource for ServiceResidual {
    fn predict(&mut self, ctx: &StepContext, features: &FeatureMatrix) -> Option<Residual> {
        let deadline = match ctx.clock {
            ClockMode::Realtime => self.deadline,
            ClockMode::Lockstep => LOCKSTEP_NN_WAIT,
        };
        self.client
            .request(ctx.tick, ctx.now_ns, features, deadline)
            .map(|a| widen(&a.output))
    }
    fn describe(&self) -> &'static str {
        "dnn_inference over etna/obc/nn"
    }
}
