//! The arm coupled to the moving platform in the physics core: passivity of
//! the combined WMM (unactuated, frictionless, flat ground), conservation of
//! horizontal momentum (the arm's reaction moves the base), brakes, torque
//! limits and the end-effector wrench.

use etna_hal::CommandLimits;
use etna_hal_sim::physics::params::{ExternalWrenchEntry, PhysicsParams};
use etna_hal_sim::physics::terrain::Terrain;
use etna_hal_sim::physics::wrench_schedule::WrenchTarget;
use etna_hal_sim::physics::PhysicsSim;
use etna_hal_sim::{ActuatorCommand, RobotSimulator, WheelMode};
use etna_model::PlatformModel;

const DT: f64 = 1e-3;
/// Off-equilibrium start: the Jaco2 transport pose with the upper arm
/// tilted, so that gravity swings joints 2 and 3 and the wrist.
const START_Q: [f64; 6] = [0.3, 2.4, 1.8, 4.2, 1.4, 1.3];
const TORQUE_LIMITS: [f64; 6] = [29.0, 55.0, 29.0, 15.7, 15.7, 15.7];

fn ideal_params() -> PhysicsParams {
    let mut p = PhysicsParams::default();
    p.contact.frictionless = true;
    p.wheel.gear_coulomb = 0.0;
    p.wheel.gear_viscous = 0.0;
    p.wheel.current_noise = 0.0;
    p.arm.joint_viscous = 0.0;
    p.arm.joint_coulomb = 0.0;
    p.arm.limit_damping = 0.0;
    p
}

fn free_command() -> ActuatorCommand {
    ActuatorCommand {
        wheel_mode: WheelMode::Torque,
        arm_hold: false,
        ..ActuatorCommand::default()
    }
}

fn lru2_on_flat(params: &PhysicsParams, q: &[f64]) -> PhysicsSim {
    let sim = PhysicsSim::with_terrain(
        &PlatformModel::lru(),
        params,
        Terrain::flat(Terrain::pel().default_soil),
        7,
        [1.0, 2.0, 0.3],
        q,
    );
    assert!(sim.arm_is_dynamic());
    sim
}

/// Hanging arm (see `tests/data/jaco2_hanging_from_mast.toml`) released
/// at rest 0.5 rad (shoulder) and 0.4 rad (elbow) off its equilibrium,
/// wrist bent (away from the joint 4/6 alignment).
const HANGING_Q: [f64; 6] = [0.0, 3.64, 2.74, 0.0, 1.6, 0.0];
const HANGING_QD: [f64; 6] = [0.0; 6];

#[test]
fn passivity_unactuated_frictionless_wmm_energy_within_0_1_percent_over_10_s() {
    let mut params = ideal_params();
    params.arm.wmm = "tests/data/jaco2_hanging_from_mast.toml".into();
    let mut sim = lru2_on_flat(&params, &HANGING_Q);
    sim.set_arm_state(&HANGING_Q, &HANGING_QD);
    let start_q = HANGING_Q;
    let cmd = free_command();
    let e0 = sim.energy();
    let p0 = sim.horizontal_momentum();
    let start = *sim.state();
    let (mut worst, mut max_arm_kinetic, mut max_platform_kinetic) = (0.0f64, 0.0f64, 0.0f64);
    let mut worst_momentum = 0.0f64;
    let mut max_joint_excursion = 0.0f64;
    let mut max_platform_shift = 0.0f64;
    for _ in 0..10_000 {
        sim.step(&cmd, DT);
        let parts = sim.energy_parts();
        worst = worst.max((parts.total() - e0).abs());
        max_arm_kinetic = max_arm_kinetic.max(parts.arm_kinetic);
        max_platform_kinetic = max_platform_kinetic.max(parts.platform_kinetic);
        let p = sim.horizontal_momentum();
        worst_momentum = worst_momentum.max((p[0] - p0[0]).hypot(p[1] - p0[1]));
        let s = sim.state();
        for (q, q0) in s.arm_q.iter().zip(start_q) {
            max_joint_excursion = max_joint_excursion.max((q - q0).abs());
        }
        max_platform_shift = max_platform_shift
            .max((s.position[0] - start.position[0]).hypot(s.position[1] - start.position[1]));
    }
    let s = sim.state();
    println!(
        "WMM passivity: E0 = {e0:.4} J, max |ΔE| = {worst:.3e} J = {:.3e} of E0 = {:.3e} of the peak arm kinetic energy {max_arm_kinetic:.3} J; peak platform kinetic energy {max_platform_kinetic:.4} J; platform shift up to {max_platform_shift:.4} m, yaw change {:.4} rad; joint excursion up to {max_joint_excursion:.3} rad; max |Δp| = {worst_momentum:.2e} kg m/s",
        worst / e0,
        worst / max_arm_kinetic,
        s.orientation_rpy[2] - start.orientation_rpy[2],
    );
    assert!(worst < 1e-3 * e0, "energy drift {worst} J of {e0} J");
    // Non-trivial: the arm swings, the base reacts.
    assert!(
        max_arm_kinetic > 0.05 * e0.abs().max(1.0),
        "arm kinetic {max_arm_kinetic}"
    );
    assert!(
        max_joint_excursion > 0.3,
        "joints moved {max_joint_excursion} rad"
    );
    assert!(
        max_platform_shift > 0.005,
        "platform moved {max_platform_shift} m"
    );
    assert!(
        max_platform_kinetic > 1e-4,
        "platform kinetic {max_platform_kinetic}"
    );
    // No horizontal external force on frictionless flat ground: the base
    // moves only by the arm's reaction, total momentum stays put (to the
    // integrator's O(h²) error; the peak momentum of the arm is ~1 kg m/s).
    assert!(
        worst_momentum < 5e-3,
        "momentum changed by {worst_momentum}"
    );
}

#[test]
fn brakes_hold_the_joints_and_joint_friction_dissipates() {
    let params = ideal_params();
    let mut held = lru2_on_flat(&params, &START_Q);
    let hold = ActuatorCommand {
        wheel_mode: WheelMode::Torque,
        ..ActuatorCommand::default()
    };
    for _ in 0..500 {
        held.step(&hold, DT);
    }
    let s = held.state();
    for (k, q0) in START_Q.iter().enumerate() {
        assert!((s.arm_q[k] - q0).abs() < 1e-12 && s.arm_qd[k] == 0.0);
    }
    let mut damped_params = PhysicsParams::default();
    damped_params.contact.frictionless = true;
    damped_params.wheel.current_noise = 0.0;
    let mut damped = lru2_on_flat(&damped_params, &START_Q);
    let e0 = damped.energy();
    let mut highest = e0;
    for _ in 0..3000 {
        damped.step(&free_command(), DT);
        highest = highest.max(damped.energy());
    }
    let end = damped.energy();
    println!("joint friction: E {e0:.3} J → {end:.3} J (highest {highest:.3} J)");
    assert!(end < e0 - 0.5, "friction should dissipate: {e0} → {end}");
    assert!(highest < e0 + 1e-3 * e0.abs(), "energy rose to {highest}");
}

#[test]
fn torques_clipped_by_the_hal_limits_are_what_the_arm_applies() {
    let mut sim = lru2_on_flat(&ideal_params(), &START_Q);
    let limits = CommandLimits::new(&PlatformModel::lru(), &TORQUE_LIMITS);
    let mut cmd = free_command();
    cmd.arm_torque[1] = 500.0;
    assert_eq!(limits.clip(&mut cmd), 1);
    sim.step(&cmd, DT);
    assert_eq!(sim.state().arm_tau[1], 55.0);
}

#[test]
fn end_effector_wrench_pushes_the_whole_robot_by_its_jacobian_transpose() {
    // A 20 N push along world +x at the end effector, arm braked: on
    // frictionless flat ground the robot's momentum grows by F t.
    let text = "[physics]\nterrain = \"flat\"\n[physics.contact]\nfrictionless = true\n[[physics.external_wrench]]\nstart = 0.0\nduration = 1.0\nwrench = [20.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nat = \"end_effector\"\n";
    let mut params = PhysicsParams::from_toml_str(std::path::Path::new("ee.toml"), text).unwrap();
    params.wheel.gear_coulomb = 0.0;
    params.wheel.gear_viscous = 0.0;
    let mut sim = lru2_on_flat(&params, &START_Q);
    let cmd = ActuatorCommand {
        wheel_mode: WheelMode::Torque,
        ..ActuatorCommand::default()
    };
    for _ in 0..500 {
        sim.step(&cmd, DT);
    }
    let p = sim.horizontal_momentum();
    // Braked arm: the rigid-body rotation terms are first order in h.
    assert!((p[0] - 20.0 * 0.5).abs() < 1e-3 * 10.0, "momentum {p:?}");
    assert!(p[1].abs() < 1e-3 * 10.0);
    assert!(
        sim.state().body_velocity[2].abs() > 1e-3,
        "off-centre push turns the base"
    );
}

#[test]
fn scripted_joint_torques_do_exactly_their_work_on_the_wmm() {
    // Unactuated, frictionless WMM hanging from the mast; a scripted 2 N m
    // on joint 1 and −1 N m on joint 3 over [0.2, 1.2) s. The energy of
    // the WMM then changes by the work of those torques, ∫ τ_extᵀ η̇ dt,
    // and by nothing else (passivity test above: < 0.1 % drift unforced).
    let mut params = ideal_params();
    params.arm.wmm = "tests/data/jaco2_hanging_from_mast.toml".into();
    params.external_wrench.push(ExternalWrenchEntry {
        start: 0.2,
        duration: 1.0,
        wrench: [2.0, 0.0, -1.0, 0.0, 0.0, 0.0],
        at: WrenchTarget::Joints,
    });
    let mut sim = lru2_on_flat(&params, &HANGING_Q);
    sim.set_arm_state(&HANGING_Q, &HANGING_QD);
    let cmd = free_command();
    let e0 = sim.energy();
    let mut work = 0.0;
    let mut max_energy_gain = 0.0f64;
    for k in 0..2000 {
        let t = k as f64 * DT;
        let qd_before = sim.state().arm_qd;
        sim.step(&cmd, DT);
        let qd_after = sim.state().arm_qd;
        if (0.2..1.2).contains(&t) {
            // Trapezoidal power over the step.
            let power = |qd: &[f64]| 2.0 * qd[0] - qd[2];
            work += 0.5 * (power(&qd_before) + power(&qd_after)) * DT;
        }
        max_energy_gain = max_energy_gain.max(sim.energy() - e0);
    }
    let gained = sim.energy() - e0;
    println!("scripted joint torques: work {work:.4} J, energy change {gained:.4} J");
    assert!(
        work.abs() > 0.05,
        "the torques did almost no work: {work} J"
    );
    assert!(
        (gained - work).abs() <= 0.02 * work.abs() + 1e-3 * e0.abs(),
        "energy change {gained} J against the work {work} J"
    );
    // After the window the energy stays where the torques left it.
    assert!(max_energy_gain >= gained - 1e-3 * e0.abs());
}
