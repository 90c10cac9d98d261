//! Must-show behaviour of the physics core: passivity, slip against the
//! six-parameter model (4.2) with Table 4.1, the residual the linear model
//! leaves, and determinism.

use etna_hal_sim::physics::params::PhysicsParams;
use etna_hal_sim::physics::terrain::Terrain;
use etna_hal_sim::physics::PhysicsSim;
use etna_hal_sim::{ActuatorCommand, RobotSimulator, RobotState, WheelMode};
use etna_model::platform::WheelOdometry;
use etna_model::slip::{body_slip, SlipFit, SlipObservation, TABLE_4_1};
use etna_model::{PlatformModel, N_WHEELS};

const DT: f64 = 1e-3;

fn sim_on(terrain: Terrain, params: &PhysicsParams, pose: [f64; 3], seed: u64) -> PhysicsSim {
    PhysicsSim::with_terrain(&PlatformModel::lru(), params, terrain, seed, pose, &[])
}

/// The body-level slip the odometry sees: the wheel odometry of Eq. (2.9)
/// (measured wheel speeds and actuator steering angles, nominal radius)
/// against the true body velocity, in the driving frame of Eq. (4.3)–(4.4)
/// (ρ̄ = 0: the simulated chassis lies in the wheel plane).
fn slip_sample(odometry: &WheelOdometry, sim: &PhysicsSim) -> SlipObservation {
    let s = sim.state();
    let measured = odometry
        .estimate(&s.steering_angle, &s.wheel_speed)
        .velocity;
    SlipObservation::new(measured, s.body_velocity, sim.geometry().gravity_body())
}

/// Body twist → steering angles and wheel speeds (Eq. (2.9) per wheel).
fn twist_command(model: &PlatformModel, twist: [f64; 3]) -> ActuatorCommand {
    let mut cmd = ActuatorCommand {
        wheel_mode: WheelMode::Velocity,
        ..ActuatorCommand::default()
    };
    for i in 0..N_WHEELS {
        let [lx, ly] = model.wheel_positions[i];
        let vx = twist[0] - twist[2] * ly;
        let vy = twist[1] + twist[2] * lx;
        cmd.steering[i] = vy.atan2(vx);
        cmd.wheel_speed[i] = vx.hypot(vy) / model.wheel_radius;
    }
    cmd
}

fn mean(xs: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = xs.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

#[test]
fn passivity_unactuated_frictionless_flat_energy_within_0_1_percent() {
    let mut params = PhysicsParams::default();
    params.contact.frictionless = true;
    params.wheel.gear_coulomb = 0.0;
    params.wheel.gear_viscous = 0.0;
    params.wheel.current_noise = 0.0;
    let mut sim = sim_on(
        Terrain::flat(Terrain::pel().default_soil),
        &params,
        [1.0, 2.0, 0.3],
        7,
    );
    sim.set_velocity([0.6, -0.25, 0.9], [3.0, -2.0, 1.0, 4.0]);
    let cmd = ActuatorCommand {
        wheel_mode: WheelMode::Torque,
        ..ActuatorCommand::default()
    };
    let e0 = sim.energy();
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step(&cmd, DT);
        worst = worst.max((sim.energy() - e0).abs() / e0);
    }
    println!("flat frictionless: E0 = {e0:.6} J, max |ΔE|/E0 = {worst:.3e}");
    assert!(worst < 1e-3, "energy drift {worst}");
    // It did move: 10 s of free rotation and translation.
    assert!((sim.state().orientation_rpy[2] - (0.3 + 9.0)).abs() < 1e-6);
}

#[test]
fn passivity_frictionless_rolling_terrain_exchanges_potential_and_kinetic_energy() {
    // Non-trivial check of the integrator: on the Etna undulations the
    // curvature and gravity terms are active; E = T + V must stay put while
    // T changes by a large fraction.
    let mut params = PhysicsParams::default();
    params.contact.frictionless = true;
    params.wheel.gear_coulomb = 0.0;
    params.wheel.gear_viscous = 0.0;
    params.wheel.current_noise = 0.0;
    let mut sim = sim_on(Terrain::etna(), &params, [30.0, 30.0, 0.5], 7);
    sim.set_velocity([0.8, 0.3, 0.4], [0.0; N_WHEELS]);
    let cmd = ActuatorCommand {
        wheel_mode: WheelMode::Torque,
        ..ActuatorCommand::default()
    };
    let e0 = sim.energy();
    let kinetic = |s: &PhysicsSim| {
        let (_, qd) = s.planar_state();
        let v = s.state().body_velocity;
        let _ = qd;
        0.5 * 42.0 * (v[0] * v[0] + v[1] * v[1]) + 0.5 * 3.2396 * v[2] * v[2]
    };
    let t0 = kinetic(&sim);
    let (mut t_min, mut t_max) = (t0, t0);
    let mut worst: f64 = 0.0;
    for _ in 0..10_000 {
        sim.step(&cmd, DT);
        worst = worst.max((sim.energy() - e0).abs());
        let t = kinetic(&sim);
        t_min = t_min.min(t);
        t_max = t_max.max(t);
    }
    println!(
        "rolling frictionless: T0 = {t0:.3} J, T in [{t_min:.3}, {t_max:.3}] J, max |ΔE| = {worst:.3e} J ({:.3e} of T_max)",
        worst / t_max
    );
    assert!(
        t_max - t_min > 0.3 * t0,
        "kinetic energy should change: {t_min}..{t_max}"
    );
    assert!(worst < 1e-3 * t_max, "energy drift {worst} J");
}

/// Drives straight at 0.2 m/s with heading `theta` from `start` on PEL and
/// returns the mean measured slip and the mean Eq. (4.2) prediction over
/// the last `window` seconds of `duration`.
fn straight_drive_on_pel(
    start: [f64; 2],
    theta: f64,
    duration: f64,
    window: f64,
) -> ([f64; 3], [f64; 3]) {
    let model = PlatformModel::lru();
    let odometry = WheelOdometry::new(&model).unwrap();
    let mut sim = sim_on(
        Terrain::pel(),
        &PhysicsParams::default(),
        [start[0], start[1], theta],
        11,
    );
    let cmd = twist_command(&model, [0.2, 0.0, 0.0]);
    let steps = (duration / DT) as usize;
    let from = ((duration - window) / DT) as usize;
    let mut samples = Vec::with_capacity(steps - from);
    for k in 0..steps {
        sim.step(&cmd, DT);
        if k >= from {
            samples.push(slip_sample(&odometry, &sim));
        }
    }
    let measured = [0, 1, 2].map(|j| mean(samples.iter().map(|s| s.slip[j])));
    let predicted =
        [0, 1, 2].map(|j| mean(samples.iter().map(|s| body_slip(&TABLE_4_1, &s.state)[j])));
    let nu = mean(samples.iter().map(|s| s.state.nu));
    println!(
        "start {start:?} θ = {theta:.3}: ν = {nu:.4} m/s, slip measured {measured:?}, Eq. (4.2) {predicted:?} (relative x {:.3})",
        measured[0] / predicted[0]
    );
    (measured, predicted)
}

#[test]
fn slip_on_flat_loose_soil_is_p2_nu() {
    let (measured, predicted) = straight_drive_on_pel([1.0, 2.5], 0.0, 6.0, 3.0);
    // Flat: F_x⃗ = F_y⃗ = 0, so Eq. (4.2) is v_x⃗,slip = p2 ν.
    assert!(
        (measured[0] - predicted[0]).abs() < 0.05 * predicted[0],
        "{measured:?} vs {predicted:?}"
    );
    assert!(
        measured[1].abs() < 0.01 * predicted[0],
        "no side slip on flat ground"
    );
}

#[test]
fn slip_across_the_15_degree_slope_is_downhill_and_matches_eq_4_2_within_20_percent() {
    // Heading +y on the PEL slope (rises along +x): the body's +y axis points
    // to world −x, i.e. downhill is to the left.
    let (measured, predicted) =
        straight_drive_on_pel([8.5, 0.5], std::f64::consts::FRAC_PI_2, 10.0, 6.0);
    // Side slip v_y⃗,slip = v̄_y − v_y < 0 means the body moves towards +y_body = downhill.
    assert!(
        predicted[1] < 0.0 && measured[1] < 0.0,
        "downhill side slip: {measured:?}"
    );
    assert!(
        (measured[1] - predicted[1]).abs() < 0.2 * predicted[1].abs(),
        "lateral {measured:?} vs {predicted:?}"
    );
    assert!(
        (measured[0] - predicted[0]).abs() < 0.2 * predicted[0].abs(),
        "longitudinal {measured:?} vs {predicted:?}"
    );
}

#[test]
fn slip_uphill_and_downhill_on_the_15_degree_slope_matches_eq_4_2_within_20_percent() {
    let (up, up_pred) = straight_drive_on_pel([7.6, 2.5], 0.0, 8.0, 5.0);
    assert!(
        (up[0] - up_pred[0]).abs() < 0.2 * up_pred[0].abs(),
        "uphill {up:?} vs {up_pred:?}"
    );
    let (down, down_pred) = straight_drive_on_pel([9.8, 2.5], std::f64::consts::PI, 8.0, 5.0);
    // Downhill the wheels are overrun: negative slip (p2 − p1 tan 15° < 0).
    assert!(down_pred[0] < 0.0 && down[0] < 0.0, "downhill {down:?}");
    assert!(
        (down[0] - down_pred[0]).abs() < 0.2 * down_pred[0].abs(),
        "downhill {down:?} vs {down_pred:?}"
    );
    assert!(
        up[0] > 2.0 * up_pred[0].abs().min(down_pred[0].abs()),
        "slope dependence"
    );
}

#[test]
fn six_parameter_least_squares_fit_leaves_a_clearly_nonzero_residual() {
    // A varied drive set on the Etna map: speeds, crab angles, curves,
    // slopes, the loosened patch. Each drive 2.5 s (1 s settling), 18 s total.
    let model = PlatformModel::lru();
    let odometry = WheelOdometry::new(&model).unwrap();
    let drives: [([f64; 3], [f64; 3]); 7] = [
        ([10.0, 10.0, 0.0], [0.1, 0.0, 0.0]),
        ([40.0, 12.0, 1.2], [0.4, 0.0, 0.0]),
        ([20.0, 20.0, 0.3], [0.25, 0.0, 0.0]),
        ([33.0, 45.0, 2.5], [0.2, 0.12, 0.0]),
        ([50.0, 30.0, -0.8], [0.3, 0.0, 0.25]),
        ([18.0, 21.0, 1.9], [0.15, -0.1, 0.1]),
        ([12.0, 50.0, -2.2], [0.0, 0.0, 0.4]),
    ];
    let mut fit = SlipFit::default();
    let mut table_residual_squared = 0.0;
    for (i, (pose, twist)) in drives.iter().enumerate() {
        let mut sim = sim_on(
            Terrain::etna(),
            &PhysicsParams::default(),
            *pose,
            100 + i as u64,
        );
        let cmd = twist_command(&model, *twist);
        sim.set_steering(cmd.steering);
        for k in 0..2500 {
            sim.step(&cmd, DT);
            if k >= 1000 && k % 10 == 0 {
                let s = slip_sample(&odometry, &sim);
                let table = body_slip(&TABLE_4_1, &s.state);
                table_residual_squared +=
                    (0..3).map(|j| (s.slip[j] - table[j]).powi(2)).sum::<f64>();
                fit.add(&s);
            }
        }
    }
    let r = fit.solve().unwrap();
    println!(
        "{} samples: LS fit p = {:?}\n  residual RMS {:.3e} m/s (slip RMS {:.3e} m/s, ratio {:.3}); Table 4.1 residual RMS {:.3e} m/s",
        r.rows,
        r.parameters,
        r.residual_rms,
        r.slip_rms,
        r.residual_rms / r.slip_rms,
        (table_residual_squared / r.rows as f64).sqrt()
    );
    assert!(
        r.residual_rms > 0.05 * r.slip_rms,
        "the linear model should not explain the simulated slip exactly"
    );
    assert!(
        r.residual_rms < r.slip_rms,
        "the fit should explain part of the slip"
    );
}

#[test]
fn same_seed_gives_bit_identical_state_and_another_seed_does_not() {
    let model = PlatformModel::lru();
    let run = |seed: u64| {
        let mut sim = sim_on(
            Terrain::etna(),
            &PhysicsParams::default(),
            [20.0, 18.0, 0.4],
            seed,
        );
        let mut cmd = twist_command(&model, [0.3, 0.05, 0.2]);
        for k in 0..3000 {
            if k == 1500 {
                cmd.wheel_mode = WheelMode::Torque;
                cmd.wheel_torque = [4.0, 3.0, 4.0, 3.0];
            }
            sim.step(&cmd, DT);
        }
        *sim.state()
    };
    let a = run(5);
    let b = run(5);
    assert_eq!(a, b);
    let bits = |s: &RobotState| s.position.map(f64::to_bits);
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(a.wheel_current, run(6).wheel_current);
}

/// The gyro's body rates agree with the motion: turning left on the flat
/// (ω_z > 0) integrates to the yaw of the orientation, and driving onto the
/// PEL slope (uphill, nose up) integrates to its pitch.
#[test]
fn body_angular_velocity_integrates_to_the_orientation() {
    let model = PlatformModel::lru();
    let mut sim = sim_on(
        Terrain::pel(),
        &PhysicsParams::default(),
        [5.0, 2.5, 0.0],
        3,
    );
    let cmd = twist_command(&model, [0.25, 0.0, 0.15]);
    let yaw0 = sim.state().orientation_rpy[2];
    let mut integrated_yaw = 0.0;
    for _ in 0..4000 {
        sim.step(&cmd, DT);
        integrated_yaw += sim.state().body_angular_velocity[2] * DT;
    }
    let yaw = sim.state().orientation_rpy[2] - yaw0;
    assert!(yaw > 0.3, "turned left by {yaw} rad");
    assert!(
        (integrated_yaw - yaw).abs() < 0.05 * yaw,
        "∫ω_z dt = {integrated_yaw} rad, Δyaw = {yaw} rad"
    );

    // Straight up the slope (x > 7 m is the 15° incline, rising with x).
    let mut sim = sim_on(
        Terrain::pel(),
        &PhysicsParams::default(),
        [6.0, 2.5, 0.0],
        3,
    );
    let cmd = twist_command(&model, [0.3, 0.0, 0.0]);
    let pitch0 = sim.state().orientation_rpy[1];
    let mut integrated_pitch = 0.0;
    for _ in 0..8000 {
        sim.step(&cmd, DT);
        integrated_pitch += sim.state().body_angular_velocity[1] * DT;
    }
    let pitch = sim.state().orientation_rpy[1] - pitch0;
    assert!(pitch.abs() > 0.1, "pitch changed by only {pitch} rad");
    assert!(
        (integrated_pitch - pitch).abs() < 0.1 * pitch.abs(),
        "∫ω_y dt = {integrated_pitch} rad, Δpitch = {pitch} rad"
    );
}
