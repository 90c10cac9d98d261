//! The wheel interface node in torque mode, fed a `Bus` directly: wrench
//! allocation to wheel torques, Remark 1 gating, bad and stale input, and
//! the bumpless transfer between velocity and torque mode.

use etna_contracts::{
    drive_mode, flags, wrench_kind, PlatformState, PlatformWrench, Sample, SteeringRef,
    SteeringStatus, VelocityCmd, WheelCmd,
};
use etna_control::allocation::{AllocationConfig, WheelForceAllocator, WrenchDemand};
use etna_model::platform::constraints::{steering_from_icr, velocity_basis};
use etna_model::platform::wrench::wheel_force_matrix;
use etna_model::PlatformModel;
use etna_runtime::{Bus, ClockMode, Node, Outbox, StepContext};
use etna_scenario::{Scenario, DEFAULT_SCENARIO};
use etna_wheel_torque_interface::WheelNode;
use nalgebra::Vector4;
use std::path::Path;

const R: f64 = 0.1;

fn scenario(wheels: &str) -> Scenario {
    let text = format!("{DEFAULT_SCENARIO}\n{wheels}\n");
    Scenario::parse(Path::new("torque_mode.toml"), &text).unwrap()
}

fn node(wheels: &str) -> WheelNode {
    WheelNode::from_scenario(&scenario(wheels)).unwrap()
}

fn ctx(tick: u64) -> StepContext {
    StepContext {
        tick,
        now_ns: tick * 1_000_000,
        clock: ClockMode::Lockstep,
    }
}

fn valid<T: Sample>(mut s: T, tick: u64) -> T {
    s.header_mut().flags = flags::VALID;
    s.header_mut().tick = tick;
    s
}

/// Bus at `tick` with the HAL state (this tick) and the steering status (last tick).
fn bus(tick: u64, steering: [f64; 4], wheel_speed: [f64; 4], wheel_torque: [f64; 4]) -> Bus {
    let mut state = PlatformState::zeroed();
    state.steering_angle = steering;
    state.wheel_speed = wheel_speed;
    state.wheel_torque = wheel_torque;
    let mut status = SteeringStatus::zeroed();
    status.setpoint = steering;
    status.direction = [1.0; 4];
    status.consistent = 1;
    Bus {
        platform_state: Some(valid(state, tick)),
        steering_status: Some(valid(status, tick.saturating_sub(1))),
        ..Bus::default()
    }
}

fn wrench(tick: u64, kind: u32, w: [f64; 3]) -> Option<PlatformWrench> {
    let mut s = PlatformWrench::zeroed();
    s.kind = kind;
    s.wrench = w;
    Some(valid(s, tick.saturating_sub(1)))
}

fn velocity(tick: u64, v: [f64; 3]) -> Option<VelocityCmd> {
    let mut s = VelocityCmd::zeroed();
    s.velocity = v;
    Some(valid(s, tick.saturating_sub(1)))
}

fn step(n: &mut WheelNode, tick: u64, bus: &Bus) -> WheelCmd {
    let mut out = Outbox::default();
    n.step(&ctx(tick), bus, &mut out);
    let cmd = out.wheel_cmd.expect("a wheel command every tick");
    assert!(
        cmd.validate().is_ok(),
        "what reaches the HAL validates: {cmd:?}"
    );
    cmd
}

fn body_wrench(steering: &[f64; 4], torque: &[f64; 4]) -> [f64; 3] {
    let b = wheel_force_matrix(&PlatformModel::lru(), steering);
    (b * Vector4::from(*torque) / R).into()
}

#[test]
fn body_wrench_becomes_wheel_torques_that_realise_it() {
    let mut n = node("[wheels]\nmode = \"torque\"\nswitching = \"fixed\"");
    let phi = [0.2, 0.1, -0.1, 0.05];
    let mut b = bus(10, phi, [1.0; 4], [0.0; 4]);
    b.platform_wrench = wrench(10, wrench_kind::BODY, [120.0, 20.0, -5.0]);
    let cmd = step(&mut n, 10, &b);
    assert_eq!(cmd.mode, drive_mode::TORQUE);
    assert_eq!(cmd.speed, [0.0; 4]);
    // The same allocation as the core, sent as τ = r f.
    let mut core =
        WheelForceAllocator::new(&PlatformModel::lru(), &AllocationConfig::default()).unwrap();
    let expected = core.solve(&WrenchDemand::Body([120.0, 20.0, -5.0]), &phi, &[1.0; 4]);
    for i in 0..4 {
        assert!((cmd.torque[i] - expected.torque[i]).abs() < 1e-9);
    }
    // Positive torque drives forward: F_x > 0 needs forward torques here.
    let w = body_wrench(&phi, &cmd.torque);
    assert!(
        (w[0] - 120.0).abs() < 3.0 && (w[1] - 20.0).abs() < 3.0, // Q_e = 1 trades a little error for power
        "{w:?}"
    );
    assert!(cmd.torque.iter().all(|t| *t > 0.0));
    assert_eq!(n.faults(), 0);
}

#[test]
fn reduced_wrench_uses_the_steering_reference() {
    let mut n = node("[wheels]\nmode = \"torque\"\nswitching = \"fixed\"");
    let (beta, kappa) = (0.3, 0.5);
    let phi = steering_from_icr(&PlatformModel::lru(), beta, kappa);
    let mut b = bus(5, phi, [1.0; 4], [0.0; 4]);
    b.platform_wrench = wrench(5, wrench_kind::REDUCED, [40.0, 0.0, 0.0]);
    // Without a steering reference the reduced wrench has no meaning.
    let cmd = step(&mut n, 5, &b);
    assert_eq!(cmd.torque, [0.0; 4]);
    assert_eq!(n.counter_values().stale_command, 1);
    let mut r = SteeringRef::zeroed();
    r.beta = beta;
    r.kappa = kappa;
    r.nu = 0.1;
    b.steering_ref = Some(valid(r, 4));
    let cmd = step(&mut n, 5, &b);
    let w = nalgebra::Vector3::from(body_wrench(&phi, &cmd.torque));
    let tau_r = velocity_basis(beta, kappa).dot(&w);
    assert!((tau_r - 40.0).abs() < 1.0, "Σᵀ B f = {tau_r}");
}

#[test]
fn inconsistent_steering_gives_zero_torque() {
    let mut n = node("[wheels]\nmode = \"torque\"");
    let mut b = bus(3, [0.0; 4], [0.0; 4], [0.0; 4]);
    // Steering loop wants 90°, the wheels are still at 0° (Remark 1).
    b.steering_status.as_mut().unwrap().setpoint = [1.57; 4];
    b.platform_wrench = wrench(3, wrench_kind::BODY, [0.0, 100.0, 0.0]);
    let cmd = step(&mut n, 3, &b);
    assert_eq!((cmd.mode, cmd.torque), (drive_mode::TORQUE, [0.0; 4]));
    assert_eq!(n.counter_values().gated, 1);
}

#[test]
fn non_finite_or_unknown_wrench_gives_zero_torque_and_a_fault() {
    let mut n = node("[wheels]\nmode = \"torque\"");
    for (k, w) in [
        [f64::NAN, 0.0, 0.0],
        [10.0, f64::INFINITY, 0.0],
        [10.0, 0.0, f64::NEG_INFINITY],
    ]
    .into_iter()
    .enumerate()
    {
        let tick = 10 + k as u64;
        let mut b = bus(tick, [0.0; 4], [1.0; 4], [0.0; 4]);
        b.platform_wrench = wrench(tick, wrench_kind::BODY, w);
        let cmd = step(&mut n, tick, &b);
        assert_eq!(cmd.torque, [0.0; 4]);
        assert_eq!(n.counter_values().invalid_input, k as u64 + 1);
        assert_eq!(u64::from(cmd.faults), n.faults());
    }
    let mut b = bus(20, [0.0; 4], [1.0; 4], [0.0; 4]);
    b.platform_wrench = wrench(20, 7, [10.0, 0.0, 0.0]);
    assert_eq!(step(&mut n, 20, &b).torque, [0.0; 4]);
    assert_eq!(n.counter_values().invalid_input, 4);
    // NaN in the measured wheel speeds (power weighting reads them).
    let mut b = bus(21, [0.0; 4], [f64::NAN, 1.0, 1.0, 1.0], [0.0; 4]);
    b.platform_wrench = wrench(21, wrench_kind::BODY, [10.0, 0.0, 0.0]);
    assert_eq!(step(&mut n, 21, &b).torque, [0.0; 4]);
    assert_eq!(n.counter_values().invalid_input, 5);
    // And recovery with the next good sample.
    let mut b = bus(22, [0.0; 4], [1.0; 4], [0.0; 4]);
    b.platform_wrench = wrench(22, wrench_kind::BODY, [10.0, 0.0, 0.0]);
    assert!(step(&mut n, 22, &b).torque.iter().all(|t| *t > 0.0));
}

#[test]
fn stale_steering_state_gives_zero_torque_and_a_fault() {
    let mut n = node("[wheels]\nmode = \"torque\"\nstate_timeout_s = 0.02");
    // Platform state from 21 ticks ago.
    let mut b = bus(100, [0.0; 4], [1.0; 4], [0.0; 4]);
    b.platform_state.as_mut().unwrap().header.tick = 79;
    b.platform_wrench = wrench(100, wrench_kind::BODY, [50.0, 0.0, 0.0]);
    let cmd = step(&mut n, 100, &b);
    assert_eq!(cmd.torque, [0.0; 4]);
    assert!(cmd.header.flags & flags::FAULT != 0 && cmd.header.flags & flags::SAFE_STATE != 0);
    assert_eq!(n.counter_values().stale_state, 1);
    // Steering status stale (steering loop gone), state fresh.
    let mut b = bus(200, [0.0; 4], [1.0; 4], [0.0; 4]);
    b.steering_status.as_mut().unwrap().header.tick = 150;
    b.platform_wrench = wrench(200, wrench_kind::BODY, [50.0, 0.0, 0.0]);
    assert_eq!(step(&mut n, 200, &b).torque, [0.0; 4]);
    // No steering status at all.
    b.steering_status = None;
    assert_eq!(step(&mut n, 200, &b).torque, [0.0; 4]);
    assert_eq!(n.counter_values().stale_state, 3);
    assert_eq!(n.faults(), 3);
    // Within the timeout it drives.
    let mut b = bus(300, [0.0; 4], [1.0; 4], [0.0; 4]);
    b.platform_state.as_mut().unwrap().header.tick = 280;
    b.platform_wrench = wrench(300, wrench_kind::BODY, [50.0, 0.0, 0.0]);
    assert!(step(&mut n, 300, &b).torque.iter().all(|t| *t > 0.0));
}

#[test]
fn huge_wrench_saturates_at_the_peak_torque_and_solver_failures_are_counted() {
    let mut n = node("[wheels]\nmode = \"torque\"\n[wheels.allocation]\nsolver = { max_iter = 1 }");
    let mut b = bus(1, [0.3, -0.2, 0.1, 0.4], [1.0; 4], [0.0; 4]);
    b.platform_wrench = wrench(1, wrench_kind::BODY, [5000.0, -3000.0, 900.0]);
    let cmd = step(&mut n, 1, &b);
    assert!(cmd.torque.iter().all(|t| t.is_finite() && t.abs() <= 25.0));
    assert!(cmd.torque.iter().any(|t| (t.abs() - 25.0).abs() < 1e-9));
    assert_eq!(n.counter_values().solver_fallbacks, 1);
    assert_eq!(n.counter_values().force_limited, 1);
    assert_eq!(n.faults(), 1);
}

#[test]
fn switching_velocity_to_torque_starts_at_the_measured_torque() {
    // transfer 0.05 s = 50 ticks.
    let mut n = node("[wheels]\nmode = \"velocity\"\ntransfer_s = 0.05");
    let measured_torque = [3.0, 2.5, 3.5, 3.0];
    for tick in 1..=5 {
        let mut b = bus(tick, [0.0; 4], [3.0; 4], measured_torque);
        b.velocity_cmd = velocity(tick, [0.3, 0.0, 0.0]);
        let cmd = step(&mut n, tick, &b);
        assert_eq!(cmd.mode, drive_mode::VELOCITY);
        assert!((cmd.speed[0] - 3.0).abs() < 1e-12);
    }
    // The controller stops the velocity command and sends a wrench.
    let target = {
        let mut core =
            WheelForceAllocator::new(&PlatformModel::lru(), &AllocationConfig::default()).unwrap();
        core.solve(&WrenchDemand::Body([60.0, 0.0, 0.0]), &[0.0; 4], &[3.0; 4])
            .torque
    };
    let mut previous = measured_torque;
    for tick in 200..260 {
        let mut b = bus(tick, [0.0; 4], [3.0; 4], measured_torque);
        b.platform_wrench = wrench(tick, wrench_kind::BODY, [60.0, 0.0, 0.0]);
        let cmd = step(&mut n, tick, &b);
        assert_eq!(cmd.mode, drive_mode::TORQUE);
        let k = tick - 200;
        for i in 0..4 {
            if k == 0 {
                assert_eq!(cmd.torque[i], measured_torque[i], "no jump at the switch");
            }
            let step_bound = (target[i] - measured_torque[i]).abs() / 50.0 + 1e-9;
            assert!(
                (cmd.torque[i] - previous[i]).abs() <= step_bound,
                "tick {tick}: ramp"
            );
            if k >= 50 {
                assert!((cmd.torque[i] - target[i]).abs() < 1e-12);
            }
        }
        previous = cmd.torque;
    }
    assert_eq!(n.counter_values().mode_switches, 1);
}

#[test]
fn switching_torque_to_velocity_starts_at_the_measured_speed() {
    let mut n = node("[wheels]\nmode = \"torque\"\ntransfer_s = 0.1");
    let measured_speed = [2.0, 2.2, 1.8, 2.0];
    for tick in 1..=5 {
        let mut b = bus(tick, [0.0; 4], measured_speed, [2.0; 4]);
        b.platform_wrench = wrench(tick, wrench_kind::BODY, [40.0, 0.0, 0.0]);
        assert_eq!(step(&mut n, tick, &b).mode, drive_mode::TORQUE);
    }
    // The wrench stops; a velocity command of 0.3 m/s (3 rad/s) arrives.
    let mut previous = measured_speed;
    for tick in 6..120 {
        let mut b = bus(tick, [0.0; 4], measured_speed, [2.0; 4]);
        b.velocity_cmd = velocity(tick, [0.3, 0.0, 0.0]);
        if tick == 6 {
            // The last wrench is still fresh for the command timeout: the
            // preferred mode (torque) keeps the platform.
            b.platform_wrench = wrench(tick, wrench_kind::BODY, [40.0, 0.0, 0.0]);
            assert_eq!(step(&mut n, tick, &b).mode, drive_mode::TORQUE);
            continue;
        }
        let cmd = step(&mut n, tick, &b);
        assert_eq!(cmd.mode, drive_mode::VELOCITY);
        assert_eq!(cmd.torque, [0.0; 4]);
        for i in 0..4 {
            if tick == 7 {
                assert_eq!(cmd.speed[i], measured_speed[i], "no jump at the switch");
            }
            assert!(
                (cmd.speed[i] - previous[i]).abs() <= 1.2 / 100.0 + 1e-9,
                "ramp"
            );
            if tick >= 107 {
                assert!((cmd.speed[i] - 3.0).abs() < 1e-12);
            }
        }
        previous = cmd.speed;
    }
    assert_eq!(n.counter_values().mode_switches, 1);
}

#[test]
fn fixed_mode_ignores_the_other_input_and_a_bad_config_is_refused() {
    let mut n = node("[wheels]\nmode = \"torque\"\nswitching = \"fixed\"");
    let mut b = bus(1, [0.0; 4], [0.0; 4], [0.0; 4]);
    b.velocity_cmd = velocity(1, [0.3, 0.0, 0.0]);
    let cmd = step(&mut n, 1, &b);
    assert_eq!(
        (cmd.mode, cmd.torque, cmd.speed),
        (drive_mode::TORQUE, [0.0; 4], [0.0; 4])
    );
    assert_eq!(n.counter_values().stale_command, 1);
    let e = WheelNode::from_scenario(&scenario("[wheels.allocation]\ntorque_limit_nm = 40.0"))
        .err()
        .unwrap();
    assert!(e.contains("torque_limit_nm"), "{e}");
}

/// A steering reference with `drive = VELOCITY` (the velocity-interface
/// variant of §3.3): velocity mode drives its (β, κ, ν) through (2.14),
/// wins over the OBC's velocity command, and a non-finite one is refused.
#[test]
fn a_driving_steering_reference_wins_in_velocity_mode() {
    use etna_contracts::steering_drive;
    use etna_model::platform::velocity_kinematics::{
        body_velocity, wheel_steering_from_parameters, SteeringParameters,
    };
    let platform = PlatformModel::lru();
    let p = SteeringParameters {
        beta: 0.3,
        kappa: 0.2,
        nu: 0.1,
    };
    let wheels = wheel_steering_from_parameters(&platform, &p);
    let phi = wheels.map(|w| w.angle);
    let drive = |tick: u64, p: &SteeringParameters| {
        let mut r = SteeringRef::zeroed();
        r.beta = p.beta;
        r.kappa = p.kappa;
        r.nu = p.nu;
        r.drive = steering_drive::VELOCITY;
        Some(valid(r, tick.saturating_sub(1)))
    };
    let mut n = node("[wheels]\nmode = \"velocity\"");
    let mut b = bus(5, phi, [0.0; 4], [0.0; 4]);
    // The OBC asks for something else: the RTC reference wins.
    b.velocity_cmd = velocity(5, [-0.2, 0.0, 0.0]);
    b.steering_ref = drive(5, &p);
    let cmd = step(&mut n, 5, &b);
    assert_eq!(cmd.mode, drive_mode::VELOCITY);
    let expected = body_velocity(&p);
    for (i, w) in wheels.iter().enumerate() {
        assert!(
            (cmd.speed[i] - w.speed / R).abs() < 1e-9,
            "wheel {i}: {} rad/s for {expected:?}, expected {}",
            cmd.speed[i],
            w.speed / R
        );
    }
    // Without the drive flag the same reference only steers: the OBC's
    // command drives (0.2 m/s straight: 2 rad/s on every wheel).
    let mut steer_only = b.clone();
    if let Some(r) = steer_only.steering_ref.as_mut() {
        r.drive = steering_drive::STEERING_ONLY;
    }
    let cmd = step(&mut n, 6, &steer_only);
    assert!(
        cmd.speed.iter().all(|s| (s.abs() - 0.2 / R).abs() < 1e-9),
        "{:?}",
        cmd.speed
    );
    // A non-finite reference: zero speed and a counted fault.
    let before = n.counter_values().invalid_input;
    b.steering_ref = drive(7, &SteeringParameters { nu: f64::NAN, ..p });
    let cmd = step(&mut n, 7, &b);
    assert_eq!(cmd.speed, [0.0; 4]);
    assert_eq!(n.counter_values().invalid_input, before + 1);
}
