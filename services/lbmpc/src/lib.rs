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
//! The DNN's telemetry π_k (IMU attitude, bogie angles; Eq. 4.59) counts
//! only when fresh (within `pose_timeout_s`, as the pose feedback): the bus
//! keeps a topic's last sample forever, and a silent IMU would otherwise
//! feed the network its last attitude for as long as it stays silent.
//! While Γ_k holds a π that was not fresh the cycle runs the plain MPC
//! (flag `NN_LATE`, counter `nn_late_plain_mpc`), as without an answer.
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
use etna_control::InvalidParameter;
use etna_runtime::{Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::{window_reference, Scenario, Section};
use mpc_loop::{CycleInput, MpcCounters, MpcLoop};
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
        /// LB-MPC cycles without a DNN answer in time, or not asked because
        /// Γ_k held stale telemetry: plain MPC.
        nn_late_plain_mpc,
        /// Mode switches applied from `etna/obc/lbmpc_mode`.
        mode_switches,
        /// Mode commands refused.
        mode_refused,
        /// The mode now (0 nlc, 1 mpc, 2 lbmpc_open, 3 lbmpc_closed).
        mode,
    }
}

/// `[controller]` parsed and checked ([`validate_controller`]), each
/// refusal at its key's line, with the controller period in ticks. Every
/// constructor reads the section through this before using a value.
fn controller_section(section: &Section) -> Result<(ControllerSection, u64), String> {
    let c: ControllerSection = section
        .parse_checked(validate_controller)
        .map_err(|e| e.to_string())?;
    let period =
        etna_scenario::period_ticks(section, "rate_hz", c.rate_hz).map_err(|e| e.to_string())?;
    Ok((c, period))
}

/// [`ControllerSection::validate`] and what this node adds: an MPC kind
/// waits for the DNN's answer inside one controller step (real time), so
/// `nn_deadline_ms` cannot exceed the controller period — a longer one
/// overruns the step whenever the server is late, and a huge one (1e300)
/// is no duration at all. (The other kinds never wait: their default
/// deadline need not fit a fast controller.)
fn validate_controller(c: &ControllerSection) -> Result<(), InvalidParameter> {
    c.validate()?;
    // A rate that does not divide the tick rate is refused by `period_ticks`.
    if c.kind.runs_mpc() && etna_contracts::rate_divides_tick_rate(c.rate_hz) {
        let period_ms = 1e3 / f64::from(c.rate_hz);
        if c.lbmpc.nn_deadline_ms > period_ms {
            return Err(InvalidParameter::new(
                "nn_deadline_ms",
                format!(
                    "must be ≤ the controller period, {period_ms} ms (rate_hz = {}): lbmpc \
                     waits for the DNN within one controller step; got {}",
                    c.rate_hz, c.lbmpc.nn_deadline_ms
                ),
            ));
        }
    }
    Ok(())
}

/// The DNN deadline of a checked `[controller.lbmpc]`.
fn nn_deadline(c: &ControllerSection) -> Result<std::time::Duration, String> {
    std::time::Duration::try_from_secs_f64(c.lbmpc.nn_deadline_ms * 1e-3).map_err(|e| {
        format!(
            "[controller.lbmpc] `nn_deadline_ms` = {}: {e}",
            c.lbmpc.nn_deadline_ms
        )
    })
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
        let (c, _) = controller_section(&section)?;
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
        let (c, _) = controller_section(&s.section("controller"))?;
        let residual: Box<dyn ResidualSource> = if c.kind.runs_mpc() {
            Box::new(ServiceResidual::connect(nn_deadline(&c)?)?)
        } else {
            Box::new(NoResidual)
        };
        Self::with_residual(s, residual)
    }

    /// Builds the node with the DNN term from `residual`.
    pub fn with_residual(s: &Scenario, residual: Box<dyn ResidualSource>) -> Result<Self, String> {
        let section = s.section("controller");
        let (controller, period) = controller_section(&section)?;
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

/// π_k = (pitch θ, roll φ, ρ₁, ρ₂) of Eq. (4.59): the IMU attitude and the
/// bogie angles, and whether both were fresh at `tick` (at most
/// `timeout_ticks` old). A part that is not fresh is zero and the cycle says
/// so, so that the MPC loop does not hand the DNN an attitude the rover may
/// have left long ago (or, before the first IMU sample, never had).
fn telemetry(bus: &Bus, tick: u64, timeout_ticks: u64) -> ([f64; 4], bool) {
    let imu = bus
        .imu
        .filter(|i| i.header.is_fresh_at(tick, timeout_ticks));
    let platform = bus
        .platform_state
        .filter(|p| p.header.is_fresh_at(tick, timeout_ticks));
    let [roll, pitch] = imu.map_or([0.0; 2], |i| [i.orientation_rpy[0], i.orientation_rpy[1]]);
    let rho = platform.map_or([0.0; 2], |p| p.bogie_angle);
    (
        [pitch, roll, rho[0], rho[1]],
        imu.is_some() && platform.is_some(),
    )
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

    /// The MPC loop's own counters (`None` for the kinds without one), with
    /// what the diagnostics' eight counters cannot hold (e.g. which of the
    /// plain-MPC cycles were for stale telemetry).
    pub fn mpc_counters(&self) -> Option<MpcCounters> {
        self.mpc.as_ref().map(MpcLoop::counters)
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
                let timeout_ticks = self.timeout_ticks;
                let u_cmd = match self.mpc.as_mut() {
                    Some(m) => {
                        if let Some(c) = bus.lbmpc_mode {
                            m.apply_mode_command(&c);
                        }
                        if m.due() {
                            let (telemetry, fresh) = telemetry(bus, ctx.tick, timeout_ticks);
                            let input = CycleInput {
                                error: u.error,
                                u_nlc: u.u,
                                reference: horizon(&sample, t, m.dt(), &r),
                                telemetry,
                            };
                            out.lbmpc = Some(m.cycle_with_telemetry(ctx, &input, fresh));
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

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::{GroundTruth, Imu, PlatformState, Trajectory};
    use etna_learning::SEQUENCE;
    use etna_runtime::ClockMode;
    use residual::{FeatureMatrix, Residual};
    use std::path::Path;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::Arc;

    const HEAD: &str = "[scenario]\nname = \"lbmpc\"\nduration_s = 4.0\n\
                        [trajectory]\nkind = \"figure_eight\"\n";

    fn scenario(controller: &str) -> Scenario {
        Scenario::parse(Path::new("c.toml"), &format!("{HEAD}{controller}")).unwrap()
    }

    /// `[controller]` of kind lbmpc_closed with `[controller.lbmpc] nn_deadline_ms = deadline` at line 9.
    fn with_deadline(deadline: &str) -> Scenario {
        scenario(&format!(
            "[controller]\nkind = \"lbmpc_closed\"\n[controller.lbmpc]\nnn_deadline_ms = {deadline}\n"
        ))
    }

    #[test]
    fn a_bad_nn_deadline_is_refused_at_its_line_before_it_is_used() {
        // 25 ms: longer than the 20 ms period of the 50 Hz controller.
        for bad in ["-5", "0", "nan", "inf", "1e300", "25"] {
            let s = with_deadline(bad);
            for e in [
                LbmpcNode::for_process(&s).err(),
                LbmpcNode::from_scenario(&s).err(),
                LbmpcNode::with_residual(&s, Box::new(NoResidual)).err(),
            ] {
                let e = e.unwrap_or_else(|| panic!("nn_deadline_ms = {bad} accepted"));
                assert!(e.starts_with("c.toml:9:"), "{bad}: {e}");
                assert!(e.contains("`nn_deadline_ms`"), "{bad}: {e}");
            }
        }
        let e = LbmpcNode::for_process(&with_deadline("25")).err().unwrap();
        assert!(e.contains("controller period, 20 ms"), "{e}");
        // The whole period is the longest deadline.
        assert!(LbmpcNode::with_residual(&with_deadline("20"), Box::new(NoResidual)).is_ok());
        // A kind that never asks the DNN keeps the default at 500 Hz (2 ms).
        let fast = |kind: &str| {
            let s = scenario(&format!("[controller]\nkind = \"{kind}\"\nrate_hz = 500\n"));
            LbmpcNode::with_residual(&s, Box::new(NoResidual)).err()
        };
        assert_eq!(fast("nlc"), None);
        let e = fast("mpc").expect("5 ms within a 2 ms step refused");
        assert!(e.contains("`nn_deadline_ms`") && e.contains("2 ms"), "{e}");
        assert_eq!(
            nn_deadline(&ControllerSection::default()).map(|d| d.as_micros()),
            Ok(5000)
        );
    }

    /// Answers every request, counting them.
    struct Counting {
        asked: Arc<AtomicU64>,
    }

    const ANSWER: Residual = [1e-3; 3 * etna_control::mpc::HORIZON];

    impl ResidualSource for Counting {
        fn predict(&mut self, _ctx: &StepContext, _features: &FeatureMatrix) -> Option<Residual> {
            self.asked.fetch_add(1, Ordering::Relaxed);
            Some(ANSWER)
        }
        fn describe(&self) -> &'static str {
            "counting test source"
        }
    }

    fn valid<T: Sample>(mut s: T, tick: u64) -> T {
        s.header_mut().flags = flags::VALID;
        s.header_mut().tick = tick;
        s
    }

    /// A straight line along x at 0.3 m/s from t = 0, 6.3 s long.
    fn straight_line() -> Trajectory {
        let mut w = valid(Trajectory::zeroed(), 0);
        w.n_points = w.x.len() as u32;
        w.dt = 0.1;
        for i in 0..w.x.len() {
            w.x[i] = 0.03 * i as f64;
            w.v[i] = 0.3;
        }
        w
    }

    /// The rover on the line at `tick`.
    fn on_the_line(tick: u64) -> GroundTruth {
        let mut g = valid(GroundTruth::zeroed(), tick);
        g.position[0] = 0.3 * tick as f64 * 1e-3;
        g.body_velocity[0] = 0.3;
        g
    }

    fn imu(tick: u64) -> Imu {
        let mut i = valid(Imu::zeroed(), tick);
        i.orientation_rpy = [0.02, -0.05, 0.0];
        i
    }

    /// Runs a node of `kind` whose DNN always answers over MPC cycles
    /// 0 … `cycles` − 1 (one every 100 ticks), the IMU publishing at the
    /// ticks `imu_at` says; returns the statuses and how often the DNN was
    /// asked.
    fn drive(
        kind: &str,
        cycles: u64,
        imu_at: impl Fn(u64) -> bool,
    ) -> (LbmpcNode, Vec<etna_contracts::LbmpcStatus>, u64) {
        let s = scenario(&format!(
            "[controller]\nkind = \"{kind}\"\npre_steering = false\n\
             reference_time_scaling = false\n"
        ));
        let asked = Arc::new(AtomicU64::new(0));
        let source = Counting {
            asked: Arc::clone(&asked),
        };
        let mut node = LbmpcNode::with_residual(&s, Box::new(source)).unwrap();
        let mut bus = Bus {
            trajectory: Some(straight_line()),
            ..Bus::default()
        };
        let mut statuses = Vec::new();
        for tick in (0..cycles * 100).step_by(node.period_ticks() as usize) {
            bus.ground_truth = Some(on_the_line(tick));
            bus.platform_state = Some(valid(PlatformState::zeroed(), tick));
            if imu_at(tick) {
                // The bus keeps it when the IMU falls silent.
                bus.imu = Some(imu(tick));
            }
            let ctx = StepContext {
                tick,
                now_ns: tick * 1_000_000,
                clock: ClockMode::Lockstep,
            };
            let mut out = Outbox::default();
            node.step(&ctx, &bus, &mut out);
            assert!(out.velocity_cmd.is_some(), "tick {tick}: no command");
            statuses.extend(out.lbmpc);
        }
        assert_eq!(statuses.len() as u64, cycles);
        (node, statuses, asked.load(Ordering::Relaxed))
    }

    #[test]
    fn a_silent_imu_keeps_the_residual_out_until_gamma_holds_l_fresh_cycles() {
        let warmup = SEQUENCE - 1;
        // The IMU falls silent after tick 1200 (cycle 12) and is back from
        // tick 2100 (cycle 21); with pose_timeout_s = 0.2 its last sample
        // is stale from cycle 15 on.
        let silent = 1201..2100;
        let (node, st, asked) = drive("lbmpc_closed", 32, |tick| !silent.contains(&tick));
        let answered = |s: &etna_contracts::LbmpcStatus| s.flags == 0 && s.nn_offset == ANSWER;
        let plain = |s: &etna_contracts::LbmpcStatus| {
            s.flags == lbmpc_flags::NN_LATE && s.nn_offset == [0.0; 3 * etna_control::mpc::HORIZON]
        };
        for s in &st[..warmup] {
            assert_eq!(s.flags, lbmpc_flags::NN_WARMUP);
        }
        for (k, s) in st.iter().enumerate().take(15).skip(warmup) {
            assert!(answered(s), "cycle {k}: {s:?}");
        }
        for (k, s) in st.iter().enumerate().skip(15) {
            if k < 21 {
                assert_eq!(s.telemetry, [0.0; 4], "cycle {k}: a stale attitude logged");
            } else {
                assert_eq!(s.telemetry[..2], [-0.05, 0.02], "cycle {k}: (pitch, roll)");
            }
            // From cycle 21 Γ_k fills with fresh cycles again: asked at 30.
            if k < 30 {
                assert!(plain(s), "cycle {k}: {s:?}");
            } else {
                assert!(answered(s), "cycle {k}: {s:?}");
            }
        }
        assert_eq!(
            asked,
            (15 - warmup as u64) + 2,
            "the DNN was asked with stale telemetry"
        );
        let c = node.counter_values();
        assert_eq!(c.nn_late_plain_mpc, 15, "{c:?}");
        let m = node.mpc_counters().unwrap();
        assert_eq!((m.nn_requests, m.stale_telemetry), (asked, 15), "{m:?}");
    }

    #[test]
    fn before_the_first_imu_sample_the_residual_is_not_applied() {
        let (node, st, asked) = drive("lbmpc_closed", 12, |_| false);
        let (_, mpc, _) = drive("mpc", 12, |_| false);
        assert_eq!(asked, 0);
        for (k, (s, m)) in st.iter().zip(&mpc).enumerate().skip(SEQUENCE - 1) {
            assert_eq!(s.flags, lbmpc_flags::NN_LATE, "cycle {k}");
            assert_eq!(s.nn_offset, m.nn_offset, "cycle {k}");
            assert_eq!(
                (s.u_mpc, s.predicted),
                (m.u_mpc, m.predicted),
                "cycle {k}: not the plain MPC"
            );
        }
        assert_eq!(node.counter_values().nn_late_plain_mpc, 3);
    }
}
