//! The Jaco2 j2n6s300 model from `config/robots/j2n6s300.urdf` against the
//! regression values of robot-parameters.md (computed with an independent
//! rigid-body library) and against the structural properties of (2.25).

use etna_model::arm::{self, ArmData, ArmModel};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::PI;
use std::path::Path;

fn jaco() -> ArmModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/j2n6s300.urdf");
    ArmModel::from_urdf_file(&path, Some("ee")).expect("j2n6s300.urdf builds")
}

/// Deterministic pseudo-random numbers in [lo, hi) (xorshift64*).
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

fn max_dev(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

const TOL: f64 = 1e-6;

#[test]
fn reference_values_of_robot_parameters_md() {
    let model = jaco();
    let mut data = ArmData::new(&model);
    assert_eq!(model.nq(), 6);
    assert!((model.moving_mass() - 4.256734).abs() < 1e-9);

    let q_a = [0.0, PI / 2.0, PI, 0.0, 0.0, 0.0];
    let g = arm::gravity(&model, &mut data, &q_a).clone();
    let dev_g = max_dev(
        g.as_slice(),
        &[0.0, 19.055753, -6.918439, -1.184096, 1.019035, 0.0],
    );
    arm::forward_kinematics(&model, &mut data, &q_a);
    let p = arm::frame_placement(&model, &data, model.tip).translation;
    let dev_p = max_dev(p.as_slice(), &[0.905579, 0.064262, 0.2755]);
    let m = arm::crba(&model, &mut data, &q_a).clone();
    let dev_m = max_dev(
        m.diagonal().as_slice(),
        &[1.302122, 1.295236, 0.240769, 0.009175, 0.008971, 0.000582],
    );

    let q_b = [0.0, PI, PI, 0.0, 0.0, 0.0];
    arm::forward_kinematics(&model, &mut data, &q_b);
    let p_b = arm::frame_placement(&model, &data, model.tip).translation;
    let dev_pb = max_dev(p_b.as_slice(), &[0.0, 0.064262, 1.181079]);

    let q_c = [0.3, 2.5, 1.2, -0.5, 0.8, 1.1];
    let qd_c = [0.1, -0.2, 0.3, -0.1, 0.2, 0.05];
    let g_c = arm::gravity(&model, &mut data, &q_c).clone();
    let dev_gc = max_dev(
        g_c.as_slice(),
        &[0.0, 0.512151, 6.751693, 0.794253, -0.938544, 0.0],
    );
    let nle = arm::nonlinear_effects(&model, &mut data, &q_c, &qd_c).clone();
    let dev_nle = max_dev(
        nle.as_slice(),
        &[0.003767, 0.471426, 6.740460, 0.791954, -0.934020, 0.000043],
    );
    let c = arm::coriolis_matrix(&model, &mut data, &q_c, &qd_c).clone();
    let cqd_g = &c * DVector::from_column_slice(&qd_c) + &g_c;
    let dev_cqd = max_dev(cqd_g.as_slice(), nle.as_slice());
    let m_c = arm::crba(&model, &mut data, &q_c).clone();
    let dev_mc = max_dev(
        m_c.diagonal().as_slice(),
        &[0.066004, 0.406258, 0.231513, 0.015942, 0.008971, 0.000582],
    );

    println!(
        "max deviation from reference: g_a {dev_g:.2e}, ee_a {dev_p:.2e}, diagM_a {dev_m:.2e}, ee_b {dev_pb:.2e}, g_c {dev_gc:.2e}, Cq̇+g {dev_nle:.2e}, diagM_c {dev_mc:.2e}; C·q̇+g vs RNEA {dev_cqd:.2e}"
    );
    // The table is rounded to 6 decimals: 1e-6 tolerance = half an ulp of the
    // printed value plus rounding.
    for (what, dev) in [
        ("g(q_a)", dev_g),
        ("ee(q_a)", dev_p),
        ("diag M(q_a)", dev_m),
        ("ee(q_b)", dev_pb),
        ("g(q_c)", dev_gc),
        ("C q̇ + g", dev_nle),
        ("diag M(q_c)", dev_mc),
    ] {
        assert!(dev <= TOL, "{what}: deviation {dev:e} > {TOL:e}");
    }
    assert!(
        dev_cqd < 1e-12,
        "C(q, q̇) q̇ + g must equal RNEA(q, q̇, 0): {dev_cqd:e}"
    );
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let model = jaco();
    let mut data = ArmData::new(&model);
    let mut rng = Rng(7);
    for _ in 0..50 {
        let q = rng.vector(6, -PI, PI);
        let m = arm::crba(&model, &mut data, &q).clone();
        assert!((&m - m.transpose()).amax() < 1e-14);
        let eig = m.symmetric_eigen().eigenvalues;
        assert!(eig.min() > 0.0, "M not positive definite at {q:?}: {eig}");
    }
}

#[test]
fn rnea_equals_m_qdd_plus_c_qd_plus_g() {
    let model = jaco();
    let mut data = ArmData::new(&model);
    let mut rng = Rng(11);
    let mut worst: f64 = 0.0;
    for _ in 0..50 {
        let q = rng.vector(6, -PI, PI);
        let qd = rng.vector(6, -2.0, 2.0);
        let qdd = rng.vector(6, -5.0, 5.0);
        let tau = arm::rnea(&model, &mut data, &q, &qd, &qdd).clone();
        let m = arm::crba(&model, &mut data, &q).clone();
        let c = arm::coriolis_matrix(&model, &mut data, &q, &qd).clone();
        let g = arm::gravity(&model, &mut data, &q).clone();
        let rhs = &m * DVector::from_column_slice(&qdd) + &c * DVector::from_column_slice(&qd) + g;
        worst = worst.max((tau - rhs).amax());
    }
    assert!(worst < 1e-11, "RNEA − (M q̈ + C q̇ + g) = {worst:e}");
}

fn mass_matrix_rate(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64]) -> DMatrix<f64> {
    let h = 1e-6;
    let plus: Vec<f64> = q.iter().zip(qd).map(|(a, b)| a + h * b).collect();
    let minus: Vec<f64> = q.iter().zip(qd).map(|(a, b)| a - h * b).collect();
    let mp = arm::crba(model, data, &plus).clone();
    let mm = arm::crba(model, data, &minus).clone();
    (mp - mm) / (2.0 * h)
}

#[test]
fn mdot_minus_2c_is_skew_symmetric() {
    let model = jaco();
    let mut data = ArmData::new(&model);
    let mut rng = Rng(23);
    let mut worst: f64 = 0.0;
    for _ in 0..30 {
        let q = rng.vector(6, -PI, PI);
        let qd = rng.vector(6, -2.0, 2.0);
        let mdot = mass_matrix_rate(&model, &mut data, &q, &qd);
        let c = arm::coriolis_matrix(&model, &mut data, &q, &qd).clone();
        let n = &mdot - 2.0 * &c;
        worst = worst.max((&n + n.transpose()).amax());
    }
    // Central differences: O(h²) ≈ 1e-12 plus rounding ~1e-10.
    assert!(worst < 1e-7, "max |(Ṁ − 2C) + (Ṁ − 2C)ᵀ| = {worst:e}");
}

fn fk(model: &ArmModel, data: &mut ArmData, q: &[f64]) -> arm::Pose {
    arm::forward_kinematics(model, data, q);
    arm::frame_placement(model, data, model.tip)
}

#[test]
fn jacobian_matches_finite_differences_of_forward_kinematics() {
    let model = jaco();
    let mut data = ArmData::new(&model);
    let mut rng = Rng(5);
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for _ in 0..20 {
        let q = rng.vector(6, -PI, PI);
        let j = arm::frame_jacobian(&model, &mut data, &q, model.tip).clone();
        let x0 = fk(&model, &mut data, &q);
        for k in 0..6 {
            let mut qp = q.clone();
            qp[k] += h;
            let mut qm = q.clone();
            qm[k] -= h;
            let xp = fk(&model, &mut data, &qp);
            let xm = fk(&model, &mut data, &qm);
            let dp = (xp.translation - xm.translation) / (2.0 * h);
            // Angular velocity from Ṙ Rᵀ = [ω]×.
            let w = (xp.rotation - xm.rotation) / (2.0 * h) * x0.rotation.transpose();
            let omega = nalgebra::Vector3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
            for r in 0..3 {
                worst = worst.max((j[(r, k)] - dp[r]).abs());
                worst = worst.max((j[(r + 3, k)] - omega[r]).abs());
            }
        }
    }
    assert!(worst < 1e-8, "J − finite differences = {worst:e}");
}

#[test]
fn jacobian_rate_matches_finite_differences_and_bias() {
    let model = jaco();
    let mut data = ArmData::new(&model);
    let mut rng = Rng(99);
    let h = 1e-6;
    for _ in 0..10 {
        let q = rng.vector(6, -PI, PI);
        let qd = rng.vector(6, -2.0, 2.0);
        arm::frame_jacobian_time_variation(&model, &mut data, &q, &qd, model.tip);
        let jdot = data.jacobian_dot.clone();
        let plus: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
        let minus: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
        let jp = arm::frame_jacobian(&model, &mut data, &plus, model.tip).clone();
        let jm = arm::frame_jacobian(&model, &mut data, &minus, model.tip).clone();
        let fd = (jp - jm) / (2.0 * h);
        assert!((&jdot - fd).amax() < 1e-7, "J̇ vs finite differences");
        let bias = arm::frame_acceleration_bias(&model, &mut data, &q, &qd, model.tip);
        let jdot_qd = &jdot * DVector::from_column_slice(&qd);
        assert!((jdot_qd - DVector::from_column_slice(bias.as_slice())).amax() < 1e-12);
        let twist = arm::frame_velocity(&model, &mut data, &q, &qd, model.tip);
        let j = arm::frame_jacobian(&model, &mut data, &q, model.tip).clone();
        assert!(
            (j * DVector::from_column_slice(&qd) - DVector::from_column_slice(twist.as_slice()))
                .amax()
                < 1e-12
        );
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential_energy() {
    let model = jaco();
    let mut data = ArmData::new(&model);
    let potential = |data: &mut ArmData, q: &[f64]| -> f64 {
        arm::forward_kinematics(&model, data, q);
        (0..model.nq())
            .map(|i| {
                let y = data.o_m_i[i].act_inertia(&model.inertias[i]);
                -model.gravity.dot(&y.first_moment)
            })
            .sum()
    };
    let mut rng = Rng(3);
    let q = rng.vector(6, -PI, PI);
    let g = arm::gravity(&model, &mut data, &q).clone();
    let h = 1e-6;
    for k in 0..6 {
        let mut qp = q.clone();
        qp[k] += h;
        let mut qm = q.clone();
        qm[k] -= h;
        let dv = (potential(&mut data, &qp) - potential(&mut data, &qm)) / (2.0 * h);
        assert!(
            (dv - g[k]).abs() < 1e-7,
            "g[{k}] = {} vs ∂V/∂q = {dv}",
            g[k]
        );
    }
}

#[test]
fn limits_come_from_table_2_2() {
    let model = jaco();
    let j2 = &model.joints[1].limits;
    assert!(
        (j2.lower.to_degrees() - 50.0).abs() < 1e-9 && (j2.upper.to_degrees() - 310.0).abs() < 1e-9
    );
    assert!(model.joints[0].limits.lower.is_infinite());
    let vel: Vec<f64> = model
        .joints
        .iter()
        .map(|j| j.limits.velocity.to_degrees().round())
        .collect();
    assert_eq!(vel, [54.0, 84.0, 54.0, 108.0, 108.0, 108.0]);
    let eff: Vec<f64> = model.joints.iter().map(|j| j.limits.effort).collect();
    assert_eq!(eff, [29.0, 55.0, 29.0, 15.7, 15.7, 15.7]);
}
