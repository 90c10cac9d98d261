//! The HAL node: maps the `etna/hal/*` contract onto a [`RobotSimulator`]
//! and the simulated sensors. It enforces the HAL-boundary rules of the
//! architecture brief: commands are validated on receipt (by the shell),
//! clipped to Table 2.2 (by the simulator's command limits), and a command
//! stream that goes silent puts the actuators into their safe state
//! (wheels stopped, steering held, arm brakes engaged).

use crate::config::SimConfig;
use crate::sensors::SensorSuite;
use crate::simulator::{ActuatorCommand, RobotSimulator, WheelMode};
use etna_contracts::{
    arm_mode, drive_mode, flags, ArmState, GroundTruth, Imu, PlatformState, Sample, SourceId,
    VisualOdometry, MAX_ARM_JOINTS, N_WHEELS,
};
use etna_runtime::{Bus, Node, Outbox, Side, StepContext, Topic, TopicSet};

/// Commands older than this many ticks (50 ms) count as lost.
pub const COMMAND_TIMEOUT_TICKS: u64 = 50;

/// Counters published in the HAL's diagnostics (`Diag::counters`).
pub mod counter {
    /// Ticks at which the steering command was missing or stale.
    pub const STALE_STEERING: usize = 0;
    /// Ticks at which the wheel command was missing or stale.
    pub const STALE_WHEEL: usize = 1;
    /// Ticks at which the arm command was missing or stale.
    pub const STALE_ARM: usize = 2;
    /// Cumulative commands clipped to the Table 2.2 limits.
    pub const LIMIT_VIOLATIONS: usize = 3;
}

/// The HAL process core.
pub struct HalNode {
    sim: Box<dyn RobotSimulator>,
    sensors: SensorSuite,
    dt: f64,
    tick_ns: u64,
    ticks: u64,
    finished: bool,
    counters: [u64; 8],
    command: ActuatorCommand,
}

impl HalNode {
    /// A HAL over `sim` that runs for `ticks` ticks.
    pub fn new(sim: Box<dyn RobotSimulator>, config: &SimConfig, ticks: u64) -> Self {
        let state = *sim.state();
        let command = ActuatorCommand {
            steering: state.steering_angle,
            ..ActuatorCommand::default()
        };
        Self {
            sim,
            sensors: SensorSuite::new(config),
            dt: 1.0 / f64::from(config.tick_rate_hz),
            tick_ns: 1_000_000_000 / u64::from(config.tick_rate_hz),
            ticks,
            finished: false,
            counters: [0; 8],
            command,
        }
    }

    /// The simulator (for in-process inspection).
    pub fn simulator(&self) -> &dyn RobotSimulator {
        self.sim.as_ref()
    }

    fn fresh(tick: u64, header: &etna_contracts::Header) -> bool {
        header.is_valid() && tick.saturating_sub(header.tick) <= COMMAND_TIMEOUT_TICKS
    }

    /// Builds the actuator command of this tick from the newest commands on the bus.
    fn command_from(&mut self, tick: u64, bus: &Bus) {
        let measured_steering = self.sim.state().steering_angle;
        match bus.steering_cmd.filter(|c| Self::fresh(tick, &c.header)) {
            Some(c) => self.command.steering = c.angle,
            None => {
                // Hold where the steering is; don't chase an old setpoint.
                self.command.steering = measured_steering;
                self.counters[counter::STALE_STEERING] += 1;
            }
        }
        match bus.wheel_cmd.filter(|c| Self::fresh(tick, &c.header)) {
            Some(c) if c.mode == drive_mode::TORQUE => {
                self.command.wheel_mode = WheelMode::Torque;
                self.command.wheel_torque = c.torque;
                self.command.wheel_speed = [0.0; N_WHEELS];
            }
            Some(c) => {
                self.command.wheel_mode = WheelMode::Velocity;
                self.command.wheel_speed = c.speed;
                self.command.wheel_torque = [0.0; N_WHEELS];
            }
            None => {
                self.command.wheel_mode = WheelMode::Velocity;
                self.command.wheel_speed = [0.0; N_WHEELS];
                self.command.wheel_torque = [0.0; N_WHEELS];
                self.counters[counter::STALE_WHEEL] += 1;
            }
        }
        match bus.arm_cmd.filter(|c| Self::fresh(tick, &c.header)) {
            Some(c) if c.mode == arm_mode::TORQUE => {
                self.command.arm_hold = false;
                let n = (c.n_joints as usize).min(MAX_ARM_JOINTS);
                self.command.arm_torque = [0.0; MAX_ARM_JOINTS];
                self.command.arm_torque[..n].copy_from_slice(&c.tau[..n]);
            }
            Some(_) => self.command.arm_hold = true,
            None => {
                self.command.arm_hold = true;
                self.counters[counter::STALE_ARM] += 1;
            }
        }
    }
}

impl Node for HalNode {
    fn name(&self) -> &'static str {
        "hal_sim"
    }
    fn source(&self) -> SourceId {
        SourceId::Hal
    }
    fn side(&self) -> Side {
        Side::Hal
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::steering_cmd, Topic::wheel_cmd, Topic::arm_cmd])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[
            Topic::platform_state,
            Topic::arm_state,
            Topic::imu,
            Topic::vo,
            Topic::ground_truth,
        ])
    }
    fn period_ticks(&self) -> u64 {
        1
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        if ctx.tick > 0 {
            // Commands of tick k−1 act over (k−1, k]: the one-cycle delay of an EtherCAT bus.
            self.command_from(ctx.tick, bus);
            self.sim.step(&self.command, self.dt);
        }
        let state = *self.sim.state();
        let sensed = self.sensors.sample(ctx.tick, &state);
        self.counters[counter::LIMIT_VIOLATIONS] = state.limit_violations;
        let base_flags = flags::VALID | flags::SIMULATED;

        let mut ps = PlatformState::zeroed();
        ps.header.flags = base_flags;
        ps.steering_angle = sensed.encoders.steering_angle;
        ps.steering_rate = state.steering_rate;
        ps.wheel_angle = sensed.encoders.wheel_angle;
        ps.wheel_speed = state.wheel_speed;
        ps.wheel_current = state.wheel_current;
        ps.wheel_torque = state.wheel_torque;
        ps.bogie_angle = state.bogie_angle;
        ps.drive_mode = match self.command.wheel_mode {
            WheelMode::Velocity => drive_mode::VELOCITY,
            WheelMode::Torque => drive_mode::TORQUE,
        };
        ps.limit_violations = state.limit_violations.min(u64::from(u32::MAX)) as u32;
        out.platform_state = Some(ps);

        let mut arm = ArmState::zeroed();
        arm.header.flags = base_flags;
        arm.n_joints = state.arm_joints as u32;
        arm.q = state.arm_q;
        arm.qd = state.arm_qd;
        arm.tau = state.arm_tau;
        arm.limit_violations = ps.limit_violations;
        out.arm_state = Some(arm);

        if let Some(r) = sensed.imu {
            let mut imu = Imu::zeroed();
            imu.header.flags = base_flags;
            imu.angular_velocity = r.angular_velocity;
            imu.linear_acceleration = r.linear_acceleration;
            imu.orientation_rpy = r.orientation_rpy;
            out.imu = Some(imu);
        }
        if let Some(g) = sensed.ground_truth {
            let mut gt = GroundTruth::zeroed();
            gt.header.flags = base_flags;
            gt.position = g.position;
            gt.orientation_rpy = g.orientation_rpy;
            gt.orientation_xyzw = g.orientation_xyzw;
            gt.body_velocity = g.body_velocity;
            out.ground_truth = Some(gt);
        }
        if let Some(r) = sensed.vo {
            let mut vo = VisualOdometry::zeroed();
            vo.header.flags = base_flags;
            vo.interval_ns = r.interval_ticks * self.tick_ns;
            vo.delta_position = r.delta_position;
            vo.delta_rpy = r.delta_rpy;
            vo.variance = r.variance;
            vo.valid = u32::from(r.valid);
            out.vo = Some(vo);
        }
        if ctx.tick >= self.ticks {
            self.finished = true;
        }
    }

    fn counters(&self) -> etna_runtime::NamedCounters {
        etna_runtime::NamedCounters::EMPTY
            .with("stale_steering", self.counters[counter::STALE_STEERING])
            .with("stale_wheel", self.counters[counter::STALE_WHEEL])
            .with("stale_arm", self.counters[counter::STALE_ARM])
            .with("limit_violations", self.counters[counter::LIMIT_VIOLATIONS])
    }

    fn finished(&self) -> bool {
        self.finished
    }
}
