//! The MPC loop of the tracking controller (Fig. 4.8): at the MPC rate it
//! solves (4.53)–(4.57) on the NLC's closed-loop error model, optionally
//! with the DNN term NN(Γ_k) of (4.54), holds u_mpc until the next MPC
//! cycle (zero-order hold, as (4.50) assumes), and describes each cycle in
//! an [`LbmpcStatus`]. Run-time modes: [`lbmpc_mode`].
//!
//! Γ_k holds the telemetry π of its l cycles (Eq. 4.59). A π the node could
//! not read fresh (IMU or platform state silent, or not yet heard) is not the
//! rover's attitude, so the DNN is not asked while Γ_k holds one: those
//! cycles run the plain MPC, flagged `NN_LATE` as any cycle without an
//! answer ([`MpcLoop::cycle_with_telemetry`]). The cycle is still pushed, so
//! that Γ_k stays the one etna-train rebuilds from the recorded statuses.

use crate::residual::{FeatureMatrix, ResidualSource};
use etna_contracts::{flags, lbmpc_flags, lbmpc_mode, LbmpcModeCmd, LbmpcStatus, Sample};
use etna_control::mpc::{self, MpcModel, MpcStatus, MpcWorkspace, HORIZON};
use etna_control::tracking_controller::{ControllerKind, ControllerSection};
use etna_learning::{CycleRecord, FeatureHistory, INPUTS, SEQUENCE};
use etna_runtime::{ClockMode, StepContext};

const _: () = assert!(HORIZON == etna_contracts::LBMPC_HORIZON);

/// What one MPC cycle needs from the node.
#[derive(Debug, Clone, Copy)]
pub struct CycleInput {
    /// ᵇξ̃_k, Eq. (4.34).
    pub error: [f64; 3],
    /// u_nlc,k, Eq. (4.44).
    pub u_nlc: [f64; 2],
    /// (v_x,des, ω_des) at k … k+N−1, MPC periods apart.
    pub reference: [[f64; 2]; HORIZON],
    /// π_k = (pitch, roll, ρ₁, ρ₂).
    pub telemetry: [f64; 4],
}

/// Counters of the MPC loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MpcCounters {
    /// MPC cycles run (any mode).
    pub cycles: u64,
    /// QP infeasible or not converged: NLC alone that cycle.
    pub qp_infeasible: u64,
    /// DNN asked (LB-MPC modes, once Γ_k holds l cycles).
    pub nn_requests: u64,
    /// DNN late or absent in an LB-MPC mode: plain MPC that cycle
    /// (including the cycles of [`Self::stale_telemetry`]).
    pub nn_late: u64,
    /// LB-MPC cycles whose Γ_k held a stale or absent π: the DNN was not
    /// asked, plain MPC that cycle (also counted in [`Self::nn_late`]).
    pub stale_telemetry: u64,
    /// Mode commands applied.
    pub mode_switches: u64,
    /// Mode commands refused (out of range).
    pub mode_refused: u64,
}

/// The MPC loop: immutable model, preallocated workspace, mode and hold.
pub struct MpcLoop {
    model: MpcModel,
    ws: MpcWorkspace,
    mode: u32,
    /// Controller steps per MPC cycle.
    every: u64,
    /// Controller steps with a command so far.
    steps: u64,
    u_mpc: [f64; 2],
    history: FeatureHistory,
    /// How many of the newest cycles in `history` (at most l) had a fresh
    /// π: Γ_k may be handed to the DNN only when all l of them had.
    fresh_telemetry: usize,
    features: FeatureMatrix,
    residual: Box<dyn ResidualSource>,
    /// (tick, seq) of the last mode command applied.
    last_command: Option<(u64, u64)>,
    counters: MpcCounters,
}

impl MpcLoop {
    /// The loop of an MPC controller kind, or `None` for the other kinds.
    pub fn new(
        c: &ControllerSection,
        residual: Box<dyn ResidualSource>,
    ) -> Result<Option<Self>, String> {
        let mode = match c.kind {
            ControllerKind::Mpc => lbmpc_mode::MPC,
            ControllerKind::LbmpcOpen => lbmpc_mode::LBMPC_OPEN,
            ControllerKind::LbmpcClosed => lbmpc_mode::LBMPC_CLOSED,
            _ => return Ok(None),
        };
        let dt = 1.0 / f64::from(c.lbmpc.mpc_rate_hz);
        let model =
            MpcModel::new(&c.mpc, &c.nlc, dt).map_err(|e| format!("[controller.mpc] {e}"))?;
        Ok(Some(Self {
            ws: MpcWorkspace::new(&model),
            model,
            mode,
            every: u64::from(c.rate_hz / c.lbmpc.mpc_rate_hz),
            steps: 0,
            u_mpc: [0.0; 2],
            history: FeatureHistory::new(),
            fresh_telemetry: 0,
            features: [0.0; INPUTS],
            residual,
            last_command: None,
            counters: MpcCounters::default(),
        }))
    }

    /// The MPC period Δt, s.
    pub fn dt(&self) -> f64 {
        self.model.dt()
    }

    /// The current mode ([`lbmpc_mode`]).
    pub fn mode(&self) -> u32 {
        self.mode
    }

    /// The counters so far.
    pub fn counters(&self) -> MpcCounters {
        self.counters
    }

    /// Where the DNN term comes from.
    pub fn residual_source(&self) -> &'static str {
        self.residual.describe()
    }

    /// Applies a mode command once (a sample is applied when it is newer
    /// than the last one applied).
    pub fn apply_mode_command(&mut self, cmd: &LbmpcModeCmd) {
        let id = (cmd.header.tick, cmd.header.seq);
        if !cmd.header.is_valid() || self.last_command.is_some_and(|last| id <= last) {
            return;
        }
        self.last_command = Some(id);
        if cmd.mode > lbmpc_mode::MAX {
            self.counters.mode_refused += 1;
            return;
        }
        if cmd.mode != self.mode {
            self.mode = cmd.mode;
            self.counters.mode_switches += 1;
            if cmd.mode == lbmpc_mode::NLC {
                self.u_mpc = [0.0; 2];
            }
        }
    }

    /// Whether this controller step starts an MPC cycle.
    pub fn due(&self) -> bool {
        self.steps.is_multiple_of(self.every)
    }

    /// u_mpc held from the last MPC cycle.
    pub fn u_mpc(&self) -> [f64; 2] {
        self.u_mpc
    }

    /// Counts a controller step with a command (after [`Self::cycle`], if due).
    pub fn advance(&mut self) {
        self.steps += 1;
    }

    /// One MPC cycle with fresh telemetry: sets the held u_mpc and
    /// describes the cycle.
    pub fn cycle(&mut self, ctx: &StepContext, input: &CycleInput) -> LbmpcStatus {
        self.cycle_with_telemetry(ctx, input, true)
    }

    /// One MPC cycle, `input.telemetry` fresh or not (`telemetry_fresh`):
    /// while Γ_k holds a cycle whose π was not fresh (the l cycles from a
    /// stale one on), an LB-MPC mode does not ask the DNN and runs the plain
    /// MPC, flagged `NN_LATE` and counted ([`MpcCounters::stale_telemetry`]).
    pub fn cycle_with_telemetry(
        &mut self,
        ctx: &StepContext,
        input: &CycleInput,
        telemetry_fresh: bool,
    ) -> LbmpcStatus {
        self.counters.cycles += 1;
        let mut s = LbmpcStatus::zeroed();
        s.header.flags = flags::VALID;
        s.mode = self.mode;
        s.error = input.error;
        s.u_nlc = input.u_nlc;
        s.telemetry = input.telemetry;
        for (i, r) in input.reference.iter().enumerate() {
            s.v_des[2 * i..2 * i + 2].copy_from_slice(r);
        }
        // γ_k is known before the QP; its predictions are set after it.
        self.history.push(&CycleRecord {
            error: input.error,
            predicted: [0.0; 3 * HORIZON],
            u_nlc: input.u_nlc,
            v_des: s.v_des,
            telemetry: input.telemetry,
        });
        self.fresh_telemetry = if telemetry_fresh {
            (self.fresh_telemetry + 1).min(SEQUENCE)
        } else {
            0
        };

        let mut offset = [[0.0; 3]; HORIZON];
        let mut use_offset = false;
        if self.mode >= lbmpc_mode::LBMPC_OPEN {
            if !self.history.feature_matrix(&mut self.features) {
                // Γ_k needs l cycles: the DNN is not asked yet.
                s.flags |= lbmpc_flags::NN_WARMUP;
            } else if self.fresh_telemetry < SEQUENCE {
                // Γ_k holds a π that is not the rover's attitude: no answer.
                s.flags |= lbmpc_flags::NN_LATE;
                self.counters.nn_late += 1;
                self.counters.stale_telemetry += 1;
            } else {
                self.counters.nn_requests += 1;
                match self.residual.predict(ctx, &self.features) {
                    Some(nn) => {
                        s.nn_offset = nn;
                        for (i, o) in offset.iter_mut().enumerate() {
                            o.copy_from_slice(&nn[3 * i..3 * i + 3]);
                        }
                        use_offset = self.mode == lbmpc_mode::LBMPC_CLOSED;
                    }
                    None => {
                        s.flags |= lbmpc_flags::NN_LATE;
                        self.counters.nn_late += 1;
                    }
                }
            }
        }

        let predicted = if self.mode == lbmpc_mode::NLC {
            self.u_mpc = [0.0; 2];
            mpc::predict_without_mpc(&self.model, &input.error, &input.reference)
        } else {
            let started = std::time::Instant::now();
            let sol = mpc::solve(
                &self.model,
                &mut self.ws,
                &input.error,
                &input.u_nlc,
                &input.reference,
                use_offset.then_some(&offset),
            );
            if ctx.clock == ClockMode::Realtime {
                s.solve_time_us = started.elapsed().as_secs_f64() * 1e6;
            }
            s.qp_iterations = sol.iterations as u32;
            if sol.status == MpcStatus::Optimal {
                self.u_mpc = sol.u_mpc;
            } else {
                s.flags |= lbmpc_flags::QP_INFEASIBLE;
                self.counters.qp_infeasible += 1;
                self.u_mpc = [0.0; 2];
            }
            sol.predicted
        };
        s.u_mpc = self.u_mpc;
        for (i, p) in predicted.iter().enumerate() {
            s.predicted[3 * i..3 * i + 3].copy_from_slice(p);
        }
        self.history.set_last_predicted(&s.predicted);
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::residual::Residual;
    use etna_learning::SEQUENCE;

    /// Answers `answer` (or nothing) to every request, counting them.
    struct Fixed {
        answer: Option<Residual>,
    }

    impl ResidualSource for Fixed {
        fn predict(&mut self, _ctx: &StepContext, _features: &FeatureMatrix) -> Option<Residual> {
            self.answer
        }
        fn describe(&self) -> &'static str {
            "test source"
        }
    }

    fn mpc_loop(kind: ControllerKind, answer: Option<Residual>) -> MpcLoop {
        let c = ControllerSection {
            kind,
            ..ControllerSection::default()
        };
        MpcLoop::new(&c, Box::new(Fixed { answer }))
            .unwrap()
            .expect("an MPC kind")
    }

    fn input() -> CycleInput {
        CycleInput {
            error: [0.05, -0.02, 0.03],
            u_nlc: [0.3, 0.1],
            reference: [[0.3, 0.1]; HORIZON],
            telemetry: [0.0; 4],
        }
    }

    /// `cycles` MPC cycles on the same input: the statuses.
    fn run(m: &mut MpcLoop, cycles: usize) -> Vec<LbmpcStatus> {
        let every = m.every as usize;
        let mut out = Vec::new();
        for step in 0..cycles * every {
            if m.due() {
                let ctx = StepContext {
                    tick: 20 * step as u64,
                    now_ns: 20_000_000 * step as u64,
                    clock: ClockMode::Lockstep,
                };
                out.push(m.cycle(&ctx, &input()));
            }
            m.advance();
        }
        out
    }

    const CYCLES: usize = SEQUENCE + 3;

    #[test]
    fn the_dnn_is_asked_every_cycle_once_gamma_holds_l_cycles() {
        let answer = [0.001; 3 * HORIZON];
        let mut m = mpc_loop(ControllerKind::LbmpcClosed, Some(answer));
        let statuses = run(&mut m, CYCLES);
        // l − 1 cycles of warm-up: not asked, not late, plain MPC.
        for s in &statuses[..SEQUENCE - 1] {
            assert_eq!(s.flags, lbmpc_flags::NN_WARMUP);
            assert_eq!(s.nn_offset, [0.0; 3 * HORIZON]);
        }
        for s in &statuses[SEQUENCE - 1..] {
            assert_eq!(s.flags, 0);
            assert_eq!(s.nn_offset, answer);
        }
        let c = m.counters();
        assert_eq!((c.cycles, c.nn_requests, c.nn_late), (CYCLES as u64, 4, 0));
    }

    #[test]
    fn without_an_answer_a_cycle_runs_the_plain_mpc_flagged_and_counted() {
        let mut plain = mpc_loop(ControllerKind::Mpc, None);
        let mut absent = mpc_loop(ControllerKind::LbmpcClosed, None);
        let (p, a) = (run(&mut plain, CYCLES), run(&mut absent, CYCLES));
        for (p, a) in p.iter().zip(&a).skip(SEQUENCE - 1) {
            assert_eq!(a.flags, lbmpc_flags::NN_LATE);
            assert_eq!(a.u_mpc, p.u_mpc);
            assert_eq!(a.predicted, p.predicted);
        }
        let c = absent.counters();
        assert_eq!((c.nn_requests, c.nn_late), (4, 4));
        assert_eq!(plain.counters().nn_requests, 0, "the MPC mode never asks");
    }

    #[test]
    fn one_stale_telemetry_keeps_the_dnn_unasked_while_gamma_holds_it() {
        let answer = [0.001; 3 * HORIZON];
        let mut m = mpc_loop(ControllerKind::LbmpcClosed, Some(answer));
        let stale = SEQUENCE + 1;
        let mut flags = Vec::new();
        for k in 0..stale + SEQUENCE + 1 {
            let ctx = StepContext {
                tick: 100 * k as u64,
                now_ns: 100_000_000 * k as u64,
                clock: ClockMode::Lockstep,
            };
            let s = m.cycle_with_telemetry(&ctx, &input(), k != stale);
            flags.push(s.flags);
            for _ in 0..m.every {
                m.advance();
            }
        }
        let warmup = SEQUENCE - 1;
        assert!(flags[..warmup].iter().all(|f| *f == lbmpc_flags::NN_WARMUP));
        assert_eq!(flags[warmup..stale], [0, 0]);
        // The stale cycle and the l − 1 after it, whose Γ_k still holds it.
        assert!(
            flags[stale..stale + SEQUENCE]
                .iter()
                .all(|f| *f == lbmpc_flags::NN_LATE),
            "{flags:?}"
        );
        assert_eq!(flags[stale + SEQUENCE], 0, "asked again once Γ_k is fresh");
        let c = m.counters();
        assert_eq!(
            (c.nn_requests, c.nn_late, c.stale_telemetry),
            (3, SEQUENCE as u64, SEQUENCE as u64)
        );
    }

    #[test]
    fn the_open_loop_logs_the_dnn_and_the_closed_loop_uses_it() {
        let answer = [0.01; 3 * HORIZON];
        let mut plain = mpc_loop(ControllerKind::Mpc, None);
        let mut open = mpc_loop(ControllerKind::LbmpcOpen, Some(answer));
        let mut closed = mpc_loop(ControllerKind::LbmpcClosed, Some(answer));
        let (p, o, c) = (
            run(&mut plain, CYCLES),
            run(&mut open, CYCLES),
            run(&mut closed, CYCLES),
        );
        let last = CYCLES - 1;
        assert_eq!(
            o[last].u_mpc, p[last].u_mpc,
            "open loop: the QP of the plain MPC"
        );
        assert_eq!(o[last].nn_offset, answer, "open loop: the answer is logged");
        assert_ne!(
            c[last].u_mpc, p[last].u_mpc,
            "closed loop: the offsets enter the QP"
        );
    }
}
