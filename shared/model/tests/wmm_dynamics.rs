//! Combined WMM model (§2.2.3): properties of M̄, C̄ (2.26) and of the
//! reduced model (2.32)–(2.33), and the task-space projections of §3.2.1 on
//! the LRU2 (LRU platform + Jaco2 at the default mount).

use etna_model::arm::{self, ArmModel};
use etna_model::platform::constraints::{steering_from_icr, velocity_basis};
use etna_model::platform::wrench::wheel_force_matrix;
use etna_model::task::{analytical_jacobian, pose_coordinates, TaskProjections};
use etna_model::wmm::{self, SteeringConfiguration, WmmData, WmmModel};
use etna_model::PlatformModel;
use nalgebra::{DMatrix, DVector, Vector3};
use std::path::Path;

fn lru2() -> WmmModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/lru2.toml");
    WmmModel::from_file(&path).expect("lru2.toml builds")
}

struct Rng(u64);
impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        lo + (hi - lo) * (x as f64 / (1u64 << 53) as f64)
    }
    fn vector(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n).map(|_| self.uniform(lo, hi)).collect()
    }
}

#[test]
fn config_file_matches_the_built_in_parts() {
    let m = lru2();
    assert_eq!((m.nq(), m.nv(), m.nu()), (9, 7, 10));
    assert!((m.mount.translation - Vector3::new(0.3, 0.0, 0.25)).norm() < 1e-15);
    assert_eq!(m.platform, PlatformModel::lru());
}

#[test]
fn full_inertia_is_spd_and_carries_the_total_mass() {
    let m = lru2();
    let mut d = WmmData::new(&m);
    let mut rng = Rng(1);
    let arm_mass = m.arm.moving_mass() + m.arm.base_inertia.mass;
    for _ in 0..20 {
        let q = rng.vector(9, -3.0, 3.0);
        let qd = rng.vector(9, -1.0, 1.0);
        wmm::full_dynamics(&m, &mut d, &q, &qd);
        let mb = &d.tree.mass_matrix;
        assert!((mb - mb.transpose()).amax() < 1e-13);
        assert!(mb.clone().symmetric_eigen().eigenvalues.min() > 0.0);
        // Translating the whole robot moves all mass.
        assert!((mb[(0, 0)] - (42.0 + arm_mass)).abs() < 1e-12);
        assert!((mb[(1, 1)] - (42.0 + arm_mass)).abs() < 1e-12);
        assert!(mb[(0, 1)].abs() < 1e-12);
        // Gravity does no work on planar motion.
        assert!(d.tree.gravity.rows(0, 3).amax() < 1e-12);
    }
}

#[test]
fn full_mdot_minus_2c_is_skew() {
    let m = lru2();
    let mut d = WmmData::new(&m);
    let mut rng = Rng(2);
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for _ in 0..10 {
        let q = rng.vector(9, -3.0, 3.0);
        let qd = rng.vector(9, -1.0, 1.0);
        let plus: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
        let minus: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
        let mp = arm::crba(&m.tree, &mut d.tree, &plus).clone();
        let mm = arm::crba(&m.tree, &mut d.tree, &minus).clone();
        let mdot = (mp - mm) / (2.0 * h);
        wmm::full_dynamics(&m, &mut d, &q, &qd);
        let n = mdot - 2.0 * &d.tree.coriolis_matrix;
        worst = worst.max((&n + n.transpose()).amax());
    }
    assert!(worst < 1e-6, "Ṁ̄ − 2C̄ not skew: {worst:e}");
}

fn reduced_mass(
    m: &WmmModel,
    d: &mut WmmData,
    q: &[f64],
    phi: &SteeringConfiguration,
) -> DMatrix<f64> {
    let v = vec![0.0; m.nv()];
    let steering = steering_from_icr(&m.platform, phi.beta, phi.kappa);
    wmm::reduced_dynamics(m, d, q, &v, phi, &steering);
    d.mass_matrix.clone()
}

#[test]
fn reduced_model_is_passive_and_consistent_with_newton_euler() {
    let m = lru2();
    let mut d = WmmData::new(&m);
    let mut rng = Rng(3);
    let h = 1e-6;
    let (mut worst_skew, mut worst_rnea): (f64, f64) = (0.0, 0.0);
    for _ in 0..10 {
        let q = rng.vector(9, -3.0, 3.0);
        let v = rng.vector(7, -1.0, 1.0);
        let vdot = rng.vector(7, -2.0, 2.0);
        let phi = SteeringConfiguration {
            beta: rng.uniform(-1.5, 1.5),
            kappa: rng.uniform(-1.0, 1.0),
            beta_dot: rng.uniform(-0.5, 0.5),
            kappa_dot: rng.uniform(-0.5, 0.5),
        };
        let steering = steering_from_icr(&m.platform, phi.beta, phi.kappa);
        wmm::reduced_dynamics(&m, &mut d, &q, &v, &phi, &steering);
        let (mr, cr, gr) = (
            d.mass_matrix.clone(),
            d.coriolis_matrix.clone(),
            d.gravity.clone(),
        );
        let (s, s_dot, qd) = (d.s.clone(), d.s_dot.clone(), d.qd.clone());
        assert!((&mr - mr.transpose()).amax() < 1e-12);
        assert!(
            mr.clone().symmetric_eigen().eigenvalues.min() > 0.0,
            "M ≻ 0"
        );

        // Ṁ along q̇ = S v, φ̇.
        let step = |sign: f64| {
            let qs: Vec<f64> = q
                .iter()
                .zip(qd.iter())
                .map(|(a, b)| a + sign * h * b)
                .collect();
            let ps = SteeringConfiguration {
                beta: phi.beta + sign * h * phi.beta_dot,
                kappa: phi.kappa + sign * h * phi.kappa_dot,
                ..phi
            };
            (qs, ps)
        };
        let (qp, pp) = step(1.0);
        let (qm, pm) = step(-1.0);
        let mdot =
            (reduced_mass(&m, &mut d, &qp, &pp) - reduced_mass(&m, &mut d, &qm, &pm)) / (2.0 * h);
        let n = mdot - 2.0 * &cr;
        worst_skew = worst_skew.max((&n + n.transpose()).amax());

        // Sᵀ RNEA(q, S v, S v̇ + Ṡ v) = M v̇ + C v + g, Eq. (2.32).
        let vv = DVector::from_column_slice(&v);
        let qdd = &s * DVector::from_column_slice(&vdot) + &s_dot * &vv;
        let tau = arm::rnea(&m.tree, &mut d.tree, &q, qd.as_slice(), qdd.as_slice()).clone();
        let lhs = s.transpose() * tau;
        let rhs = &mr * DVector::from_column_slice(&vdot) + &cr * &vv + &gr;
        worst_rnea = worst_rnea.max((lhs - rhs).amax());
    }
    assert!(worst_skew < 1e-6, "Ṁ − 2C not skew: {worst_skew:e}");
    assert!(worst_rnea < 1e-10, "reduced EOM vs RNEA: {worst_rnea:e}");
}

#[test]
fn selection_matrix_satisfies_the_constraints_and_b_is_power_consistent() {
    let m = lru2();
    let mut d = WmmData::new(&m);
    let q = [1.0, -2.0, 0.7, 0.3, 2.5, 1.2, -0.5, 0.8, 1.1];
    let v = [0.4, 0.1, -0.2, 0.3, -0.1, 0.2, 0.05];
    let phi = SteeringConfiguration {
        beta: 0.3,
        kappa: 0.6,
        ..Default::default()
    };
    let steering = steering_from_icr(&m.platform, phi.beta, phi.kappa);
    wmm::reduced_dynamics(&m, &mut d, &q, &v, &phi, &steering);
    // A(q, φ) S = 0, Eq. (2.29): body velocity R_zᵀ ξ̇ satisfies (2.12).
    let a = etna_model::platform::constraints::constraint_matrix(&m.platform, &steering);
    let (st, ct) = q[2].sin_cos();
    let xi = d.qd.rows(0, 3);
    let v_body = Vector3::new(ct * xi[0] + st * xi[1], -st * xi[0] + ct * xi[1], xi[2]);
    assert!((a * v_body).amax() < 1e-12);
    assert!((v_body - velocity_basis(phi.beta, phi.kappa) * v[0]).amax() < 1e-12);
    // Power of the actuators: q̇ᵀ B̄ u = v_plfᵀ B(φ) f_w + η̇ᵀ τ_m.
    let u = DVector::from_column_slice(&[3.0, -1.0, 2.0, 0.5, 1.0, 2.0, -3.0, 0.5, 0.1, -0.2]);
    let p_bar = d.qd.dot(&(&d.b_bar * &u));
    let fw = nalgebra::SVector::<f64, 4>::from_column_slice(&u.as_slice()[..4]);
    let body = wheel_force_matrix(&m.platform, &steering) * fw;
    let p_expected = v_body.dot(&body) + d.qd.rows(3, 6).dot(&u.rows(4, 6));
    assert!((p_bar - p_expected).abs() < 1e-12);
    // And the reduced B preserves it: vᵀ B u.
    let p_red = DVector::from_column_slice(&v).dot(&(&d.input_matrix * &u));
    assert!((p_red - p_expected).abs() < 1e-12);
}

#[test]
fn task_projections_on_the_reduced_model() {
    let m = lru2();
    let mut d = WmmData::new(&m);
    let q = [0.5, 0.2, 0.3, 0.3, 2.5, 1.2, -0.5, 0.8, 1.1];
    let v = [0.0; 7];
    let phi = SteeringConfiguration {
        beta: 0.2,
        kappa: 0.4,
        ..Default::default()
    };
    let steering = steering_from_icr(&m.platform, phi.beta, phi.kappa);
    wmm::reduced_dynamics(&m, &mut d, &q, &v, &phi, &steering);
    let jgeo = arm::frame_jacobian(&m.tree, &mut d.tree, &q, m.tree.tip).clone();
    arm::forward_kinematics(&m.tree, &mut d.tree, &q);
    let x = pose_coordinates(&arm::frame_placement(&m.tree, &d.tree, m.tree.tip));
    let mut jx = DMatrix::zeros(6, 9);
    analytical_jacobian(&jgeo, &x, &mut jx).unwrap();
    // Task Jacobian of the reduced velocities, J S (6×7).
    let js = &jx * &d.s;
    let mut proj = TaskProjections::new(6, 7);
    proj.compute(&js, &d.mass_matrix).unwrap();
    let jp = &proj.pseudo_inverse;
    let n = &proj.null_space_projector;
    let minv = d.mass_matrix.clone().try_inverse().unwrap();
    assert!(
        (&js * jp - DMatrix::identity(6, 6)).amax() < 1e-9,
        "J J^{{M+}} = I"
    );
    assert!(
        (n * js.transpose()).amax() < 1e-9,
        "statically consistent: N Jᵀ = 0"
    );
    assert!(
        (&js * &minv * n).amax() < 1e-9,
        "dynamically consistent: J M⁻¹ N = 0"
    );
    assert!((n * n - n).amax() < 1e-9, "N² = N");
    let mc = jp.transpose() * &d.mass_matrix * jp;
    assert!(
        (mc - &proj.task_inertia).amax() < 1e-7 * proj.task_inertia.amax(),
        "(3.17)"
    );

    // Moore–Penrose case W = I.
    let mut mp = TaskProjections::new(6, 7);
    mp.compute(&js, &DMatrix::identity(7, 7)).unwrap();
    let pinv = js.clone().pseudo_inverse(1e-12).unwrap();
    assert!((&mp.pseudo_inverse - pinv).amax() < 1e-9);
    assert!((&mp.null_space_projector - mp.null_space_projector.transpose()).amax() < 1e-9);
}

#[test]
fn analytical_jacobian_matches_finite_differences_of_task_coordinates() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/j2n6s300.urdf");
    let model = ArmModel::from_urdf_file(&path, None).unwrap();
    let mut data = arm::ArmData::new(&model);
    let q = [0.3, 2.5, 1.2, -0.5, 0.8, 1.1];
    let x_of = |data: &mut arm::ArmData, q: &[f64]| {
        arm::forward_kinematics(&model, data, q);
        pose_coordinates(&arm::frame_placement(&model, data, model.tip))
    };
    let x = x_of(&mut data, &q);
    let jgeo = arm::frame_jacobian(&model, &mut data, &q, model.tip).clone();
    let mut jx = DMatrix::zeros(6, 6);
    analytical_jacobian(&jgeo, &x, &mut jx).unwrap();
    let h = 1e-6;
    for k in 0..6 {
        let mut qp = q;
        qp[k] += h;
        let mut qm = q;
        qm[k] -= h;
        let dx = (x_of(&mut data, &qp) - x_of(&mut data, &qm)) / (2.0 * h);
        for r in 0..6 {
            assert!(
                (jx[(r, k)] - dx[r]).abs() < 1e-7,
                "J[{r},{k}] = {} vs {}",
                jx[(r, k)],
                dx[r]
            );
        }
    }
}
