//! Node of the OBC tracking controller. v1 runs the Kanayama NLC of
//! Eq. (4.44) with the gains of §4.2.2 on the reference interpolated from
//! the planner's newest window; the learning-based MPC (4.53)–(4.57) adds
//! u_mpc later (Eq. 4.45). With `controller.kind = "passivity_velocity"`
//! it runs the velocity-interface variant of the passivity-based tracking
//! controller instead (Assumption 7, Eq. 3.54 with (3.83)–(3.85)); with
//! `"passivity_torque"` or `"platform_impedance"` the whole-body controller
//! drives the platform and this node publishes nothing; with
//! `"velocity_profile"` it plays `[controller.velocity_profile]` open loop
//! on the reference clock (calibration drives, §4.1.3). Stale feedback or no reference → zero command.
//!
//! With `kind = "mpc"`, `"lbmpc_open"` or `"lbmpc_closed"` the MPC loop
//! ([`mpc_loop::MpcLoop`]) adds u_mpc at the rate `[controller.lbmpc]
//! mpc_rate_hz` (Eq. 4.45), publishes an `LbmpcStatus` on `etna/obc/lbmpc`
//! every MPC cycle and takes mode switches from `etna/obc/lbmpc_mode`.
//!
//! The node owns the reference clock τ (`etna_control::trajectory::ReferenceClock`):
//! with `[controller] pre_steering` and `reference_time_scaling` (both on by
//! default, a departure from the thesis) the reference is sampled at τ, which
//! starts once the steering is consistent with the first command and holds
//! while Remark 1 holds the wheels, read from `etna/rtc/steering_status`. τ
//! and s = dτ/dt go out in the tracking sample; the planner publishes its
//! window from there.

pub mod mpc_loop;
pub mod residual;

use etna_contracts::{flags, lbmpc_flags, Header, Sample, SourceId, TrackingStatus, VelocityCmd};
use etna_control::nlc::KanayamaNlc;
use etna_control::platform_tracking::{KinematicStability, ReferenceMotion};
use etna_control::slip_compensation::{
    compensate, SlipCompensationConfig, SlipCompensationMode, SlipInput,
};
use etna_control::tracking_controller::{ControllerKind, ControllerSection, PoseSource};
use etna_control::trajectory::{ReferenceClock, ReferenceClockOptions, SteeringGate};
use etna_control::velocity_profile::VelocityProfile;
use etna_runtime::{Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::{window_reference, Scenario};
use mpc_loop::{CycleInput, MpcLoop};
use residual::{LocalResidual, NoResidual, ResidualSource, ServiceResidual};

etna_runtime::named_counters! {
    /// Counters of the tracking controller's diagnostics.
    pub struct TrackingCounters {
        /// Cycles with stale pose feedback (zero command).
        stale_feedback,
        /// Cycles without a reference (zero command).
        no_reference,
        /// MPC cycles run.
        mpc_cycles,
        /// MPC cycles with an infeasible (or unconverged) QP: NLC alone.
        qp_infeasible_nlc_only,
        /// LB-MPC cycles without a DNN answer in time: plain MPC.
        nn_late_plain_mpc,
        /// Mode switches applied from `etna/obc/lbmpc_mode`.
        mode_switches,
        /// Mode commands refused.
        mode_refused,
        /// The mode now (0 nlc, 1 mpc, 2 lbmpc_open, 3 lbmpc_closed).
        mode,
    }
}

fn reference_clock_options(c: &ControllerSection) -> ReferenceClockOptions {
    ReferenceClockOptions {
        pre_steering: c.pre_steering,
        time_scaling: c.reference_time_scaling,
    }
}

/// The tracking controller node.
pub struct LbmpcNode {
    kind: ControllerKind,
    nlc: KanayamaNlc,
    kinematic_stability: KinematicStability,
    pose_source: PoseSource,
    period: u64,
    timeout_ticks: u64,
    reference_clock: ReferenceClock,
    /// The open-loop profile of `kind = "velocity_profile"`.
    profile: Option<VelocityProfile>,
    /// Tick of the first command computed from a reference.
    first_command_tick: Option<u64>,
    /// Tick from which the steering loop has followed this node's live
    /// commands without a gap, as the first status following one of them
    /// says (on one host a tick after the first command; on two, when the
    /// link first delivered one).
    commands_arrived_tick: Option<u64>,
    stale: u64,
    no_reference: u64,
    slip_mode: SlipCompensationMode,
    slip_config: SlipCompensationConfig,
    /// The MPC loop of the MPC kinds.
    mpc: Option<MpcLoop>,
    /// The planner's window follows this node's reference time.
    follows_reference_clock: bool,
    /// A trajectory window has been seen: the join-mid-run rule is done.
    joined: bool,
}

impl LbmpcNode {
    /// Builds the node from the scenario's `[controller]` section, running
    /// the DNN of `[controller.lbmpc] weights` in this process (the
    /// in-process runner); without weights the LB-MPC modes run the plain MPC.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let section = s.section("controller");
        let c: ControllerSection = section.parse().map_err(|e| e.to_string())?;
        let weights = etna_learning::weights_override().map_or_else(
            || {
                c.lbmpc
                    .weights
                    .as_ref()
                    .map(|w| (section.resolve(w), "[controller.lbmpc] weights"))
            },
            |w| Some((w, etna_learning::WEIGHTS_OVERRIDE_ENV)),
        );
        let residual: Box<dyn ResidualSource> = match weights {
            Some((path, from)) if c.kind.runs_mpc() => {
                Box::new(LocalResidual::load(&path).map_err(|e| format!("{from}: {e}"))?)
            }
            _ => Box::new(NoResidual),
        };
        Self::with_residual(s, residual)
    }

    /// Builds the node of the `lbmpc` process: the MPC kinds (any of which
    /// may be switched to an LB-MPC mode at run time) ask `dnn_inference`
    /// over iceoryx2 within `[controller.lbmpc] nn_deadline_ms`.
    pub fn for_process(s: &Scenario) -> Result<Self, String> {
        let c: ControllerSection = s.section("controller").parse().map_err(|e| e.to_string())?;
        let residual: Box<dyn ResidualSource> = if c.kind.runs_mpc() {
            Box::new(ServiceResidual::connect(
                std::time::Duration::from_secs_f64(c.lbmpc.nn_deadline_ms * 1e-3),
            )?)
        } else {
            Box::new(NoResidual)
        };
        Self::with_residual(s, residual)
    }

    /// Builds the node with the DNN term from `residual`.
    pub fn with_residual(s: &Scenario, residual: Box<dyn ResidualSource>) -> Result<Self, String> {
        let section = s.section("controller");
        let controller: ControllerSection = section
            .parse_checked(ControllerSection::validate)
            .map_err(|e| e.to_string())?;
        let period = etna_scenario::period_ticks(&section, "rate_hz", controller.rate_hz)
            .map_err(|e| e.to_string())?;
        let profile = match (&controller.kind, &controller.velocity_profile) {
            (ControllerKind::VelocityProfile, Some(p)) => {
                Some(VelocityProfile::load(&section.resolve(&p.path)).map_err(|e| e.to_string())?)
            }
            _ => None,
        };
        Ok(Self {
            kind: controller.kind,
            nlc: KanayamaNlc::new(&controller.nlc).map_err(|e| e.to_string())?,
            kinematic_stability: KinematicStability::new(&controller.passivity),
            pose_source: controller.pose_source,
            period,
            timeout_ticks: etna_contracts::ticks_from_seconds(controller.pose_timeout_s),
            reference_clock: ReferenceClock::new(
                reference_clock_options(&controller),
                f64::from(etna_contracts::TICK_RATE_HZ),
            ),
            profile,
            first_command_tick: None,
            commands_arrived_tick: None,
            stale: 0,
            no_reference: 0,
            slip_mode: controller.slip_compensation,
            slip_config: controller.slip,
            mpc: MpcLoop::new(&controller, residual)?,
            follows_reference_clock: controller.follows_reference_clock(),
            joined: false,
        })
    }

    fn fresh(&self, tick: u64, h: &Header) -> bool {
        h.is_fresh_at(tick, self.timeout_ticks)
    }

    /// Remark 1 as the steering loop reports it. Pre-steering counts
    /// statuses from one controller period after the live commands reached
    /// the steering loop, less the tick every node is behind (on one host:
    /// a period after the first command): the status must come from a
    /// steering step that had a command, and the rover cannot move before
    /// one arrives. On two hosts the link drops the commands until its
    /// bridge is up and then delays them by a varying few ticks; counted
    /// from the first command computed, τ started up to the whole wait late
    /// against the rover.
    fn steering_gate(&mut self, tick: u64, bus: &Bus) -> SteeringGate {
        let Some(s) = bus.steering_status.filter(|s| self.fresh(tick, &s.header)) else {
            return SteeringGate::NO_STATUS;
        };
        if let (Some(first), None) = (self.first_command_tick, self.commands_arrived_tick) {
            if s.live_since_tick != 0 && s.command_tick >= first {
                self.commands_arrived_tick = Some(s.live_since_tick.max(first + 1));
            }
        }
        SteeringGate {
            consistent: s.consistent != 0,
            status_tick: s.header.tick,
            counts_from: self
                .commands_arrived_tick
                .map(|arrived| arrived - 1 + self.period),
        }
    }

    /// Pose (x, y, θ) and body velocity (v_x, v_y, ω) of the pose source.
    fn feedback(&self, tick: u64, bus: &Bus) -> Option<([f64; 3], [f64; 3])> {
        let fresh = |h: &Header| self.fresh(tick, h);
        match self.pose_source {
            PoseSource::GroundTruth => bus.ground_truth.filter(|g| fresh(&g.header)).map(|g| {
                (
                    [g.position[0], g.position[1], g.orientation_rpy[2]],
                    g.body_velocity,
                )
            }),
            PoseSource::Estimator => bus
                .pose
                .filter(|p| fresh(&p.header))
                .map(|p| (p.pose, p.velocity)),
        }
    }
}

/// (v_x,des, ω_des) at τ + i Δt, i = 0 … N−1; beyond the window the last
/// sample it has is held.
fn horizon(
    sample: &impl Fn(f64) -> Option<etna_control::Reference>,
    tau: f64,
    dt: f64,
    now: &etna_control::Reference,
) -> [[f64; 2]; etna_control::mpc::HORIZON] {
    let mut last = [now.v, now.omega];
    std::array::from_fn(|i| {
        if let Some(r) = sample(tau + dt * i as f64) {
            last = [r.v, r.omega];
        }
        last
    })
}

/// π_k = (pitch θ, roll φ, ρ₁, ρ₂) of Eq. (4.59): the IMU attitude and the bogie angles.
fn telemetry(bus: &Bus) -> [f64; 4] {
    let [roll, pitch] = bus
        .imu
        .map_or([0.0; 2], |i| [i.orientation_rpy[0], i.orientation_rpy[1]]);
    let rho = bus.platform_state.map_or([0.0; 2], |p| p.bogie_angle);
    [pitch, roll, rho[0], rho[1]]
}

impl LbmpcNode {
    /// `kind = "velocity_profile"`: the profile's command at τ, open loop; τ
    /// pre-steers and holds while Remark 1 holds the wheels, as for a
    /// trajectory. Zero after the profile's end.
    fn play_profile(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let gate = self.steering_gate(ctx.tick, bus);
        let Some(profile) = &self.profile else {
            return;
        };
        let playing = self.reference_clock.tau() < profile.duration();
        let clock = self.reference_clock.step(ctx.tick, playing, gate);
        let velocity = if playing {
            profile.command(clock.tau)
        } else {
            [0.0; 3]
        };
        self.first_command_tick.get_or_insert(ctx.tick);
        let mut cmd = VelocityCmd::zeroed();
        cmd.header.flags = flags::VALID;
        cmd.velocity = velocity;
        let mut status = TrackingStatus::zeroed();
        status.header.flags = flags::VALID;
        status.u_cmd = [velocity[0], velocity[2]];
        status.v_des = velocity[0];
        status.omega_des = velocity[2];
        status.reference_time = clock.tau;
        status.time_scaling = clock.scaling;
        out.tracking = Some(status);
        out.velocity_cmd = Some(cmd);
    }

    /// Where the DNN term of the MPC kinds comes from (`None` for the other kinds).
    pub fn residual_source(&self) -> Option<&'static str> {
        self.mpc.as_ref().map(MpcLoop::residual_source)
    }

    /// The counters so far.
    pub fn counter_values(&self) -> TrackingCounters {
        let m = self.mpc.as_ref().map(|m| m.counters()).unwrap_or_default();
        TrackingCounters {
            stale_feedback: self.stale,
            no_reference: self.no_reference,
            mpc_cycles: m.cycles,
            qp_infeasible_nlc_only: m.qp_infeasible,
            nn_late_plain_mpc: m.nn_late,
            mode_switches: m.mode_switches,
            mode_refused: m.mode_refused,
            mode: self.mpc.as_ref().map_or(0, |m| u64::from(m.mode())),
        }
    }
}

impl Node for LbmpcNode {
    fn name(&self) -> &'static str {
        "lbmpc"
    }
    fn source(&self) -> SourceId {
        SourceId::Lbmpc
    }
    fn side(&self) -> Side {
        Side::Obc
    }
    fn inputs(&self) -> TopicSet {
        let mut inputs = TopicSet::of(&[
            Topic::trajectory,
            Topic::pose,
            Topic::ground_truth,
            Topic::steering_status,
        ]);
        if self.slip_mode != SlipCompensationMode::Off {
            inputs = inputs.with(Topic::slip);
        }
        if self.mpc.is_some() {
            inputs = inputs.with(Topic::imu).with(Topic::lbmpc_mode);
        }
        inputs
    }
    fn outputs(&self) -> TopicSet {
        let base = TopicSet::of(&[Topic::velocity_cmd, Topic::tracking]);
        if self.mpc.is_some() {
            base.with(Topic::lbmpc)
        } else {
            base
        }
    }
    fn period_ticks(&self) -> u64 {
        self.period
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        if self.kind.in_whole_body_controller() {
            return;
        }
        if self.profile.is_some() {
            self.play_profile(ctx, bus, out);
            return;
        }
        let mut cmd = VelocityCmd::zeroed();
        cmd.header.flags = flags::VALID;
        let window = bus.trajectory;
        if let (false, Some(w)) = (self.joined, window.as_ref()) {
            self.joined = true;
            // The planner starts its window at the reference time it last
            // saw: past 0, this node was restarted mid-run (issue 16) and
            // resumes there rather than at the start of the trajectory.
            if self.follows_reference_clock && w.header.is_valid() && w.t0 > 0.0 {
                self.reference_clock.resume(ctx.tick, w.t0);
            }
        }
        let sample = |t: f64| window.as_ref().and_then(|w| window_reference(w, t));
        let feedback = self.feedback(ctx.tick, bus);
        // The clock holds without a command; whether there is one is asked at the τ so far.
        let gate = self.steering_gate(ctx.tick, bus);
        let tracking = feedback.is_some() && sample(self.reference_clock.tau()).is_some();
        let clock = self.reference_clock.step(ctx.tick, tracking, gate);
        let t = clock.tau;
        let reference = sample(t);
        if reference.is_some() && feedback.is_some() && self.first_command_tick.is_none() {
            self.first_command_tick = Some(ctx.tick);
        }
        match (reference, feedback) {
            (Some(r), Some((p, body_velocity)))
                if self.kind == ControllerKind::PassivityVelocity =>
            {
                let h = window.map_or(etna_contracts::TICK_S, |w| w.dt);
                let desired = ReferenceMotion::from_sampler(sample, t, h)
                    .unwrap_or_else(|| ReferenceMotion::from_unicycle(&r, 0.0, 0.0));
                let k = self.kinematic_stability.solve(&p, &body_velocity, &desired);
                cmd.velocity = k.body_velocity();
                let mut status = TrackingStatus::zeroed();
                status.header.flags = flags::VALID;
                status.reference = [r.x, r.y, r.theta];
                status.error_body = k.error_body;
                status.u_cmd = [cmd.velocity[0], cmd.velocity[2]];
                status.v_des = r.v;
                status.omega_des = r.omega;
                status.reference_time = clock.tau;
                status.time_scaling = clock.scaling;
                out.tracking = Some(status);
            }
            (Some(r), Some((p, _))) => {
                let u = self.nlc.step(&p, &r);
                let u_cmd = match self.mpc.as_mut() {
                    Some(m) => {
                        if let Some(c) = bus.lbmpc_mode {
                            m.apply_mode_command(&c);
                        }
                        if m.due() {
                            let input = CycleInput {
                                error: u.error,
                                u_nlc: u.u,
                                reference: horizon(&sample, t, m.dt(), &r),
                                telemetry: telemetry(bus),
                            };
                            out.lbmpc = Some(m.cycle(ctx, &input));
                        }
                        m.advance();
                        let limits = self.nlc.config();
                        let u_mpc = m.u_mpc();
                        [
                            (u.u[0] + u_mpc[0]).clamp(-limits.max_v_x, limits.max_v_x),
                            (u.u[1] + u_mpc[1]).clamp(-limits.max_omega, limits.max_omega),
                        ]
                    }
                    None => u.u,
                };
                cmd.velocity = [u_cmd[0], 0.0, u_cmd[1]];
                let mut status = TrackingStatus::zeroed();
                status.header.flags = flags::VALID;
                status.reference = [r.x, r.y, r.theta];
                status.error_body = u.error;
                status.u_nlc = u.u;
                status.u_cmd = u_cmd;
                status.v_des = r.v;
                status.omega_des = r.omega;
                status.reference_time = clock.tau;
                status.time_scaling = clock.scaling;
                out.tracking = Some(status);
            }
            (None, _) => {
                self.no_reference += 1;
                cmd.header.flags |= flags::SAFE_STATE;
            }
            (_, None) => {
                self.stale += 1;
                cmd.header.flags |= flags::SAFE_STATE | flags::STALE_INPUT;
                if let Some(m) = self.mpc.as_mut() {
                    if m.due() {
                        let mut s = etna_contracts::LbmpcStatus::zeroed();
                        s.header.flags = flags::VALID;
                        s.mode = m.mode();
                        s.flags = lbmpc_flags::STALE_FEEDBACK;
                        out.lbmpc = Some(s);
                    }
                    m.advance();
                }
            }
        }
        if self.slip_mode != SlipCompensationMode::Off && cmd.header.flags & flags::SAFE_STATE == 0
        {
            let timeout = etna_contracts::ticks_from_seconds(self.slip_config.timeout_s);
            let slip = bus
                .slip
                .filter(|s| s.header.is_fresh_at(ctx.tick, timeout))
                .map(|s| SlipInput {
                    v_slip: s.v_slip_enhanced,
                    total_slip: s.slip_ratio,
                });
            cmd.velocity = compensate(
                self.slip_mode,
                &self.slip_config,
                cmd.velocity,
                slip.as_ref(),
            );
        }
        out.velocity_cmd = Some(cmd);
    }

    fn safe_outputs(&mut self, _ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
        if self.kind.in_whole_body_controller() {
            return;
        }
        let mut cmd = VelocityCmd::zeroed();
        cmd.header.flags = flags::VALID | flags::SAFE_STATE;
        out.velocity_cmd = Some(cmd);
    }

    fn faults(&self) -> u64 {
        self.stale
    }

    fn counters(&self) -> NamedCounters {
        self.counter_values().named()
    }
}
