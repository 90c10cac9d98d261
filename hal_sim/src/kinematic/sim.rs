//! [`KinematicSim`]: the kinematic platform behind [`RobotSimulator`].

use super::body_motion::{integrate_se2, ContactVelocityFit};
use super::steering_drive::SteeringDrive;
use super::terrain_pose::{KinematicTerrain, TerrainPose};
use super::wheel_drive::WheelDrive;
use crate::config::SimConfig;
use crate::physics::terrain_file::named_terrain;
use crate::simulator::{ActuatorCommand, RobotSimulator, RobotState, WheelMode, MAX_ARM_JOINTS};
use etna_model::slip::{slip_aware_velocity, Attitude, BodySlipParams};
use etna_model::STANDARD_GRAVITY;
use etna_model::{PlatformModel, N_WHEELS};

/// Kinematic LRU platform, on flat ground (z = 0, roll = pitch = 0) or on a
/// terrain (`[simulator.kinematic] terrain`) that gives the body its attitude
/// and height while the planar motion stays horizontal.
///
/// Per step (commands already clipped to Table 2.2 by the HAL): steering
/// position loops, propulsion drives (velocity lag or torque against the wheel load),
/// then the body moves with the least-squares body velocity v̄ of the mean
/// contact velocities over the step (Eq. (2.9)), integrated exactly on SE(2)
/// (Eq. 4.23). With `[simulator.body_slip] p` it moves with
/// v = v̄ − v_slip(v̄, p, F) instead (Eq. 4.1/4.2), F from the attitude at
/// the start of the step: v̄ is what noise-free wheel odometry measures, v
/// is the ground truth.
/// The arm is held at its configured pose (brakes / position hold); applied
/// arm torques are recorded only. Deterministic, no allocation in `step`.
#[derive(Debug, Clone)]
pub struct KinematicSim {
    wheel_radius: f64,
    steering: SteeringDrive,
    wheel: WheelDrive,
    motor_torque_constant: f64,
    fit: ContactVelocityFit,
    contact_residual: f64,
    terrain: Option<KinematicTerrain>,
    body_slip: Option<BodySlipParams>,
    wheel_odometry_velocity: [f64; 3],
    state: RobotState,
}

impl KinematicSim {
    /// Builds the simulator at the configured initial pose, wheels at rest,
    /// steering at 0, arm at `config.arm.initial_q`, on the configured
    /// terrain (an unreadable terrain file is refused).
    pub fn from_config(platform: &PlatformModel, config: &SimConfig) -> Result<Self, String> {
        let terrain = match &config.kinematic.terrain {
            Some(name) => Some(named_terrain(name).map_err(|e| e.to_string())?),
            None => None,
        };
        Ok(Self::with_terrain(platform, config, terrain))
    }

    /// As [`KinematicSim::from_config`] on flat ground (no terrain is read).
    pub fn new(platform: &PlatformModel, config: &SimConfig) -> Self {
        Self::with_terrain(platform, config, None)
    }

    /// As [`KinematicSim::from_config`] with the terrain given (`None`: flat).
    pub fn with_terrain(
        platform: &PlatformModel,
        config: &SimConfig,
        terrain: Option<crate::physics::Terrain>,
    ) -> Self {
        let d = &config.drives;
        let mass_share = platform.mass / N_WHEELS as f64;
        let wheel = WheelDrive {
            speed_time_constant: d.wheel_speed_time_constant,
            equivalent_inertia: d.wheel_inertia
                + mass_share * platform.wheel_radius * platform.wheel_radius,
            damping: d.wheel_damping,
            rolling_friction: d.rolling_resistance_coefficient
                * mass_share
                * STANDARD_GRAVITY
                * platform.wheel_radius,
            friction_smoothing_speed: d.rolling_friction_smoothing_speed,
            speed_limit: platform.limits.wheel_speed,
            torque_limit: platform.limits.wheel_torque,
        };
        // A validated configuration has one limit per joint; be safe anyway.
        let arm_joints = config
            .arm
            .initial_q
            .len()
            .min(config.arm.torque_limits.len())
            .min(MAX_ARM_JOINTS);
        let terrain = terrain.map(|t| KinematicTerrain::new(platform, t));
        let p = &config.initial_pose;
        let at = terrain
            .as_ref()
            .map_or(TerrainPose::FLAT, |t| t.pose_at([p.x, p.y, p.theta]));
        let mut state = RobotState {
            position: [p.x, p.y, at.height],
            orientation_rpy: [at.roll, at.pitch, p.theta],
            arm_joints,
            ..RobotState::default()
        };
        state.arm_q[..arm_joints].copy_from_slice(&config.arm.initial_q[..arm_joints]);
        Self {
            wheel_radius: platform.wheel_radius,
            steering: SteeringDrive {
                gain: d.steering_gain,
                rate_limit: platform.limits.steering_rate,
                angle_limit: platform.limits.steering_angle,
            },
            wheel,
            motor_torque_constant: d.motor_torque_constant,
            fit: ContactVelocityFit::new(platform),
            contact_residual: 0.0,
            terrain,
            body_slip: config.body_slip.map(|b| BodySlipParams { p: b.p }),
            wheel_odometry_velocity: [0.0; 3],
            state,
        }
    }

    /// ‖M v_plf − v_contact‖ of the last step, m/s (Eq. (2.9)): the speed
    /// at which the wheels skid because the steering is not constraint-consistent.
    pub fn contact_residual(&self) -> f64 {
        self.contact_residual
    }

    /// v̄ of the last step: the body twist the wheel kinematics give (what
    /// noise-free wheel odometry measures), before the body slip.
    pub fn wheel_odometry_velocity(&self) -> [f64; 3] {
        self.wheel_odometry_velocity
    }

    /// The terrain, if the core has one.
    pub fn terrain(&self) -> Option<&KinematicTerrain> {
        self.terrain.as_ref()
    }

    /// The wheel drive model in use (derived J_eq, friction, limits).
    pub fn wheel_drive(&self) -> &WheelDrive {
        &self.wheel
    }
}

impl RobotSimulator for KinematicSim {
    /// A non-positive or non-finite `dt` leaves the state unchanged.
    fn step(&mut self, command: &ActuatorCommand, dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let s = &mut self.state;
        let cmd = command;

        let steering_before = s.steering_angle;
        let speed_before = s.wheel_speed;
        for i in 0..N_WHEELS {
            let (angle, rate) = self.steering.step(s.steering_angle[i], cmd.steering[i], dt);
            s.steering_angle[i] = angle;
            s.steering_rate[i] = rate;
            let wheel = match cmd.wheel_mode {
                WheelMode::Velocity => {
                    self.wheel
                        .step_velocity(s.wheel_speed[i], cmd.wheel_speed[i], dt)
                }
                WheelMode::Torque => {
                    self.wheel
                        .step_torque(s.wheel_speed[i], cmd.wheel_torque[i], dt)
                }
            };
            s.wheel_speed[i] = wheel.speed;
            s.wheel_angle[i] += wheel.angle_increment;
            s.wheel_torque[i] = wheel.torque;
            s.wheel_current[i] = wheel.torque / self.motor_torque_constant;
        }

        // Mean contact velocity over the step (trapezoid of start and end),
        // held constant so that the SE(2) integration is exact for it.
        let r = self.wheel_radius;
        let v_before = speed_before.map(|w| w * r);
        let v_after = s.wheel_speed.map(|w| w * r);
        let start = ContactVelocityFit::contact_velocities(&steering_before, &v_before);
        let end = ContactVelocityFit::contact_velocities(&s.steering_angle, &v_after);
        let mut mean = start;
        for (m, e) in mean.iter_mut().zip(end.iter()) {
            *m = 0.5 * (*m + e);
        }
        let fit = self.fit.fit(&mean);
        self.contact_residual = fit.residual_norm;
        self.wheel_odometry_velocity = fit.velocity;
        let velocity = match &self.body_slip {
            Some(p) => {
                let [roll, pitch, _] = s.orientation_rpy;
                let rho_bar = 0.5 * (s.bogie_angle[0] + s.bogie_angle[1]);
                slip_aware_velocity(&fit.velocity, &Attitude::new(roll, pitch), rho_bar, p)
            }
            None => fit.velocity,
        };

        // IMU quantities: for a body twist held over the step the origin
        // accelerates centripetally, ω × v; the change of twist between steps
        // adds the tangential part.
        let [vx, vy, omega] = velocity;
        let previous = s.body_velocity;
        s.body_linear_acceleration = [
            (vx - previous[0]) / dt - omega * vy,
            (vy - previous[1]) / dt + omega * vx,
            0.0,
        ];
        s.body_angular_velocity = [0.0, 0.0, omega];
        s.body_velocity = velocity;

        let pose = [s.position[0], s.position[1], s.orientation_rpy[2]];
        let [x, y, theta] = integrate_se2(&pose, &velocity, dt);
        let at = self
            .terrain
            .as_ref()
            .map_or(TerrainPose::FLAT, |t| t.pose_at([x, y, theta]));
        s.position = [x, y, at.height];
        s.orientation_rpy = [at.roll, at.pitch, theta];
        s.bogie_angle = [0.0; 2];

        // Arm: held in place either way (the kinematic core has no arm
        // dynamics); with the brakes engaged the motors apply nothing,
        // otherwise the commanded torques are recorded.
        let n = s.arm_joints;
        s.arm_qd[..n].fill(0.0);
        if cmd.arm_hold {
            s.arm_tau[..n].fill(0.0);
        } else {
            s.arm_tau[..n].copy_from_slice(&cmd.arm_torque[..n]);
        }

        s.time += dt;
    }

    fn state(&self) -> &RobotState {
        &self.state
    }
}
