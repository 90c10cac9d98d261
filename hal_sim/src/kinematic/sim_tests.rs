//! Scenario tests of [`KinematicSim`] against hand-computed kinematics.

use super::body_motion::wrap_angle;
use super::KinematicSim;
use crate::config::SimConfig;
use crate::simulator::{ActuatorCommand, RobotSimulator, WheelMode};
use etna_hal::CommandLimits;
use etna_model::{PlatformModel, N_WHEELS};

const DT: f64 = 1e-3;

fn sim() -> (KinematicSim, PlatformModel) {
    let model = PlatformModel::lru();
    (KinematicSim::new(&model, &SimConfig::default()), model)
}

/// Steering angles and wheel speeds of a body velocity, Eq. (2.6)–(2.8),
/// computed here independently of the simulator.
fn wheel_commands(model: &PlatformModel, v: [f64; 3]) -> ActuatorCommand {
    let mut cmd = ActuatorCommand::default();
    for i in 0..N_WHEELS {
        let [lx, ly] = model.wheel_positions[i];
        let vxi = v[0] - ly * v[2];
        let vyi = v[1] + lx * v[2];
        cmd.steering[i] = vyi.atan2(vxi);
        cmd.wheel_speed[i] = vxi.hypot(vyi) / model.wheel_radius;
    }
    cmd
}

#[test]
fn steering_respects_the_80_deg_per_s_rate_and_the_150_deg_range() {
    let (mut sim, model) = sim();
    let rate_limit = 80f64.to_radians();
    let range = 150f64.to_radians();
    let mut cmd = ActuatorCommand {
        steering: [
            170f64.to_radians(),
            -170f64.to_radians(),
            10f64.to_radians(),
            0.0,
        ],
        ..ActuatorCommand::default()
    };
    // The HAL clips the two setpoints beyond the range before the drives see them.
    assert_eq!(CommandLimits::new(&model, &[]).clip(&mut cmd), 2);
    let steps = 3000;
    let mut max_rate: f64 = 0.0;
    let mut time_at_range = None;
    for k in 0..steps {
        sim.step(&cmd, DT);
        let s = sim.state();
        for i in 0..N_WHEELS {
            assert!(s.steering_rate[i].abs() <= rate_limit * (1.0 + 1e-12));
            assert!(s.steering_angle[i].abs() <= range);
            max_rate = max_rate.max(s.steering_rate[i].abs());
        }
        if time_at_range.is_none() && (s.steering_angle[0] - range).abs() < 0.1f64.to_radians() {
            time_at_range = Some((k + 1) as f64 * DT);
        }
    }
    let s = sim.state();
    assert!(
        (max_rate - rate_limit).abs() < 1e-9,
        "saturated at the limit"
    );
    assert!((s.steering_angle[0] - range).abs() < 1e-9);
    assert!((s.steering_angle[1] + range).abs() < 1e-9);
    assert!((s.steering_angle[2] - 10f64.to_radians()).abs() < 1e-9);
    // Saturated ramp until the P rate K_p e drops below 80°/s at e = 4°:
    // (150° − 4°) / 80°/s = 1.825 s; then e shrinks by (1 − K_p dt) = 0.98
    // per step, from 4° to 0.1° in ln(40) / −ln(0.98) = 182.6 steps.
    let t = time_at_range.expect("reached the range");
    let expected = 146.0 / 80.0 + (40f64.ln() / -(0.98f64.ln())).ceil() * DT;
    assert!((t - expected).abs() <= 2.0 * DT, "{t} vs {expected}");
    assert_eq!(model.limits.steering_angle, range);
}

#[test]
fn wheel_speed_step_reaches_63_percent_at_the_time_constant() {
    let (mut sim, _) = sim();
    let tau = SimConfig::default().drives.wheel_speed_time_constant;
    let cmd = ActuatorCommand {
        wheel_speed: [5.0; N_WHEELS],
        ..ActuatorCommand::default()
    };
    let n_tau = (tau / DT).round() as usize;
    for _ in 0..n_tau {
        sim.step(&cmd, DT);
    }
    let expected = 5.0 * (1.0 - (-1.0f64).exp()); // 63.2 %
    for w in sim.state().wheel_speed {
        assert!((w - expected).abs() < 1e-9, "{w} vs {expected}");
    }
    for _ in 0..2 * n_tau {
        sim.step(&cmd, DT);
    }
    let expected = 5.0 * (1.0 - (-3.0f64).exp()); // 95.0 %
    assert!((sim.state().wheel_speed[0] - expected).abs() < 1e-9);
}

#[test]
fn consistent_steering_drives_a_circle_of_the_commanded_radius_and_closes_after_one_lap() {
    let (mut sim, model) = sim();
    // ν = 0.4 m/s along β = 0.3 rad, one lap in 20 s ⇒ R = ν / ω = 1.27 m
    // (fastest wheel 5.4 rad/s, inside the 2π rad/s limit).
    let (nu, beta, period) = (0.4, 0.3f64, 20.0);
    let omega = std::f64::consts::TAU / period;
    let v = [nu * beta.cos(), nu * beta.sin(), omega];
    let radius = nu / omega;
    let cmd = wheel_commands(&model, v);
    // Let the steering and the wheel lag settle (2 s ≫ τ, steering moves < 40°).
    for _ in 0..2000 {
        sim.step(&cmd, DT);
    }
    let start = *sim.state();
    for k in 0..3 {
        assert!(
            (start.body_velocity[k] - v[k]).abs() < 1e-9,
            "settled twist {:?} vs {v:?}",
            start.body_velocity
        );
    }
    assert!(
        sim.contact_residual() < 1e-9,
        "consistent steering: no skid"
    );
    // Instantaneous centre of rotation, body (−v_y/ω, v_x/ω), in the world frame.
    let theta0 = start.orientation_rpy[2];
    let (s0, c0) = theta0.sin_cos();
    let (icr_bx, icr_by) = (-v[1] / omega, v[0] / omega);
    let icr = [
        start.position[0] + c0 * icr_bx - s0 * icr_by,
        start.position[1] + s0 * icr_bx + c0 * icr_by,
    ];
    let steps = (period / DT).round() as usize;
    let mut max_radius_error: f64 = 0.0;
    for _ in 0..steps {
        sim.step(&cmd, DT);
        let p = sim.state().position;
        let r = (p[0] - icr[0]).hypot(p[1] - icr[1]);
        max_radius_error = max_radius_error.max((r - radius).abs());
    }
    let end = sim.state();
    let gap = (end.position[0] - start.position[0]).hypot(end.position[1] - start.position[1]);
    assert!(gap < 1e-3, "lap gap {gap} m");
    assert!(wrap_angle(end.orientation_rpy[2] - theta0).abs() < 1e-6);
    assert!(max_radius_error < 1e-3, "radius error {max_radius_error} m");
    assert_eq!(end.position[2], 0.0);
    // IMU quantities on the circle: yaw rate ω, centripetal ν ω towards the ICR.
    let a = end.body_linear_acceleration;
    assert!((a[0] - (-omega * v[1])).abs() < 1e-9 && (a[1] - omega * v[0]).abs() < 1e-9);
    assert!((a[0].hypot(a[1]) - nu * omega).abs() < 1e-9);
    assert_eq!(end.body_angular_velocity, [0.0, 0.0, end.body_velocity[2]]);
}

#[test]
fn inconsistent_steering_gives_a_skidding_compromise() {
    let (mut sim, model) = sim();
    // Front wheels steered for a left turn, rear wheels straight: no common ICR.
    let mut cmd = wheel_commands(&model, [0.5, 0.0, 0.0]);
    cmd.steering[0] = 20f64.to_radians();
    cmd.steering[1] = 20f64.to_radians();
    for _ in 0..2000 {
        sim.step(&cmd, DT);
    }
    let s = sim.state();
    assert!(sim.contact_residual() > 0.01, "wheels skid");
    let [vx, vy, w] = s.body_velocity;
    // Least squares by hand: rows (1, 0, −l_y) and (0, 1, l_x), symmetric
    // geometry ⇒ v_x = mean(v_w cos φ), v_y = mean(v_w sin φ),
    // ω = Σ(−l_y v_w cos φ + l_x v_w sin φ) / Σ(l_x² + l_y²).
    let vw = 0.5;
    let (s20, c20) = 20f64.to_radians().sin_cos();
    assert!((vx - vw * (2.0 * c20 + 2.0) / 4.0).abs() < 1e-9);
    assert!((vy - vw * 2.0 * s20 / 4.0).abs() < 1e-9);
    let sum_l2: f64 = model
        .wheel_positions
        .iter()
        .map(|p| p[0] * p[0] + p[1] * p[1])
        .sum();
    let lx = model.wheel_positions[0][0];
    assert!((w - 2.0 * lx * vw * s20 / sum_l2).abs() < 1e-9);
}

#[test]
fn torque_mode_current_is_torque_over_the_motor_constant_and_arm_holds() {
    let model = PlatformModel::lru();
    let config = SimConfig::default();
    let mut sim = KinematicSim::new(&model, &config);
    let mut cmd = ActuatorCommand {
        wheel_mode: WheelMode::Torque,
        wheel_torque: [2.0, -2.0, 40.0, 0.0],
        arm_hold: false,
        ..ActuatorCommand::default()
    };
    cmd.arm_torque[1] = 60.0; // > 55 N m
    cmd.arm_torque[4] = 1.0;
    let limits = CommandLimits::new(&model, &config.arm.torque_limits);
    assert_eq!(limits.clip(&mut cmd), 2); // 40 N m, 60 N m
    sim.step(&cmd, DT);
    let s = sim.state();
    let kt = config.drives.motor_torque_constant;
    assert_eq!(s.wheel_torque, [2.0, -2.0, 25.0, 0.0]);
    for i in 0..N_WHEELS {
        assert!((s.wheel_current[i] - s.wheel_torque[i] / kt).abs() < 1e-15);
    }
    assert!(s.wheel_speed[0] > 0.0 && s.wheel_speed[1] < 0.0);
    assert_eq!(s.arm_joints, 6);
    assert_eq!(&s.arm_q[..6], &config.arm.initial_q[..]);
    assert_eq!(s.arm_tau[1], 55.0);
    assert_eq!(s.arm_tau[4], 1.0);

    // Once the rolling friction is saturated (|ω| ≫ ω_s) the wheel
    // accelerates J_eq = J_w + (m/4) r_w² with τ − τ_rr − b ω.
    for _ in 0..100 {
        sim.step(&cmd, DT);
    }
    let w0 = sim.state().wheel_speed[0];
    for _ in 0..100 {
        sim.step(&cmd, DT);
    }
    let w1 = sim.state().wheel_speed[0];
    let d = config.drives;
    let j_eq = d.wheel_inertia + model.mass / 4.0 * model.wheel_radius.powi(2);
    let rolling = d.rolling_resistance_coefficient * model.mass / 4.0
        * etna_model::STANDARD_GRAVITY
        * model.wheel_radius;
    let expected = (2.0 - rolling - d.wheel_damping * 0.5 * (w0 + w1)) / j_eq;
    let measured = (w1 - w0) / (100.0 * DT);
    assert!(
        (measured / expected - 1.0).abs() < 0.01,
        "{measured} vs {expected}"
    );
    assert!(sim.state().arm_qd.iter().all(|&v| v == 0.0));
}

#[test]
fn velocity_mode_torque_estimate_covers_inertia_and_rolling_friction() {
    let (mut sim, model) = sim();
    let cmd = wheel_commands(&model, [0.3, 0.0, 0.0]);
    for _ in 0..1000 {
        sim.step(&cmd, DT);
    }
    let d = SimConfig::default().drives;
    let w = sim.state().wheel_speed[0];
    let rolling = d.rolling_resistance_coefficient * model.mass / 4.0
        * etna_model::STANDARD_GRAVITY
        * model.wheel_radius;
    let expected = d.wheel_damping * w + rolling * (w / d.rolling_friction_smoothing_speed).tanh();
    assert!((sim.state().wheel_torque[0] - expected).abs() < 1e-6);
    assert!((sim.state().wheel_current[0] - expected / d.motor_torque_constant).abs() < 1e-6);
}

#[test]
fn identical_commands_give_bit_identical_states() {
    let run = || {
        let (mut sim, model) = sim();
        let mut states = Vec::new();
        for k in 0..500 {
            let mut cmd = wheel_commands(&model, [0.4, 0.1, 0.2 * (k as f64 * 0.01).sin()]);
            cmd.steering[3] += 0.05;
            sim.step(&cmd, DT);
            states.push(*sim.state());
        }
        states
    };
    assert_eq!(run(), run());
}

#[test]
fn invalid_dt_leaves_the_state_unchanged() {
    let (mut sim, _) = sim();
    let before = *sim.state();
    let cmd = ActuatorCommand::default();
    for dt in [0.0, -1e-3, f64::NAN] {
        sim.step(&cmd, dt);
        assert_eq!(*sim.state(), before);
    }
}

fn slip_config(terrain: Option<&str>, p: [f64; 6]) -> SimConfig {
    SimConfig {
        kinematic: crate::config::KinematicConfig {
            terrain: terrain.map(str::to_string),
        },
        body_slip: Some(crate::config::BodySlipConfig { p }),
        ..SimConfig::default()
    }
}

#[test]
fn body_slip_on_flat_ground_loses_p2_of_the_speed_and_turns_by_p5_per_metre() {
    let model = PlatformModel::lru();
    let p = etna_model::slip::TABLE_4_1;
    let mut sim = KinematicSim::from_config(&model, &slip_config(None, p)).unwrap();
    let v_bar = 0.3;
    let cmd = wheel_commands(&model, [v_bar, 0.0, 0.0]);
    for _ in 0..1000 {
        sim.step(&cmd, DT);
    }
    // Eq. (4.2) on level ground, driving straight: v_x,slip = p2 ν, ω_slip = p5 ν.
    let s = *sim.state();
    assert!((sim.wheel_odometry_velocity()[0] - v_bar).abs() < 1e-12);
    let [vx, vy, w] = s.body_velocity;
    assert!((vx - v_bar * (1.0 - p[1])).abs() < 1e-12, "v_x {vx}");
    assert!(vy.abs() < 1e-12);
    assert!((w + p[4] * v_bar).abs() < 1e-12, "ω {w}");
    assert_eq!(s.orientation_rpy[..2], [0.0, 0.0]);
}

#[test]
fn body_slip_uphill_on_the_pel_ramp_adds_p1_tan_slope_and_the_attitude_is_the_terrains() {
    let model = PlatformModel::lru();
    let p = [0.6, 0.1, 0.25, 0.0, 0.0, 0.0];
    let mut config = slip_config(Some("pel"), p);
    config.initial_pose.x = 8.0;
    config.initial_pose.y = 2.5;
    let mut sim = KinematicSim::from_config(&model, &config).unwrap();
    let gamma = 15f64.to_radians();
    // On the ramp, facing uphill: nose up by the slope (pitch −γ), height from the plane.
    let s = *sim.state();
    assert!(
        (s.orientation_rpy[1] + gamma).abs() < 1e-9,
        "{:?}",
        s.orientation_rpy
    );
    assert!((s.position[2] - 1.0 * gamma.tan()).abs() < 1e-9);
    let v_bar = 0.2;
    let cmd = wheel_commands(&model, [v_bar, 0.0, 0.0]);
    for _ in 0..500 {
        sim.step(&cmd, DT);
    }
    // F_x⃗/F_z⃗ = tan γ uphill: v_x = v̄ (1 − p1 tan γ − p2), horizontal motion along +x.
    let s = *sim.state();
    let expected = v_bar * (1.0 - p[0] * gamma.tan() - p[1]);
    assert!(
        (s.body_velocity[0] - expected).abs() < 1e-9,
        "{:?}",
        s.body_velocity
    );
    assert!(s.position[0] > 8.0 && (s.position[1] - 2.5).abs() < 1e-9);
    assert!((s.position[2] - (s.position[0] - 7.0) * gamma.tan()).abs() < 1e-9);
    // Across the slope (facing +y) the left side is down (roll −γ): F_y⃗/F_z⃗ = −tan γ,
    // v_y,slip = −p3 tan γ ν, so the body slides left (downhill) at p3 tan γ ν.
    let mut config = slip_config(Some("pel"), p);
    config.initial_pose = crate::config::InitialPose {
        x: 8.5,
        y: 1.0,
        theta: std::f64::consts::FRAC_PI_2,
    };
    let mut sim = KinematicSim::from_config(&model, &config).unwrap();
    for _ in 0..500 {
        sim.step(&cmd, DT);
    }
    let s = *sim.state();
    assert!(
        (s.orientation_rpy[0] + gamma).abs() < 1e-9,
        "{:?}",
        s.orientation_rpy
    );
    let slip = etna_model::slip::slip_velocity(
        &[v_bar, 0.0, 0.0],
        &etna_model::slip::Attitude::new(-gamma, 0.0),
        0.0,
        &etna_model::slip::BodySlipParams::new(p),
    );
    assert!(
        (slip[1].abs() - p[2] * gamma.tan() * v_bar).abs() < 1e-9,
        "{slip:?}"
    );
    assert!(
        (s.body_velocity[1] + slip[1]).abs() < 1e-9,
        "{:?}",
        s.body_velocity
    );
    assert!(
        s.body_velocity[1] > 0.0,
        "slides downhill: {:?}",
        s.body_velocity
    );
}

#[test]
fn without_body_slip_a_terrain_changes_only_attitude_and_height() {
    let model = PlatformModel::lru();
    let cmd = wheel_commands(&model, [0.3, 0.1, 0.05]);
    let flat = SimConfig::default();
    let mut on_terrain = SimConfig::default();
    on_terrain.kinematic.terrain = Some("etna".into());
    let mut a = KinematicSim::from_config(&model, &flat).unwrap();
    let mut b = KinematicSim::from_config(&model, &on_terrain).unwrap();
    for _ in 0..3000 {
        a.step(&cmd, DT);
        b.step(&cmd, DT);
    }
    let (sa, sb) = (a.state(), b.state());
    assert_eq!(sa.position[..2], sb.position[..2]);
    assert_eq!(sa.orientation_rpy[2], sb.orientation_rpy[2]);
    assert_eq!(sa.body_velocity, sb.body_velocity);
    let at = b
        .terrain()
        .unwrap()
        .pose_at([sb.position[0], sb.position[1], sb.orientation_rpy[2]]);
    assert_eq!(sb.orientation_rpy[..2], [at.roll, at.pitch]);
    assert_eq!(sb.position[2], at.height);
    assert!(
        at.roll.abs() + at.pitch.abs() > 0.01,
        "the etna map is not level there"
    );
}
