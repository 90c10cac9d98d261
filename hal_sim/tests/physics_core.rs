//! Must-show behaviour of the physics core: passivity, slip against the
//! six-parameter model (4.2) with Table 4.1, the residual the linear model
//! leaves, and determinism.

use etna_hal_sim::physics::params::PhysicsParams;
use etna_hal_sim::physics::terrain::Terrain;
use etna_hal_sim::physics::PhysicsSim;
use etna_hal_sim::{ActuatorCommand, RobotSimulator, RobotState, WheelMode};
use etna_model::{PlatformModel, N_WHEELS};
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

const DT: f64 = 1e-3;
/// Table 4.1: p1, p2, p3 (–), p4, p5 (rad/m), p6 (–).
const TABLE_4_1: [f64; 6] = [0.6367, 0.1089, 0.2465, -0.0076, 0.0061, 0.0733];

fn sim_on(terrain: Terrain, params: &PhysicsParams, pose: [f64; 3], seed: u64) -> PhysicsSim {
    PhysicsSim::with_terrain(&PlatformModel::lru(), params, terrain, seed, pose, &[])
}

/// Inverse kinematics of the wheel odometry (§2.1.5): least-squares body
/// velocity (v_x, v_y, ω) from the measured wheel speeds and (actuator)
/// steering angles, nominal radius, contact velocity model of Eq. (2.9).
fn wheel_odometry(model: &PlatformModel, s: &RobotState) -> [f64; 3] {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for i in 0..N_WHEELS {
        let [lx, ly] = model.wheel_positions[i];
        let speed = s.wheel_speed[i] * model.wheel_radius;
        let (sn, cs) = s.steering_angle[i].sin_cos();
        let rows = [([1.0, 0.0, -ly], speed * cs), ([0.0, 1.0, lx], speed * sn)];
        for (a, b) in rows {
            let a = Vector3::from(a);
            ata += a * a.transpose();
            atb += a * b;
        }
    }
    let v = ata.try_inverse().unwrap() * atb;
    [v[0], v[1], v[2]]
}

/// Rotation of a body-frame planar vector into the instantaneous driving
/// frame of Eq. (4.3)–(4.4) (ρ̄ = 0: the simulated chassis lies in the wheel
/// plane): x⃗ along the measured translational velocity.
fn to_drive_frame(beta: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = beta.sin_cos();
    [c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]]
}

/// Eq. (4.2): body-level slip velocity (v_x⃗, v_y⃗, ω) for the measured
/// driving-frame velocity (ν, ·, ω̄) and the linear forces F in the driving frame.
fn slip_model_4_2(p: &[f64; 6], nu: f64, omega: f64, f: [f64; 3]) -> [f64; 3] {
    let (fx, fy) = (f[0] / f[2], f[1] / f[2]);
    [
        (p[0] * fx + p[1]) * nu,
        p[2] * fy * nu,
        (p[3] * fy + p[4]) * nu + p[5] * omega,
    ]
}

/// Parameter influence matrix C of Eq. (4.29), rows for (x⃗, y⃗, ω).
fn influence_rows(nu: f64, omega: f64, f: [f64; 3]) -> [[f64; 6]; 3] {
    let (fx, fy) = (f[0] / f[2], f[1] / f[2]);
    [
        [fx * nu, nu, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, fy * nu, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, fy * nu, nu, omega],
    ]
}

/// One sample of the body-level slip the odometry sees.
#[derive(Debug, Clone, Copy)]
struct SlipSample {
    nu: f64,
    omega: f64,
    force: [f64; 3],
    slip: [f64; 3],
}

fn slip_sample(model: &PlatformModel, sim: &PhysicsSim) -> SlipSample {
    let s = sim.state();
    let measured = wheel_odometry(model, s);
    let actual = s.body_velocity;
    let beta = measured[1].atan2(measured[0]);
    let md = to_drive_frame(beta, measured);
    let slip = to_drive_frame(
        beta,
        [
            measured[0] - actual[0],
            measured[1] - actual[1],
            measured[2] - actual[2],
        ],
    );
    let g = sim.geometry().gravity_body();
    let m = model.mass;
    let force = to_drive_frame(beta, [m * g[0], m * g[1], 0.0]);
    SlipSample {
        nu: md[0],
        omega: md[2],
        force: [force[0], force[1], m * g[2]],
        slip,
    }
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
            samples.push(slip_sample(&model, &sim));
        }
    }
    let measured = [0, 1, 2].map(|j| mean(samples.iter().map(|s| s.slip[j])));
    let predicted = [0, 1, 2].map(|j| {
        mean(
            samples
                .iter()
                .map(|s| slip_model_4_2(&TABLE_4_1, s.nu, s.omega, s.force)[j]),
        )
    });
    let nu = mean(samples.iter().map(|s| s.nu));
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
    let drives: [([f64; 3], [f64; 3]); 7] = [
        ([10.0, 10.0, 0.0], [0.1, 0.0, 0.0]),
        ([40.0, 12.0, 1.2], [0.4, 0.0, 0.0]),
        ([20.0, 20.0, 0.3], [0.25, 0.0, 0.0]),
        ([33.0, 45.0, 2.5], [0.2, 0.12, 0.0]),
        ([50.0, 30.0, -0.8], [0.3, 0.0, 0.25]),
        ([18.0, 21.0, 1.9], [0.15, -0.1, 0.1]),
        ([12.0, 50.0, -2.2], [0.0, 0.0, 0.4]),
    ];
    let mut rows: Vec<[f64; 6]> = Vec::new();
    let mut rhs: Vec<f64> = Vec::new();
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
                let s = slip_sample(&model, &sim);
                for (row, slip) in influence_rows(s.nu, s.omega, s.force).iter().zip(s.slip) {
                    rows.push(*row);
                    rhs.push(slip);
                }
            }
        }
    }
    let a = DMatrix::from_fn(rows.len(), 6, |r, c| rows[r][c]);
    let b = DVector::from_vec(rhs);
    let p = a.clone().svd(true, true).solve(&b, 1e-12).unwrap();
    let residual = &b - &a * &p;
    let rms = |v: &DVector<f64>| (v.norm_squared() / v.len() as f64).sqrt();
    let table = DVector::from_row_slice(&TABLE_4_1);
    let table_residual = &b - &a * &table;
    println!(
        "{} samples: LS fit p = {:?}\n  residual RMS {:.3e} m/s (slip RMS {:.3e} m/s, ratio {:.3}); Table 4.1 residual RMS {:.3e} m/s",
        b.len(),
        p.as_slice(),
        rms(&residual),
        rms(&b),
        rms(&residual) / rms(&b),
        rms(&table_residual)
    );
    assert!(
        rms(&residual) > 0.05 * rms(&b),
        "the linear model should not explain the simulated slip exactly"
    );
    assert!(
        rms(&residual) < rms(&b),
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
