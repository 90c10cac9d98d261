//! Node of the OBC pose estimator: the EKF of Fig. 4.1
//! ([`etna_estimation::ekf::PoseEkf`]) and the slip estimation of §4.1
//! ([`etna_estimation::slip_adaption`]).
//!
//! Every tick the node looks for new HAL samples: an IMU sample (100 Hz)
//! predicts and, with an attitude mask, updates with the AHRS roll/pitch;
//! every `wheel_odometry.rate_hz` tick the wheel odometry of Eq. (2.9),
//! slip-aware with `slip_params` (Eq. 4.1), updates the velocity; a VO
//! delta (14 Hz) updates the twist; with `absolute_pose.mode` a fix updates
//! the pose (or, differential, the twist). At `rate_hz` it publishes the
//! pose (`etna/obc/pose`), `etna/obc/ekf_status` and `etna/obc/slip`.
//!
//! The estimate starts at the first valid absolute pose fix
//! (`etna/hal/ground_truth`: the tracking system of the PEL, or the
//! simulator's); nothing is published before it, so that no consumer sees a
//! pose the estimator merely assumed. A non-finite input is refused and
//! counted; a pose with a non-finite value is never published.
//!
//! The slip adaption runs in this node rather than its own: it needs the
//! wheel odometry of every tick (which this node computes anyway) and the
//! EKF's velocity of the same tick for v̂_slip (Fig. 4.7); it never reads
//! the EKF's pose — its reference is the fix topic (§4.1.3).

use etna_contracts::{
    flags, slip_flags, EkfStatus, GroundTruth, Pose, Sample, SlipEstimate, SourceId, EKF_INPUTS,
    TICK_S,
};
use etna_estimation::ekf::{
    AbsolutePoseMode, EkfModel, Input, Outcome, PoseEkf, RelativeMotionMeasurement,
};
use etna_estimation::slip_adaption::{
    body_influence_matrix, total_slip, EnhancedSlip, SegmentOutcome, SlipAdaption, SlipParams,
};
use etna_model::platform::odometry::WheelOdometry;
use etna_runtime::{Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;

mod estimator_section;
pub use estimator_section::EstimatorSection;

etna_runtime::named_counters! {
    /// Counters of the estimator's diagnostics.
    pub struct EkfCounters {
        /// VO deltas fused.
        vo_updates,
        /// VO deltas gated out (Mahalanobis distance beyond the gate).
        vo_rejected,
        /// Times the VO fell silent beyond its timeout.
        vo_timeouts,
        /// Wheel-odometry velocities gated out.
        wo_rejected,
        /// Timeouts of the other inputs (IMU, wheel odometry, absolute pose).
        other_timeouts,
        /// Input samples refused for non-finite values (every input).
        refused_inputs,
        /// Slip-adaption segments fused.
        slip_segments,
        /// Publication ticks whose pose was withheld (not finite).
        withheld_poses,
    }
}

/// Last tick a HAL topic was consumed at.
#[derive(Debug, Clone, Copy, Default)]
struct Seen {
    imu: Option<u64>,
    vo: Option<u64>,
    fix: Option<u64>,
}

fn is_new(last: Option<u64>, tick: u64) -> bool {
    last.is_none_or(|l| tick > l)
}

/// The estimator node.
pub struct EkfNode {
    ekf: PoseEkf,
    odometry: WheelOdometry,
    slip_params: [f64; 6],
    slip_aware: bool,
    adaption: SlipAdaption,
    adapting: bool,
    enhanced: EnhancedSlip,
    enhanced_tau: f64,
    standstill_speed: f64,
    publish_period: u64,
    wo_period: u64,
    absolute_mode: AbsolutePoseMode,
    seen: Seen,
    last_tick: Option<u64>,
    /// (roll, pitch) of the newest finite AHRS sample.
    ahrs_roll_pitch: [f64; 2],
    last_twist: [f64; 3],
    last_residual: f64,
    refused_fixes: u64,
    refused_platform_states: u64,
    withheld: u64,
}

impl EkfNode {
    /// Builds the node from the scenario's platform and `[estimator]`.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let section = s.section("estimator");
        let config = EstimatorSection::from_scenario(s)?;
        let publish_period = etna_scenario::period_ticks(&section, "rate_hz", config.rate_hz)
            .map_err(|e| e.to_string())?;
        // Checked in `[estimator.wheel_odometry]` by `EstimatorSection::from_scenario`.
        let wo_period = etna_contracts::period_ticks(config.wheel_odometry.rate_hz);
        let model = EkfModel::new(&config.ekf_config()).map_err(|e| e.to_string())?;
        let odometry = WheelOdometry::new(&s.platform)
            .map_err(|e| format!("platform geometry unusable for odometry: {e:?}"))?;
        let p0 = config.slip_params.unwrap_or([0.0; 6]);
        Ok(Self {
            ekf: PoseEkf::new(model),
            odometry,
            slip_params: p0,
            slip_aware: config.slip_params.is_some() || config.slip_adaption.enabled,
            adaption: SlipAdaption::new(&config.slip_adaption, &p0),
            adapting: config.slip_adaption.enabled,
            enhanced: EnhancedSlip::default(),
            enhanced_tau: config.slip_adaption.enhanced_slip_time_constant_s,
            standstill_speed: config.slip_adaption.standstill_speed,
            publish_period,
            wo_period,
            absolute_mode: config.absolute_pose.mode,
            seen: Seen::default(),
            last_tick: None,
            ahrs_roll_pitch: [0.0; 2],
            last_twist: [0.0; 3],
            last_residual: 0.0,
            refused_fixes: 0,
            refused_platform_states: 0,
            withheld: 0,
        })
    }

    /// The filter (tests, inspection).
    pub fn filter(&self) -> &PoseEkf {
        &self.ekf
    }

    /// The slip adaption (tests, inspection).
    pub fn adaption(&self) -> &SlipAdaption {
        &self.adaption
    }

    /// The counters so far.
    pub fn counter_values(&self) -> EkfCounters {
        let s = |i: Input| self.ekf.stats(i);
        EkfCounters {
            vo_updates: s(Input::Vo).accepted,
            vo_rejected: s(Input::Vo).rejected,
            vo_timeouts: s(Input::Vo).timeouts,
            wo_rejected: s(Input::WheelOdometry).rejected,
            other_timeouts: s(Input::Imu).timeouts
                + s(Input::WheelOdometry).timeouts
                + s(Input::AbsolutePose).timeouts,
            refused_inputs: Input::ALL.iter().map(|i| s(*i).refused).sum::<u64>()
                + self.refused_fixes
                + self.refused_platform_states,
            slip_segments: self.adaption.counts().0,
            withheld_poses: self.withheld,
        }
    }

    /// Slip-aware body twist of Eq. (4.1) with the current p (plain v̄ without p).
    fn slip_aware(&self, twist: &[f64; 3], rho_bar: f64) -> [f64; 3] {
        if !self.slip_aware {
            return *twist;
        }
        let [roll, pitch] = self.ahrs_roll_pitch;
        let c = body_influence_matrix(twist, roll, pitch, rho_bar);
        let slip = c * SlipParams::from(self.slip_params);
        [twist[0] - slip[0], twist[1] - slip[1], twist[2] - slip[2]]
    }

    fn step_inputs(&mut self, tick: u64, bus: &Bus, twist: Option<[f64; 3]>, rho_bar: f64) {
        let t = tick as f64 * TICK_S;
        let fix = bus
            .ground_truth
            .filter(|g| g.header.is_valid() && is_new(self.seen.fix, g.header.tick));
        if let Some(g) = &fix {
            self.seen.fix = Some(g.header.tick);
        }
        if !self.ekf.started() {
            if let Some(g) = fix {
                let v = twist.unwrap_or([0.0; 3]);
                let rpy = [
                    g.orientation_rpy[0],
                    g.orientation_rpy[1],
                    g.orientation_rpy[2],
                ];
                if self.ekf.start(t, &g.position, &rpy, &[v[0], v[1], 0.0]) == Outcome::Refused {
                    self.refused_fixes += 1;
                }
            }
            return;
        }
        if let Some(imu) = bus
            .imu
            .filter(|i| i.header.is_valid() && is_new(self.seen.imu, i.header.tick))
        {
            self.seen.imu = Some(imu.header.tick);
            let ti = imu.header.tick as f64 * TICK_S;
            self.ekf.imu(
                ti,
                &imu.angular_velocity,
                &imu.linear_acceleration,
                &imu.orientation_rpy,
            );
            let [r, p, _] = imu.orientation_rpy;
            if r.is_finite() && p.is_finite() {
                self.ahrs_roll_pitch = [r, p];
            }
        }
        if let Some(v) = twist.filter(|_| tick.is_multiple_of(self.wo_period)) {
            let v = self.slip_aware(&v, rho_bar);
            self.ekf.wheel_odometry(t, &[v[0], v[1]]);
        }
        if let Some(vo) = bus
            .vo
            .filter(|v| v.header.is_valid() && is_new(self.seen.vo, v.header.tick))
        {
            self.seen.vo = Some(vo.header.tick);
            let delta = RelativeMotionMeasurement {
                interval_s: vo.interval_ns as f64 * 1e-9,
                delta_position: vo.delta_position,
                delta_rpy: vo.delta_rpy,
                variance: vo.variance,
            };
            self.ekf
                .vo(vo.header.tick as f64 * TICK_S, &delta, vo.valid != 0);
        }
        if let Some(g) = fix.filter(|_| self.absolute_mode != AbsolutePoseMode::Off) {
            self.ekf.absolute_pose(
                g.header.tick as f64 * TICK_S,
                &g.position,
                &g.orientation_rpy,
            );
        }
        self.ekf.check_timeouts(t);
        if let Some(g) = fix.filter(|_| self.adapting) {
            self.adapt(&g);
        }
    }

    fn adapt(&mut self, g: &GroundTruth) {
        let pose = [g.position[0], g.position[1], g.orientation_rpy[2]];
        if let SegmentOutcome::Fused(_) = self.adaption.reference(&pose) {
            self.slip_params = self.adaption.params();
        }
    }

    fn publish(&mut self, out: &mut Outbox) {
        let e = &self.ekf;
        let x = e.state();
        let mut pose = Pose::zeroed();
        pose.header.flags = flags::VALID;
        pose.pose = e.planar_pose();
        pose.velocity = e.body_twist();
        pose.covariance = e.planar_covariance();
        pose.odometry_residual = self.last_residual;
        pose.position_z = x.position.z;
        pose.attitude_rpy = x.rpy();
        pose.attitude_rpy[2] = pose.pose[2];
        pose.velocity_variance = e.body_twist_variance();
        if pose.first_non_finite().is_some() {
            self.withheld += 1;
        } else {
            out.pose = Some(pose);
        }

        let mut status = EkfStatus::zeroed();
        status.header.flags = flags::VALID;
        for (i, input) in Input::ALL.iter().enumerate().take(EKF_INPUTS) {
            let s = e.stats(*input);
            let m = e.model().input(*input);
            status.accepted[i] = s.accepted as u32;
            status.rejected[i] = s.rejected as u32;
            status.timeouts[i] = s.timeouts as u32;
            status.refused[i] = s.refused as u32;
            if s.silent {
                status.silent |= 1 << i;
            }
            status.mahalanobis[i] = s.last_mahalanobis;
            status.gate[i] = match (m.enabled, m.gate.is_finite()) {
                (false, _) => 0.0,
                (true, true) => m.gate,
                (true, false) => -1.0,
            };
        }
        status.refused[Input::AbsolutePose as usize] += self.refused_fixes as u32;
        status.refused[Input::WheelOdometry as usize] += self.refused_platform_states as u32;
        let inn = |i: Input| e.stats(i).last_innovation;
        status
            .innovation_wo
            .copy_from_slice(&inn(Input::WheelOdometry)[..3]);
        status.innovation_vo = inn(Input::Vo);
        status
            .innovation_attitude
            .copy_from_slice(&inn(Input::ImuAttitude)[3..]);
        status.innovation_absolute = inn(Input::AbsolutePose);
        status.gyro_bias = x.gyro_bias.into();
        status.accel_bias = x.accel_bias.into();
        out.ekf_status = Some(status);

        let mut slip = SlipEstimate::zeroed();
        slip.header.flags = flags::VALID;
        slip.p = self.slip_params;
        if self.adapting {
            slip.std = self.adaption.std();
            slip.flags |= slip_flags::ADAPTING;
        }
        if self.slip_aware {
            slip.flags |= slip_flags::SLIP_AWARE;
        }
        if self.adaption.last_rejected() {
            slip.flags |= slip_flags::SEGMENT_REJECTED;
        }
        let v_bar = self.last_twist;
        let [roll, pitch] = self.ahrs_roll_pitch;
        let model_slip =
            body_influence_matrix(&v_bar, roll, pitch, 0.0) * SlipParams::from(self.slip_params);
        slip.v_slip = model_slip.into();
        slip.v_slip_enhanced = self.enhanced.estimate();
        slip.slip_ratio = total_slip(&slip.v_slip_enhanced, &v_bar, self.standstill_speed);
        slip.segment_distance = self.adaption.segment_distance();
        slip.segment_innovation = self.adaption.last_innovation();
        let (fused, rejected) = self.adaption.counts();
        slip.segments = fused as u32;
        slip.rejected_segments = rejected as u32;
        out.slip = Some(slip);
    }
}

impl Node for EkfNode {
    fn name(&self) -> &'static str {
        "ekf"
    }
    fn source(&self) -> SourceId {
        SourceId::Ekf
    }
    fn side(&self) -> Side {
        Side::Obc
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::of(&[
            Topic::platform_state,
            Topic::imu,
            Topic::vo,
            Topic::ground_truth,
        ])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::pose, Topic::ekf_status, Topic::slip])
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn publish_period_ticks(&self, _topic: Topic) -> u64 {
        // It filters every tick but publishes at `[estimator] rate_hz`.
        self.publish_period
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let Some(state) = bus.platform_state else {
            return;
        };
        let tick = state.header.tick;
        let dt = self
            .last_tick
            .filter(|l| tick > *l)
            .map(|l| (tick - l) as f64 * TICK_S);
        self.last_tick = Some(tick);
        let finite = state
            .steering_angle
            .iter()
            .chain(state.wheel_speed.iter())
            .chain(state.bogie_angle.iter())
            .all(|v| v.is_finite());
        if !finite {
            self.refused_platform_states += 1;
        }
        let rho_bar = 0.5 * (state.bogie_angle[0] + state.bogie_angle[1]);
        let twist = finite.then(|| {
            let o = self
                .odometry
                .estimate(&state.steering_angle, &state.wheel_speed);
            self.last_residual = o.residual;
            o.velocity
        });
        if let Some(v) = twist {
            self.last_twist = v;
            if let Some(dt) = dt.filter(|_| self.adapting) {
                let [roll, pitch] = self.ahrs_roll_pitch;
                self.adaption.odometry(dt, &v, roll, pitch, rho_bar);
            }
        }
        self.step_inputs(tick, bus, twist, rho_bar);
        if !self.ekf.started() {
            return;
        }
        if let (Some(v), Some(dt)) = (twist.filter(|_| tick.is_multiple_of(self.wo_period)), dt) {
            let v_ekf = self.ekf.body_twist();
            self.enhanced
                .update(dt * self.wo_period as f64, &v, &v_ekf, self.enhanced_tau);
        }
        if ctx.tick.is_multiple_of(self.publish_period) {
            self.publish(out);
        }
    }

    fn faults(&self) -> u64 {
        let c = self.counter_values();
        c.refused_inputs + c.withheld_poses
    }

    fn counters(&self) -> NamedCounters {
        self.counter_values().named()
    }
}
