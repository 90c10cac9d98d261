//! Behaviour of the allocation against independently computed solutions
//! (push-through pseudo-inverse formulas, brute-force active sets), the KKT
//! conditions, the thesis' equivalences (Remarks 3–4) and Exp. 3.1.

use super::*;
use etna_model::platform::constraints::steering_from_icr;
use nalgebra::{DMatrix, DVector, Matrix3, SMatrix};

/// Deterministic pseudo-random numbers in [−1, 1) (xorshift64).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn lru() -> PlatformModel {
    PlatformModel::lru()
}

fn config(form: BodyForm, weighting: ForceWeighting) -> AllocationConfig {
    AllocationConfig {
        body_form: form,
        weighting,
        ..AllocationConfig::default()
    }
}

fn diag_inv(d: &Vector4<f64>) -> DMatrix<f64> {
    DMatrix::from_diagonal(&DVector::from_iterator(4, d.iter().map(|v| 1.0 / v)))
}

/// min ½ fᵀ Q_f f + ½ ‖M f − y‖² without limits, by the push-through
/// identity f = Q_f⁻¹ Mᵀ (M Q_f⁻¹ Mᵀ + I)⁻¹ y — a different route than the
/// (Q_f + MᵀM)⁻¹ Mᵀ y that the fallback and the QP use.
fn push_through(q_f: &Vector4<f64>, m: &DMatrix<f64>, y: &DVector<f64>) -> Vector4<f64> {
    let qi = diag_inv(q_f);
    let k = m * &qi * m.transpose() + DMatrix::identity(m.nrows(), m.nrows());
    let f = &qi * m.transpose() * k.lu().solve(y).unwrap();
    Vector4::from_iterator(f.iter().copied())
}

/// √diag(w) rows of a 3×4 matrix as a dynamic matrix, and √w ⊙ target.
fn weighted_rows(
    m: &SMatrix<f64, 3, 4>,
    w: &[f64; 3],
    t: &Vector3<f64>,
) -> (DMatrix<f64>, DVector<f64>) {
    let mm = DMatrix::from_fn(3, 4, |r, c| w[r].sqrt() * m[(r, c)]);
    let y = DVector::from_fn(3, |r, _| w[r].sqrt() * t[r]);
    (mm, y)
}

fn random_steering(rng: &mut Rng) -> [f64; 4] {
    [0; 4].map(|_: i32| 2.5 * rng.next())
}

#[test]
fn inactive_limits_simplified_qp_equals_weighted_pseudo_inverse() {
    let m = lru();
    let mut rng = Rng(0x5eed);
    for weighting in [ForceWeighting::Force, ForceWeighting::Power] {
        let mut cfg = config(BodyForm::Simplified, weighting);
        cfg.q_e = [1000.0, 50.0, 10.0];
        let mut alloc = WheelForceAllocator::new(&m, &cfg).unwrap();
        for k in 0..40 {
            // Consistent steering, and every fourth case an arbitrary one.
            let phi = if k % 4 == 0 {
                random_steering(&mut rng)
            } else {
                steering_from_icr(&m, 1.5 * rng.next(), 2.0 * rng.next())
            };
            let speeds = [0; 4].map(|_: i32| 3.0 * rng.next());
            let tau = Vector3::new(20.0 * rng.next(), 20.0 * rng.next(), 5.0 * rng.next());
            let out = alloc.solve(&WrenchDemand::Body(tau.into()), &phi, &speeds);
            assert_eq!(out.status, AllocationStatus::Optimal);
            assert!(
                out.at_limit.iter().all(|a| !a),
                "limits must be inactive here: {out:?}"
            );
            let q_f =
                weights::input_weight(weighting, &speeds, m.wheel_radius, cfg.power_regularizer);
            let (mm, y) = weighted_rows(&wheel_force_matrix(&m, &phi), &cfg.q_e, &tau);
            let expected = push_through(&q_f, &mm, &y);
            for i in 0..4 {
                assert!(
                    (out.force[i] - expected[i]).abs() < 1e-5 * (1.0 + expected[i].abs()),
                    "{weighting:?} wheel {i}: QP {} vs pseudo-inverse {}",
                    out.force[i],
                    expected[i]
                );
                assert!((out.torque[i] - out.force[i] * m.wheel_radius).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn inactive_limits_full_and_reduced_qp_equal_their_pseudo_inverse_solutions() {
    let m = lru();
    let mut rng = Rng(42);
    let mut cfg = config(BodyForm::Full, ForceWeighting::Power);
    cfg.q_parallel = [500.0, 200.0, 50.0];
    cfg.q_perp = [2.0, 1.0, 0.5];
    cfg.passive_target = PassiveTarget::Projected;
    cfg.q_e_reduced = 300.0;
    let mut alloc = WheelForceAllocator::new(&m, &cfg).unwrap();
    for _ in 0..40 {
        let (beta, kappa) = (1.2 * rng.next(), 1.5 * rng.next());
        let phi = steering_from_icr(&m, beta, kappa);
        let speeds = [0; 4].map(|_: i32| 2.0 * rng.next());
        let q_f = weights::input_weight(
            ForceWeighting::Power,
            &speeds,
            m.wheel_radius,
            cfg.power_regularizer,
        );
        let b = wheel_force_matrix(&m, &phi);

        let tau = Vector3::new(20.0 * rng.next(), 20.0 * rng.next(), 5.0 * rng.next());
        let out = alloc.solve(&WrenchDemand::Body(tau.into()), &phi, &speeds);
        assert_eq!(
            (out.form, out.status),
            (AllocationForm::Full, AllocationStatus::Optimal)
        );
        assert!(out.at_limit.iter().all(|a| !a), "{out:?}");
        // N_A of a consistent configuration is ΣΣᵀ/‖Σ‖² (the feasible direction, Eq. 2.13).
        let s = velocity_basis(beta, kappa);
        let n: Matrix3<f64> = s * s.transpose() / s.norm_squared();
        let (m_par, y_par) = weighted_rows(&(n * b), &cfg.q_parallel, &(n * tau));
        let (m_perp, y_perp) = weighted_rows(&(b - n * b), &cfg.q_perp, &(tau - n * tau));
        let mm = DMatrix::from_fn(6, 4, |r, c| {
            if r < 3 {
                m_par[(r, c)]
            } else {
                m_perp[(r - 3, c)]
            }
        });
        let y = DVector::from_fn(6, |r, _| if r < 3 { y_par[r] } else { y_perp[r - 3] });
        let expected = push_through(&q_f, &mm, &y);
        for i in 0..4 {
            assert!((out.force[i] - expected[i]).abs() < 1e-5 * (1.0 + expected[i].abs()));
        }

        let tau_r = 20.0 * rng.next();
        let out = alloc.solve(
            &WrenchDemand::Reduced {
                tau: tau_r,
                beta,
                kappa,
            },
            &phi,
            &speeds,
        );
        assert_eq!(
            (out.form, out.status),
            (AllocationForm::Reduced, AllocationStatus::Optimal)
        );
        let g = b.transpose() * s;
        let mm = DMatrix::from_fn(1, 4, |_, c| cfg.q_e_reduced.sqrt() * g[c]);
        let y = DVector::from_element(1, cfg.q_e_reduced.sqrt() * tau_r);
        let expected = push_through(&q_f, &mm, &y);
        for i in 0..4 {
            assert!((out.force[i] - expected[i]).abs() < 1e-5 * (1.0 + expected[i].abs()));
        }
        assert!((out.error[0] - (g.dot(&Vector4::from(out.force)) - tau_r)).abs() < 1e-9);
    }
}

/// Global minimiser of the box QP by enumerating all 3⁴ active sets (free,
/// at lower, at upper) and solving each equality-constrained subproblem.
fn brute_force_box_qp(cost: &QuadraticCost, lo: f64, hi: f64) -> Vector4<f64> {
    let mut best = (f64::INFINITY, Vector4::zeros());
    for code in 0..81u32 {
        let mut set = [0u32; 4];
        let mut c = code;
        for s in &mut set {
            *s = c % 3;
            c /= 3;
        }
        let free: Vec<usize> = (0..4).filter(|&i| set[i] == 0).collect();
        let mut f = Vector4::from_fn(|i, _| match set[i] {
            1 => lo,
            2 => hi,
            _ => 0.0,
        });
        if !free.is_empty() {
            let k = free.len();
            let pff = DMatrix::from_fn(k, k, |r, c| cost.p[(free[r], free[c])]);
            let rhs = DVector::from_fn(k, |r, _| {
                -cost.q[free[r]]
                    - (0..4)
                        .filter(|j| set[*j] != 0)
                        .map(|j| cost.p[(free[r], j)] * f[j])
                        .sum::<f64>()
            });
            let Some(x) = pff.lu().solve(&rhs) else {
                continue;
            };
            for (r, &i) in free.iter().enumerate() {
                f[i] = x[r];
            }
        }
        if f.iter().all(|v| *v >= lo - 1e-9 && *v <= hi + 1e-9) {
            let j = cost.value(&f);
            if j < best.0 {
                best = (j, f);
            }
        }
    }
    best.1
}

#[test]
fn active_limits_respect_bounds_and_satisfy_kkt() {
    let m = lru();
    let mut rng = Rng(7);
    let mut cfg = config(BodyForm::Simplified, ForceWeighting::Power);
    cfg.q_e = [1000.0, 1000.0, 1000.0];
    let mut alloc = WheelForceAllocator::new(&m, &cfg).unwrap();
    let f_max = alloc.model().force_limit();
    assert!(
        (f_max - 25.0 / m.wheel_radius).abs() < 1e-12,
        "limit from ±25 N m and r_w"
    );
    let mut saw_active = 0;
    for _ in 0..60 {
        let phi = random_steering(&mut rng);
        let speeds = [0; 4].map(|_: i32| 3.0 * rng.next());
        // Up to 3× what four wheels at their limit can deliver.
        let tau = [1500.0 * rng.next(), 1500.0 * rng.next(), 400.0 * rng.next()];
        let out = alloc.solve(&WrenchDemand::Body(tau), &phi, &speeds);
        assert_eq!(out.status, AllocationStatus::Optimal);
        for i in 0..4 {
            assert!(out.force[i].abs() <= f_max && out.torque[i].abs() <= 25.0 + 1e-9);
        }
        // KKT from the residual wrench e = B f − τ: stationarity
        // Q_f f + Bᵀ Q_e e + λ_u − λ_l = 0, λ ≥ 0, λ_u (f_max − f) = λ_l (f + f_max) = 0.
        let f = Vector4::from(out.force);
        let b = wheel_force_matrix(&m, &phi);
        let e = b * f - Vector3::from(tau);
        assert!((Vector3::from(out.error) - e).amax() < 1e-9);
        let q_f = weights::input_weight(
            cfg.weighting,
            &speeds,
            m.wheel_radius,
            cfg.power_regularizer,
        );
        let grad = q_f.component_mul(&f) + b.transpose() * Vector3::from(cfg.q_e).component_mul(&e);
        let scale = 1e-5 * (1.0 + grad.amax());
        for i in 0..4 {
            let lambda_u = (-grad[i]).max(0.0);
            let lambda_l = grad[i].max(0.0);
            if out.at_limit[i] {
                // The multiplier must push outwards: −∇J points to the active bound.
                let sign = f[i].signum();
                assert!(
                    -grad[i] * sign >= -scale,
                    "wrong multiplier sign at wheel {i}: {grad}"
                );
            } else {
                assert!(
                    grad[i].abs() <= scale,
                    "stationarity at free wheel {i}: {grad}"
                );
            }
            // Complementarity: a multiplier only where the force sits at its bound.
            let comp = lambda_u * (f_max - f[i]) + lambda_l * (f[i] + f_max);
            assert!(
                comp <= 1e-6 * f_max * (1.0 + grad.amax()),
                "complementarity {comp} at wheel {i}"
            );
        }
        saw_active += out.at_limit.iter().any(|a| *a) as u32;
        // And the active-set result is the global optimum.
        let (_, cost) = alloc.model().cost(&WrenchDemand::Body(tau), &phi, &speeds);
        let best = brute_force_box_qp(&cost, -f_max, f_max);
        assert!(
            (f - best).amax() < 1e-9 * f_max,
            "QP {f} vs enumeration {best}"
        );
    }
    assert!(
        saw_active > 30,
        "the test must exercise active limits ({saw_active}/60)"
    );
}

#[test]
fn power_weighting_moves_force_from_slipping_to_gripping_wheels() {
    // Exp. 3.1 at unit level: straight driving at 0.1 m/s, front wheels
    // (1, 2) gripping, rear wheels (3, 4) slipping: they spin at 0.4 m/s
    // for the same body motion.
    let m = lru();
    let phi = [0.0; 4];
    let r = m.wheel_radius;
    let speeds = [0.1 / r, 0.1 / r, 0.4 / r, 0.4 / r];
    let tau = [120.0, 0.0, 0.0];
    let run = |w| {
        let mut cfg = config(BodyForm::Simplified, w);
        cfg.q_e = [1000.0; 3];
        WheelForceAllocator::new(&m, &cfg)
            .unwrap()
            .solve(&WrenchDemand::Body(tau), &phi, &speeds)
    };
    let force = run(ForceWeighting::Force);
    let power = run(ForceWeighting::Power);
    for out in [&force, &power] {
        assert!(
            out.error.iter().all(|e| e.abs() < 0.5),
            "both realise F_x: {out:?}"
        );
    }
    // Force weighting ignores the speeds: equal shares.
    for i in 1..4 {
        assert!((force.force[i] - force.force[0]).abs() < 1e-3);
    }
    // Power weighting: the gripping front wheels take over.
    assert!(power.force[0] > force.force[0] + 10.0 && power.force[1] > force.force[1] + 10.0);
    assert!(power.force[2] < force.force[2] - 10.0 && power.force[3] < force.force[3] - 10.0);
    // f_i ∝ 1/v_i² for an exactly realised F_x: front/rear = 16.
    assert!((power.force[0] / power.force[2] - 16.0).abs() < 0.5);
    let pn_force = weights::power_norm(&force.force, &speeds, r);
    let pn_power = weights::power_norm(&power.force, &speeds, r);
    assert!(
        pn_power < 0.5 * pn_force,
        "power norm {pn_power} vs {pn_force}"
    );
}

#[test]
fn full_form_equals_simplified_where_remark_3_says_so() {
    let m = lru();
    let mut rng = Rng(99);
    for _ in 0..30 {
        let phi = random_steering(&mut rng);
        let speeds = [0; 4].map(|_: i32| 2.0 * rng.next());
        let q = 200.0 * (1.1 + rng.next());
        let tau = Vector3::new(900.0 * rng.next(), 900.0 * rng.next(), 300.0 * rng.next());
        let mut simple = config(BodyForm::Simplified, ForceWeighting::Power);
        simple.q_e = [q; 3];
        let mut full = config(BodyForm::Full, ForceWeighting::Power);
        full.q_parallel = [q; 3];
        full.q_perp = [q; 3];

        // Q_∥ = Q_⊥ = Q_e = q I and τ⊥_des = (I − N_A) τ_des: the orthogonal
        // split makes ‖e‖² = ‖ẽ∥‖² + ‖ẽ⊥‖², so (3.4) and (3.8) coincide.
        full.passive_target = PassiveTarget::Projected;
        let a = WheelForceAllocator::new(&m, &simple).unwrap().solve(
            &WrenchDemand::Body(tau.into()),
            &phi,
            &speeds,
        );
        let b = WheelForceAllocator::new(&m, &full).unwrap().solve(
            &WrenchDemand::Body(tau.into()),
            &phi,
            &speeds,
        );
        assert!(
            (Vector4::from(a.force) - Vector4::from(b.force)).amax() < 1e-4,
            "{a:?}\n{b:?}"
        );
        assert!((a.objective - b.objective).abs() < 1e-6 * (1.0 + a.objective));

        // τ⊥_des = 0 in (3.6) equals the simplified form fed τ_des = N_A τ_des (Remark 3).
        full.passive_target = PassiveTarget::Zero;
        let n = full::acting_projector(&constraint_matrix(&m, &phi));
        let acting: [f64; 3] = (n * tau).into();
        let a = WheelForceAllocator::new(&m, &simple).unwrap().solve(
            &WrenchDemand::Body(acting),
            &phi,
            &speeds,
        );
        let b = WheelForceAllocator::new(&m, &full).unwrap().solve(
            &WrenchDemand::Body(tau.into()),
            &phi,
            &speeds,
        );
        assert!((Vector4::from(a.force) - Vector4::from(b.force)).amax() < 1e-4);
    }
}

#[test]
fn reduced_form_equals_full_form_without_passive_weight() {
    // With Q_⊥ = 0 and Q_∥ = q I, (3.4) only weighs N_A(B f − τ) and
    // ‖N_A x‖² = (Σᵀx)²/‖Σ‖²: the reduced form (3.12) with τ^r = Σᵀ τ_des
    // and Q_e^r = q/‖Σ‖², limits active or not (Remark 4).
    let m = lru();
    let mut rng = Rng(1234);
    for _ in 0..30 {
        let (beta, kappa) = (1.3 * rng.next(), 2.0 * rng.next());
        let phi = steering_from_icr(&m, beta, kappa);
        let speeds = [0; 4].map(|_: i32| 2.0 * rng.next());
        let tau = Vector3::new(1200.0 * rng.next(), 1200.0 * rng.next(), 300.0 * rng.next());
        let q = 100.0;
        let s = velocity_basis(beta, kappa);
        let mut full = config(BodyForm::Full, ForceWeighting::Power);
        full.q_parallel = [q; 3];
        full.q_perp = [0.0; 3];
        let mut reduced = full;
        reduced.q_e_reduced = q / s.norm_squared();
        let a = WheelForceAllocator::new(&m, &full).unwrap().solve(
            &WrenchDemand::Body(tau.into()),
            &phi,
            &speeds,
        );
        let demand = WrenchDemand::Reduced {
            tau: s.dot(&tau),
            beta,
            kappa,
        };
        let b = WheelForceAllocator::new(&m, &reduced)
            .unwrap()
            .solve(&demand, &phi, &speeds);
        assert_eq!(
            (a.status, b.status),
            (AllocationStatus::Optimal, AllocationStatus::Optimal)
        );
        assert!(
            (Vector4::from(a.force) - Vector4::from(b.force)).amax() < 1e-3,
            "{a:?}\n{b:?}"
        );
        assert!((a.objective - b.objective).abs() < 1e-6 * (1.0 + a.objective));
    }
}

#[test]
fn acting_projector_is_the_null_space_projector_for_consistent_steering() {
    let m = lru();
    for &(beta, kappa) in &[(0.0, 0.0), (0.5, 0.7), (-1.1, -2.0)] {
        let phi = steering_from_icr(&m, beta, kappa);
        let a = constraint_matrix(&m, &phi);
        let exact = etna_model::platform::constraints::null_space_projector(&a, 1e-9).projector;
        assert!((full::acting_projector(&a) - exact).amax() < 1e-9);
    }
    // 1° off: I − A⁺A with a tight tolerance collapses, the nearest-consistent projector does not.
    let mut phi = steering_from_icr(&m, 0.3, 0.5);
    phi[2] += 1f64.to_radians();
    let a = constraint_matrix(&m, &phi);
    let n = full::acting_projector(&a);
    assert!((n.trace() - 1.0).abs() < 1e-12 && (n * n - n).amax() < 1e-12);
    let s = velocity_basis(0.3, 0.5).normalize();
    assert!(
        (s.dot(&(n * s)) - 1.0).abs() < 1e-3,
        "close to the intended direction"
    );
}

#[test]
fn solver_failure_falls_back_to_the_clipped_pseudo_inverse_and_counts() {
    let m = lru();
    let mut cfg = config(BodyForm::Simplified, ForceWeighting::Force);
    cfg.q_e = [10.0; 3];
    // One working-set change: too few for wrenches that saturate several
    // wheels (the start alone clamps them one change each).
    cfg.solver.max_iter = 1;
    let mut alloc = WheelForceAllocator::new(&m, &cfg).unwrap();
    let phi = [0.1, -0.2, 0.3, 0.0];
    let f_max = alloc.model().force_limit();
    let q_f = Vector4::repeat(1.0);
    for (k, tau) in [[4000.0, -3000.0, 500.0], [-5000.0, 2000.0, -900.0]]
        .into_iter()
        .enumerate()
    {
        let out = alloc.solve(&WrenchDemand::Body(tau), &phi, &[0.0; 4]);
        assert_eq!(out.status, AllocationStatus::Fallback);
        assert!(out.iterations > 1, "stopped past the limit: {out:?}");
        assert_eq!(alloc.fallback_count(), k as u64 + 1);
        let (mm, y) = weighted_rows(&wheel_force_matrix(&m, &phi), &cfg.q_e, &Vector3::from(tau));
        let unclipped = push_through(&q_f, &mm, &y);
        for i in 0..4 {
            assert!((out.force[i] - unclipped[i].clamp(-f_max, f_max)).abs() < 1e-9);
        }
    }
    // The limit counts changes, not solves: a wrench within the limits is
    // the unconstrained minimiser, found with none.
    let tau = [50.0, 10.0, 3.0];
    let out = alloc.solve(&WrenchDemand::Body(tau), &phi, &[0.0; 4]);
    assert_eq!((out.status, out.iterations), (AllocationStatus::Optimal, 0));
    assert_eq!(alloc.fallback_count(), 2);
    let (mm, y) = weighted_rows(&wheel_force_matrix(&m, &phi), &cfg.q_e, &Vector3::from(tau));
    let expected = push_through(&q_f, &mm, &y);
    assert!((Vector4::from(out.force) - expected).amax() < 1e-9 * f_max);
}

#[test]
fn non_finite_input_gives_zero_force_and_is_counted() {
    let m = lru();
    let mut alloc = WheelForceAllocator::new(&m, &AllocationConfig::default()).unwrap();
    let cases = [
        (WrenchDemand::Body([f64::NAN, 0.0, 0.0]), [0.0; 4], [0.0; 4]),
        (
            WrenchDemand::Body([10.0, 0.0, f64::INFINITY]),
            [0.0; 4],
            [0.0; 4],
        ),
        (
            WrenchDemand::Reduced {
                tau: 1.0,
                beta: f64::NAN,
                kappa: 0.0,
            },
            [0.0; 4],
            [0.0; 4],
        ),
        (
            WrenchDemand::Body([10.0, 0.0, 0.0]),
            [0.0, f64::NAN, 0.0, 0.0],
            [0.0; 4],
        ),
        (
            WrenchDemand::Body([10.0, 0.0, 0.0]),
            [0.0; 4],
            [f64::NAN, 0.0, 0.0, 0.0],
        ),
    ];
    for (k, (demand, phi, speeds)) in cases.iter().enumerate() {
        let out = alloc.solve(demand, phi, speeds);
        assert_eq!(out.status, AllocationStatus::InvalidInput);
        assert_eq!(out.force, [0.0; 4]);
        assert_eq!(out.torque, [0.0; 4]);
        assert_eq!(alloc.invalid_input_count(), k as u64 + 1);
    }
    // A good sample afterwards is allocated normally.
    let out = alloc.solve(&WrenchDemand::Body([10.0, 0.0, 0.0]), &[0.0; 4], &[1.0; 4]);
    assert_eq!(out.status, AllocationStatus::Optimal);
    assert!((out.wrench[0] - 10.0).abs() < 0.5);
}

#[test]
fn config_parses_with_defaults_and_refuses_bad_values() {
    let file = std::path::Path::new("alloc.toml");
    let cfg: AllocationConfig = etna_config::parse_toml(
        file,
        "weighting = \"force\"\nbody_form = \"full\"\nq_e = [1000.0, 1000.0, 1000.0]\n[solver]\nmax_iter = 30\n",
    )
    .unwrap();
    assert_eq!(cfg.weighting, ForceWeighting::Force);
    assert_eq!(cfg.body_form, BodyForm::Full);
    assert_eq!(cfg.solver.max_iter, 30);
    assert_eq!(cfg.q_perp, AllocationConfig::default().q_perp);
    let err =
        etna_config::parse_toml::<AllocationConfig>(file, "q_e = [1.0, 1.0, 1.0]\nq_f = 1.0\n")
            .unwrap_err();
    assert_eq!(err.line, Some(2), "unknown key named at its line: {err}");
    let m = lru();
    let bad = |c: AllocationConfig| WheelForceAllocator::new(&m, &c).unwrap_err().key;
    let d = AllocationConfig::default();
    assert_eq!(
        bad(AllocationConfig {
            torque_limit_nm: Some(30.0),
            ..d
        }),
        "torque_limit_nm"
    );
    assert_eq!(
        bad(AllocationConfig {
            power_regularizer: 0.0,
            ..d
        }),
        "power_regularizer"
    );
    assert_eq!(
        bad(AllocationConfig {
            q_e: [1.0, -1.0, 1.0],
            ..d
        }),
        "q_e"
    );
    assert_eq!(
        bad(AllocationConfig {
            q_e_reduced: f64::NAN,
            ..d
        }),
        "q_e_reduced"
    );
    // A lower torque limit lowers the force bound.
    let a = WheelForceAllocator::new(
        &m,
        &AllocationConfig {
            torque_limit_nm: Some(10.0),
            ..d
        },
    )
    .unwrap();
    assert!((a.model().force_limit() - 10.0 / m.wheel_radius).abs() < 1e-12);
}
