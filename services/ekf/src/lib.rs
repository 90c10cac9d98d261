//! Node of the OBC pose estimator v1: integrates the wheel odometry (least
//! squares of Eq. 2.9) every tick with the IMU yaw rate when it is fresh,
//! and publishes the pose at its rate. The full EKF (Fig. 4.1) comes later.

use etna_contracts::{flags, Pose, Sample, SourceId};
use etna_estimation::odometry_pose::OdometryPoseEstimator;
use etna_runtime::{Bus, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;

/// An IMU sample older than this many ticks is not used.
pub const IMU_TIMEOUT_TICKS: u64 = 20;

/// The estimator node.
pub struct EkfNode {
    estimator: OdometryPoseEstimator,
    publish_period: u64,
    use_gyro: bool,
    last_tick: Option<u64>,
    gyro_steps: u64,
}

impl EkfNode {
    /// Builds the node from the scenario; the initial pose is the simulator's.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let p = &s.simulator.initial_pose;
        let estimator =
            OdometryPoseEstimator::new(&s.platform, &s.estimator.odometry, [p.x, p.y, p.theta])
                .map_err(|e| format!("platform geometry unusable for odometry: {e:?}"))?;
        Ok(Self {
            estimator,
            publish_period: u64::from(1000 / s.estimator.rate_hz),
            use_gyro: s.estimator.use_gyro,
            last_tick: None,
            gyro_steps: 0,
        })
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
        TopicSet::of(&[Topic::platform_state, Topic::imu])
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
        if let Some(last) = self.last_tick {
            if tick > last {
                let dt = (tick - last) as f64 / 1000.0;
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

    /// 0: integration steps that used the gyro yaw rate.
    fn counters(&self) -> [u64; 8] {
        [self.gyro_steps, 0, 0, 0, 0, 0, 0, 0]
    }
}
