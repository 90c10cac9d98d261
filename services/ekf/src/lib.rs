//! Node of the OBC pose estimator v1: integrates the wheel odometry (least
//! squares of Eq. 2.9) every tick with the IMU yaw rate when it is fresh,
//! and publishes the pose at its rate. The full EKF (Fig. 4.1) comes later.
//!
//! The estimate starts at the first valid absolute pose fix
//! (`etna/hal/ground_truth`: the tracking system of the PEL, or the
//! simulator's); nothing is published before it, so that no consumer sees a
//! pose the estimator merely assumed.

use etna_contracts::{flags, GroundTruth, Pose, Sample, SourceId};
use etna_estimation::odometry_pose::OdometryPoseEstimator;
use etna_runtime::{Bus, NamedCounters, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;

mod estimator_section;
pub use estimator_section::EstimatorSection;

/// An IMU sample older than this many ticks is not used.
pub const IMU_TIMEOUT_TICKS: u64 = 20;

/// The estimator node.
pub struct EkfNode {
    estimator: OdometryPoseEstimator,
    publish_period: u64,
    use_gyro: bool,
    initialised: bool,
    last_tick: Option<u64>,
    gyro_steps: u64,
}

impl EkfNode {
    /// Builds the node from the scenario's platform and `[estimator]`.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let section = s.section("estimator");
        let config: EstimatorSection = section.parse().map_err(|e| e.to_string())?;
        let publish_period = etna_scenario::period_ticks(&section, "rate_hz", config.rate_hz)
            .map_err(|e| e.to_string())?;
        config
            .odometry
            .validate()
            .map_err(|(key, reason)| section.error_at(key, reason).to_string())?;
        // The pose is a placeholder until the first fix resets it.
        let estimator = OdometryPoseEstimator::new(&s.platform, &config.odometry, [0.0; 3])
            .map_err(|e| format!("platform geometry unusable for odometry: {e:?}"))?;
        Ok(Self {
            estimator,
            publish_period,
            use_gyro: config.use_gyro,
            initialised: false,
            last_tick: None,
            gyro_steps: 0,
        })
    }
}

etna_runtime::named_counters! {
    /// Counters of the estimator's diagnostics.
    pub struct EkfCounters {
        /// Integration steps that used the gyro yaw rate.
        gyro_steps,
    }
}

impl EkfNode {
    /// The counters so far.
    pub fn counter_values(&self) -> EkfCounters {
        EkfCounters {
            gyro_steps: self.gyro_steps,
        }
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
        TopicSet::of(&[Topic::platform_state, Topic::imu, Topic::ground_truth])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::pose])
    }
    fn period_ticks(&self) -> u64 {
        1
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let Some(state) = bus.platform_state else {
            return;
        };
        let tick = state.header.tick;
        if !self.initialised {
            let Some(fix) = bus.ground_truth.as_ref().and_then(pose_fix) else {
                return;
            };
            self.estimator.reset(fix, [0.0; 3]);
            self.initialised = true;
        } else if let Some(last) = self.last_tick {
            if tick > last {
                let dt = etna_contracts::seconds_from_ticks(tick - last);
                let gyro = bus
                    .imu
                    .filter(|i| self.use_gyro && i.header.is_fresh_at(tick, IMU_TIMEOUT_TICKS))
                    .map(|i| i.angular_velocity[2]);
                if gyro.is_some() {
                    self.gyro_steps += 1;
                }
                self.estimator
                    .step(dt, &state.steering_angle, &state.wheel_speed, gyro);
            }
        }
        self.last_tick = Some(tick);
        if ctx.tick.is_multiple_of(self.publish_period) {
            let e = self.estimator.estimate();
            let mut pose = Pose::zeroed();
            pose.header.flags = flags::VALID;
            pose.pose = e.pose;
            pose.velocity = e.velocity;
            pose.covariance = [
                e.covariance[0],
                0.0,
                0.0,
                0.0,
                e.covariance[1],
                0.0,
                0.0,
                0.0,
                e.covariance[2],
            ];
            pose.odometry_residual = e.residual;
            out.pose = Some(pose);
        }
    }

    fn counters(&self) -> NamedCounters {
        self.counter_values().named()
    }
}

/// (x, y, θ) of a valid, finite absolute fix.
fn pose_fix(g: &GroundTruth) -> Option<[f64; 3]> {
    let pose = [g.position[0], g.position[1], g.orientation_rpy[2]];
    (g.header.is_valid() && pose.iter().all(|v| v.is_finite())).then_some(pose)
}
