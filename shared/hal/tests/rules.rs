//! The HAL-boundary rules, tested once against a mock [`Hardware`]: every
//! hardware adapter (hal_sim, the EtherCAT adapter) inherits them.

use etna_contracts::{arm_mode, drive_mode, flags, ArmCmd, Sample, SteeringCmd, WheelCmd, TICK_NS};
use etna_hal::CommandLimits;
use etna_hal::{
    ActuatorCommand, Cycle, GroundTruthMeasurement, HalNode, Hardware, HardwareError, HardwareInfo,
    HardwareStage, HardwareState, ImuMeasurement, Lifecycle, VoMeasurement, WheelMode,
    COMMAND_TIMEOUT_TICKS,
};
use etna_model::PlatformModel;
use etna_runtime::{Bus, ClockMode, Node, Outbox, StepContext};

/// Where the mock's steering encoders say the steering is.
const MEASURED_STEERING: [f64; 4] = [0.1, 0.2, -0.1, 0.0];
/// Arm torque limits of the mock's two-joint arm, N m.
const ARM_LIMITS: [f64; 2] = [29.0, 55.0];

/// Hardware that records every call and fails where it is told to.
#[derive(Default)]
struct MockHardware {
    calls: Vec<String>,
    written: Vec<(u64, ActuatorCommand)>,
    errors_seen: Vec<HardwareStage>,
    fail_write_at: Option<u64>,
    fail_read_at: Option<u64>,
    simulated: bool,
    /// `Some`: the mock has a fault reset that succeeds (true) or fails.
    reset_succeeds: Option<bool>,
}

impl Hardware for MockHardware {
    fn configure(&mut self) -> Result<HardwareInfo, HardwareError> {
        self.calls.push("configure".into());
        Ok(HardwareInfo {
            name: "mock",
            simulated: self.simulated,
            arm_joints: ARM_LIMITS.len(),
        })
    }
    fn activate(&mut self) -> Result<(), HardwareError> {
        self.calls.push("activate".into());
        Ok(())
    }
    fn read(&mut self, cycle: &Cycle, state: &mut HardwareState) -> Result<(), HardwareError> {
        self.calls.push(format!("read {}", cycle.tick));
        if self.fail_read_at == Some(cycle.tick) {
            return Err(HardwareError::new(HardwareStage::Read, "bus timeout"));
        }
        state.platform.steering_angle = MEASURED_STEERING;
        state.platform.wheel_speed = [1.0, 2.0, 3.0, 4.0];
        state.platform.bogie_angle = [0.01, -0.02];
        state.arm.joints = 2;
        state.arm.q[..2].copy_from_slice(&[0.5, -0.5]);
        if cycle.tick == 2 {
            state.imu = Some(ImuMeasurement {
                angular_velocity: [0.0, 0.0, 0.3],
                linear_acceleration: [0.0, 0.0, 9.81],
                orientation_rpy: [0.0, 0.0, 1.0],
            });
            state.vo = Some(VoMeasurement {
                interval_ticks: 71,
                delta_position: [0.02, 0.0, 0.0],
                valid: true,
                ..VoMeasurement::default()
            });
            state.ground_truth = Some(GroundTruthMeasurement {
                position: [1.0, 2.0, 0.0],
                orientation_xyzw: [0.0, 0.0, 0.0, 1.0],
                ..GroundTruthMeasurement::default()
            });
        }
        Ok(())
    }
    fn write(&mut self, cycle: &Cycle, command: &ActuatorCommand) -> Result<(), HardwareError> {
        assert_eq!(cycle.period_s, 1e-3);
        self.calls.push(format!("write {}", cycle.tick));
        if self.fail_write_at == Some(cycle.tick) {
            return Err(HardwareError::new(HardwareStage::Write, "drive 3 lost"));
        }
        self.written.push((cycle.tick, *command));
        Ok(())
    }
    fn deactivate(&mut self) -> Result<(), HardwareError> {
        self.calls.push("deactivate".into());
        Ok(())
    }
    fn on_error(&mut self, error: &HardwareError) -> Result<(), HardwareError> {
        self.calls.push("on_error".into());
        self.errors_seen.push(error.stage);
        Ok(())
    }
    fn reset(&mut self) -> Result<(), HardwareError> {
        self.calls.push("reset".into());
        match self.reset_succeeds {
            Some(true) => Ok(()),
            Some(false) => Err(HardwareError::new(
                HardwareStage::Reset,
                "drive 3 still in fault",
            )),
            None => Err(HardwareError::new(HardwareStage::Reset, "no reset")),
        }
    }
}

fn hal(hardware: MockHardware, ticks: u64) -> HalNode<MockHardware> {
    let limits = CommandLimits::new(&PlatformModel::lru(), &ARM_LIMITS);
    HalNode::new(hardware, limits, ticks).expect("mock configures")
}

fn ctx(tick: u64) -> StepContext {
    StepContext {
        tick,
        now_ns: tick * TICK_NS,
        clock: ClockMode::Lockstep,
    }
}

/// Valid commands of every actuator stamped at `tick`.
fn commands(tick: u64) -> Bus {
    let mut s = SteeringCmd::zeroed();
    s.header.flags = flags::VALID;
    s.header.tick = tick;
    s.angle = [0.3, 0.3, -0.3, -0.3];
    let mut w = WheelCmd::zeroed();
    w.header = s.header;
    w.mode = drive_mode::VELOCITY;
    w.speed = [1.0; 4];
    let mut a = ArmCmd::zeroed();
    a.header = s.header;
    a.mode = arm_mode::TORQUE;
    a.n_joints = 2;
    a.tau[..2].copy_from_slice(&[5.0, -5.0]);
    Bus {
        steering_cmd: Some(s),
        wheel_cmd: Some(w),
        arm_cmd: Some(a),
        ..Bus::default()
    }
}

/// Steps `hal` at `tick` and returns what it published.
fn step(hal: &mut HalNode<MockHardware>, tick: u64, bus: &Bus) -> Outbox {
    let mut out = Outbox::default();
    hal.step(&ctx(tick), bus, &mut out);
    out
}

fn last_written(hal: &HalNode<MockHardware>) -> ActuatorCommand {
    hal.hardware().written.last().expect("a write").1
}

fn assert_steering_held(cmd: &ActuatorCommand) {
    assert_eq!(cmd.steering, MEASURED_STEERING);
}

fn assert_wheels_stopped(cmd: &ActuatorCommand) {
    assert_eq!(cmd.wheel_mode, WheelMode::Velocity);
    assert_eq!(cmd.wheel_speed, [0.0; 4]);
    assert_eq!(cmd.wheel_torque, [0.0; 4]);
}

fn assert_arm_held(cmd: &ActuatorCommand) {
    assert!(cmd.arm_hold);
    assert_eq!(cmd.arm_torque, [0.0; 8]);
}

#[test]
fn lifecycle_runs_configure_activate_read_write_deactivate_in_order() {
    let mut hal = hal(MockHardware::default(), 2);
    assert_eq!(hal.hardware().calls, ["configure", "activate"]);
    assert_eq!(hal.lifecycle(), Lifecycle::Active);
    for tick in 0..=2 {
        step(&mut hal, tick, &commands(tick.saturating_sub(1)));
    }
    assert!(hal.finished());
    assert_eq!(hal.lifecycle(), Lifecycle::Inactive);
    // safe_outputs after the end does not deactivate twice.
    hal.safe_outputs(&ctx(3), &Bus::default(), &mut Outbox::default());
    assert_eq!(
        hal.hardware().calls,
        [
            "configure",
            "activate",
            "read 0",
            "write 1",
            "read 1",
            "write 2",
            "read 2",
            "deactivate"
        ]
    );
}

#[test]
fn safe_outputs_deactivates_a_hal_stopped_early() {
    let mut hal = hal(MockHardware::default(), 100);
    step(&mut hal, 0, &Bus::default());
    hal.safe_outputs(&ctx(1), &Bus::default(), &mut Outbox::default());
    assert_eq!(hal.lifecycle(), Lifecycle::Inactive);
    assert_eq!(hal.hardware().calls.last().unwrap(), "deactivate");
}

#[test]
fn arm_joints_other_than_the_limits_are_refused_at_configuration() {
    let limits = CommandLimits::new(&PlatformModel::lru(), &[29.0, 55.0, 29.0]);
    let err = HalNode::new(MockHardware::default(), limits, 10)
        .err()
        .expect("mismatch refused");
    assert_eq!(err.stage, HardwareStage::Configure);
    assert!(
        err.reason.contains("2 arm joints") && err.reason.contains('3'),
        "{err}"
    );
}

#[test]
fn fresh_commands_pass_unchanged() {
    let mut hal = hal(MockHardware::default(), 10);
    step(&mut hal, 0, &Bus::default());
    step(&mut hal, 1, &commands(0));
    let cmd = last_written(&hal);
    assert_eq!(cmd.steering, [0.3, 0.3, -0.3, -0.3]);
    assert_eq!(cmd.wheel_mode, WheelMode::Velocity);
    assert_eq!(cmd.wheel_speed, [1.0; 4]);
    assert!(!cmd.arm_hold);
    assert_eq!(cmd.arm_torque[..3], [5.0, -5.0, 0.0]);
    assert_eq!(*hal.hal_counters(), Default::default());
}

#[test]
fn missing_commands_put_every_actuator_in_its_safe_state() {
    let mut hal = hal(MockHardware::default(), 10);
    step(&mut hal, 0, &Bus::default());
    step(&mut hal, 1, &Bus::default());
    let cmd = last_written(&hal);
    assert_steering_held(&cmd);
    assert_wheels_stopped(&cmd);
    assert_arm_held(&cmd);
    let c = hal.hal_counters();
    assert_eq!((c.stale_steering, c.stale_wheel, c.stale_arm), (1, 1, 1));
    // Stale commands are counted, not faults.
    assert_eq!(hal.faults(), 0);
    assert_eq!(hal.counters().get("stale_wheel"), Some(1));
}

#[test]
fn each_actuator_goes_safe_alone_when_only_its_command_is_stale() {
    // Commands stamped at tick 0 are fresh until tick COMMAND_TIMEOUT_TICKS.
    let last_fresh = COMMAND_TIMEOUT_TICKS;
    for which in 0..3 {
        let mut hal = hal(MockHardware::default(), 1000);
        step(&mut hal, 0, &Bus::default());
        // Fresh up to COMMAND_TIMEOUT_TICKS old, stale one tick later.
        for tick in [last_fresh, last_fresh + 1] {
            let mut bus = commands(tick - 1);
            let old = commands(0);
            match which {
                0 => bus.steering_cmd = old.steering_cmd,
                1 => bus.wheel_cmd = old.wheel_cmd,
                _ => bus.arm_cmd = old.arm_cmd,
            }
            step(&mut hal, tick, &bus);
        }
        let c = *hal.hal_counters();
        let stale = [c.stale_steering, c.stale_wheel, c.stale_arm];
        let mut expected = [0; 3];
        expected[which] = 1;
        assert_eq!(stale, expected, "actuator {which}");
        let cmd = last_written(&hal);
        match which {
            0 => {
                assert_steering_held(&cmd);
                assert_eq!(cmd.wheel_speed, [1.0; 4]);
                assert!(!cmd.arm_hold);
            }
            1 => {
                assert_wheels_stopped(&cmd);
                assert_eq!(cmd.steering, [0.3, 0.3, -0.3, -0.3]);
                assert!(!cmd.arm_hold);
            }
            _ => {
                assert_arm_held(&cmd);
                assert_eq!(cmd.wheel_speed, [1.0; 4]);
            }
        }
    }
}

#[test]
fn a_command_without_the_valid_flag_counts_as_missing() {
    let mut hal = hal(MockHardware::default(), 10);
    step(&mut hal, 0, &Bus::default());
    let mut bus = commands(0);
    bus.wheel_cmd.as_mut().unwrap().header.flags = 0;
    step(&mut hal, 1, &bus);
    assert_wheels_stopped(&last_written(&hal));
    assert_eq!(hal.hal_counters().stale_wheel, 1);
}

#[test]
fn commands_are_clipped_to_table_2_2_and_counted() {
    let model = PlatformModel::lru();
    let mut hal = hal(MockHardware::default(), 10);
    step(&mut hal, 0, &Bus::default());
    let mut bus = commands(0);
    bus.steering_cmd.as_mut().unwrap().angle = [3.0, 0.2, -3.0, 0.0];
    {
        let w = bus.wheel_cmd.as_mut().unwrap();
        w.mode = drive_mode::TORQUE;
        w.torque = [40.0, -2.0, 2.0, -30.0];
        w.speed = [100.0; 4]; // inactive in torque mode
    }
    bus.arm_cmd.as_mut().unwrap().tau[..2].copy_from_slice(&[10.0, 60.0]);
    let out = step(&mut hal, 1, &bus);
    let cmd = last_written(&hal);
    let phi = 150f64.to_radians();
    assert_eq!(model.limits.steering_angle, phi);
    assert_eq!(cmd.steering, [phi, 0.2, -phi, 0.0]);
    assert_eq!(cmd.wheel_mode, WheelMode::Torque);
    assert_eq!(cmd.wheel_torque, [25.0, -2.0, 2.0, -25.0]);
    assert_eq!(cmd.arm_torque[..2], [10.0, 55.0]);
    // 2 steering + 2 wheel + 1 arm.
    assert_eq!(hal.hal_counters().clipped, 5);
    assert_eq!(hal.counters().get("clipped"), Some(5));
    let ps = out.platform_state.expect("state published");
    assert_eq!(ps.limit_violations, 5);
    assert_eq!(ps.drive_mode, drive_mode::TORQUE);
    assert_eq!(out.arm_state.unwrap().limit_violations, 5);
    // Clipping is a limit, not a fault.
    assert_eq!(ps.header.flags & flags::FAULT, 0);
    // The count is cumulative (the commands of tick 0 are still fresh).
    step(&mut hal, 2, &bus);
    assert_eq!(hal.hal_counters().clipped, 10);
}

#[test]
fn non_finite_commands_are_refused_into_the_safe_state_and_counted() {
    let mut hal = hal(MockHardware::default(), 10);
    step(&mut hal, 0, &Bus::default());
    let mut bus = commands(0);
    bus.steering_cmd.as_mut().unwrap().angle[2] = f64::NAN;
    let out = step(&mut hal, 1, &bus);
    let cmd = last_written(&hal);
    assert_steering_held(&cmd);
    assert_eq!(cmd.wheel_speed, [1.0; 4]);
    assert!(!cmd.arm_hold);
    assert_eq!(hal.hal_counters().refused_non_finite, 1);
    let ps = out.platform_state.unwrap();
    assert_ne!(ps.header.flags & flags::FAULT, 0, "refusal flagged");

    let mut bus = commands(1);
    {
        let w = bus.wheel_cmd.as_mut().unwrap();
        w.mode = drive_mode::TORQUE;
        w.torque[0] = f64::INFINITY;
    }
    bus.arm_cmd.as_mut().unwrap().tau[1] = f64::NAN;
    step(&mut hal, 2, &bus);
    let cmd = last_written(&hal);
    assert_eq!(cmd.steering, [0.3, 0.3, -0.3, -0.3]);
    assert_wheels_stopped(&cmd);
    assert_arm_held(&cmd);
    let c = hal.hal_counters();
    assert_eq!(c.refused_non_finite, 3);
    assert_eq!(c.clipped, 0, "refused values are not clipped");
    assert_eq!(hal.faults(), 3);
    assert_eq!(hal.counters().get("refused_non_finite"), Some(3));

    // A NaN beyond the hardware's joints or in the inactive wheel array is ignored.
    let mut bus = commands(2);
    bus.arm_cmd.as_mut().unwrap().tau[5] = f64::NAN;
    bus.wheel_cmd.as_mut().unwrap().torque[0] = f64::NAN;
    let out = step(&mut hal, 3, &bus);
    assert_eq!(hal.hal_counters().refused_non_finite, 3);
    assert!(!last_written(&hal).arm_hold);
    assert_eq!(out.platform_state.unwrap().header.flags & flags::FAULT, 0);
}

#[test]
fn a_write_error_calls_on_error_and_latches_the_safe_state() {
    let mut hal = hal(
        MockHardware {
            fail_write_at: Some(2),
            ..MockHardware::default()
        },
        5,
    );
    for tick in 0..=5 {
        let out = step(&mut hal, tick, &commands(tick.saturating_sub(1)));
        let ps = out.platform_state.expect("the state keeps being published");
        let faulted = flags::FAULT | flags::SAFE_STATE;
        if tick < 2 {
            assert_eq!(ps.header.flags & faulted, 0, "tick {tick}");
        } else {
            assert_eq!(ps.header.flags & faulted, faulted, "tick {tick}");
            assert_eq!(out.arm_state.unwrap().header.flags & faulted, faulted);
        }
    }
    assert_eq!(hal.lifecycle(), Lifecycle::Fault);
    assert_eq!(hal.hardware().errors_seen, [HardwareStage::Write]);
    assert_eq!(hal.last_error().unwrap().reason, "drive 3 lost");
    // After the fault only safe commands reach the hardware, despite fresh commands.
    let after: Vec<_> = hal
        .hardware()
        .written
        .iter()
        .filter(|(t, _)| *t > 2)
        .collect();
    assert_eq!(after.len(), 3);
    for (_, cmd) in after {
        assert_steering_held(cmd);
        assert_wheels_stopped(cmd);
        assert_arm_held(cmd);
    }
    let c = hal.hal_counters();
    assert_eq!((c.write_errors, c.hardware_faults), (1, 1));
    assert_eq!(hal.faults(), 1);
    assert_eq!(
        (
            hal.counters().get("write_errors"),
            hal.counters().get("hardware_faults")
        ),
        (Some(1), Some(1))
    );
    // A faulted hardware is not deactivated: on_error brought it to its safe state.
    let calls = &hal.hardware().calls;
    assert!(!calls.iter().any(|c| c == "deactivate"), "{calls:?}");
    let i = calls.iter().position(|c| c == "write 2").unwrap();
    assert_eq!(calls[i + 1], "on_error");
}

#[test]
fn a_read_error_publishes_no_state_that_tick_and_faults() {
    let mut hal = hal(
        MockHardware {
            fail_read_at: Some(1),
            ..MockHardware::default()
        },
        5,
    );
    step(&mut hal, 0, &Bus::default());
    let out = step(&mut hal, 1, &commands(0));
    assert!(out.platform_state.is_none() && out.arm_state.is_none());
    assert_eq!(hal.lifecycle(), Lifecycle::Fault);
    assert_eq!(hal.hardware().errors_seen, [HardwareStage::Read]);
    let out = step(&mut hal, 2, &commands(1));
    let ps = out.platform_state.expect("later reads publish again");
    assert_ne!(ps.header.flags & flags::SAFE_STATE, 0);
    assert_arm_held(&last_written(&hal));
    let c = hal.hal_counters();
    assert_eq!((c.read_errors, c.hardware_faults), (1, 1));
}

#[test]
fn measurements_map_onto_the_hal_contract() {
    let mut hal = hal(
        MockHardware {
            simulated: true,
            ..MockHardware::default()
        },
        5,
    );
    let out = step(&mut hal, 0, &Bus::default());
    assert!(out.imu.is_none() && out.vo.is_none() && out.ground_truth.is_none());
    let ps = out.platform_state.unwrap();
    assert_eq!(ps.header.flags, flags::VALID | flags::SIMULATED);
    assert_eq!(ps.steering_angle, MEASURED_STEERING);
    assert_eq!(ps.wheel_speed, [1.0, 2.0, 3.0, 4.0]);
    assert_eq!(ps.bogie_angle, [0.01, -0.02]);
    assert_eq!(ps.drive_mode, drive_mode::VELOCITY);
    let arm = out.arm_state.unwrap();
    assert_eq!(arm.n_joints, 2);
    assert_eq!(arm.q[..2], [0.5, -0.5]);
    step(&mut hal, 1, &commands(0));
    let out = step(&mut hal, 2, &commands(1));
    let imu = out.imu.expect("IMU of tick 2");
    assert_eq!(imu.angular_velocity, [0.0, 0.0, 0.3]);
    assert_eq!(imu.linear_acceleration, [0.0, 0.0, 9.81]);
    let vo = out.vo.expect("VO of tick 2");
    assert_eq!(vo.interval_ns, 71 * TICK_NS);
    assert_eq!(vo.delta_position, [0.02, 0.0, 0.0]);
    assert_eq!(vo.valid, 1);
    let gt = out.ground_truth.expect("ground truth of tick 2");
    assert_eq!(gt.position, [1.0, 2.0, 0.0]);
    assert_eq!(gt.header.flags, flags::VALID | flags::SIMULATED);
    // Optional samples are cleared between reads.
    let out = step(&mut hal, 3, &commands(2));
    assert!(out.imu.is_none() && out.vo.is_none() && out.ground_truth.is_none());
    // Real hardware is not flagged simulated.
    let mut real = self::hal(MockHardware::default(), 5);
    let out = step(&mut real, 0, &Bus::default());
    assert_eq!(out.platform_state.unwrap().header.flags, flags::VALID);
    assert_eq!(real.name(), "mock");
}

#[test]
fn the_operators_reset_brings_a_latched_fault_back_to_the_commands_only_where_the_hardware_resets()
{
    // Without a fault reset (the trait's default answer), and with one that fails: safe state kept.
    for reset_succeeds in [None, Some(false)] {
        let mut hal = hal(
            MockHardware {
                fail_write_at: Some(2),
                reset_succeeds,
                ..MockHardware::default()
            },
            10,
        );
        for tick in 0..=3 {
            step(&mut hal, tick, &commands(tick.saturating_sub(1)));
        }
        assert_eq!(hal.lifecycle(), Lifecycle::Fault);
        assert!(hal.reset_faults().is_err(), "{reset_succeeds:?}");
        assert_eq!((hal.lifecycle(), hal.resets()), (Lifecycle::Fault, 0));
        let out = step(&mut hal, 4, &commands(3));
        let faulted = flags::FAULT | flags::SAFE_STATE;
        assert_eq!(out.platform_state.unwrap().header.flags & faulted, faulted);
        assert_wheels_stopped(&last_written(&hal));
    }
    // A reset that succeeds: active again, the bus's commands written from the next tick.
    let mut hal = hal(
        MockHardware {
            fail_write_at: Some(2),
            reset_succeeds: Some(true),
            ..MockHardware::default()
        },
        10,
    );
    // Not in fault: nothing to reset, the hardware is not asked.
    assert!(hal.reset_faults().is_ok());
    assert!(!hal.hardware().calls.iter().any(|c| c == "reset"));
    for tick in 0..=3 {
        step(&mut hal, tick, &commands(tick.saturating_sub(1)));
    }
    assert_eq!(hal.lifecycle(), Lifecycle::Fault);
    assert!(hal.reset_faults().is_ok());
    assert_eq!((hal.lifecycle(), hal.resets()), (Lifecycle::Active, 1));
    let out = step(&mut hal, 4, &commands(3));
    assert_eq!(
        out.platform_state.unwrap().header.flags & (flags::FAULT | flags::SAFE_STATE),
        0
    );
    assert_eq!(
        last_written(&hal).wheel_speed,
        commands(3).wheel_cmd.unwrap().speed
    );
    // The latched fault is still the last error the HAL reports.
    assert_eq!(hal.last_error().unwrap().reason, "drive 3 lost");
}

#[test]
fn an_arm_torque_command_for_other_than_every_joint_keeps_the_brakes_and_is_counted() {
    let mut hal = hal(MockHardware::default(), 10);
    step(&mut hal, 0, &Bus::default());
    // 0 and 1 joints leave the mock's second joint unbraked at zero torque;
    // 3 joints is a command for another arm.
    for (tick, n_joints) in [(1, 0), (2, 1), (3, 3)] {
        let mut bus = commands(tick - 1);
        bus.arm_cmd.as_mut().unwrap().n_joints = n_joints;
        let out = step(&mut hal, tick, &bus);
        let cmd = last_written(&hal);
        assert_arm_held(&cmd);
        // The other actuators' commands still pass.
        assert_eq!(cmd.steering, [0.3, 0.3, -0.3, -0.3]);
        assert_eq!(cmd.wheel_speed, [1.0; 4]);
        let c = hal.hal_counters();
        assert_eq!(c.refused_non_finite, tick, "n_joints {n_joints} counted");
        assert_eq!(c.stale_arm, 0, "a refused command is not a missing one");
        assert_ne!(out.platform_state.unwrap().header.flags & flags::FAULT, 0);
        assert_ne!(out.arm_state.unwrap().header.flags & flags::FAULT, 0);
    }
    assert_eq!(hal.faults(), 3);
    // The full command releases the brakes again.
    let out = step(&mut hal, 4, &commands(3));
    let cmd = last_written(&hal);
    assert!(!cmd.arm_hold);
    assert_eq!(cmd.arm_torque[..2], [5.0, -5.0]);
    assert_eq!(hal.hal_counters().refused_non_finite, 3);
    assert_eq!(out.platform_state.unwrap().header.flags & flags::FAULT, 0);
}
