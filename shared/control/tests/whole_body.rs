//! The whole-body Cartesian impedance controller of §3.2 (Eq. 3.15–3.31) on
//! the LRU2 model (lru2.toml: LRU platform + Jaco2), φ_i = 0, against
//! independent computations: the projector and pseudoinverse from nalgebra
//! inverses, the closed form of the unconstrained QP, clarabel's optimum
//! of the same QP, the generalized eigenproblem of (Λ, K) and finite
//! differences of the kinematics.

// Joint-indexed numerics read best with index loops.
#![allow(clippy::needless_range_loop)]

mod whole_body_common;

use etna_control::mpc::QpStatus;
use etna_control::whole_body::reference::solve_with_clarabel;
use etna_control::whole_body::{
    double_diagonalization_damping, TorqueLimitOverride, WholeBodyFault, WholeBodyFaultCounters,
    WholeBodyImpedance, WholeBodyImpedanceConfig, WholeBodyOutcome,
};
use nalgebra::{DMatrix, DVector, Matrix6, SymmetricEigen, Vector6};
use whole_body_common::{cases, controller, ee_coordinates, lru2, step, step_moving, HOME};

fn dm<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |r, c| m[(r, c)])
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0, |a, v| a.max(v.abs()))
}

/// No limit can be reached: huge torque and wheel force limits.
fn unlimited() -> WholeBodyImpedanceConfig {
    WholeBodyImpedanceConfig {
        torque_limit: Some([1e6; 6]),
        wheel_force_limit: Some(1e6),
        ..WholeBodyImpedanceConfig::default()
    }
}

#[test]
fn task_jacobian_matches_finite_differences_of_the_pose() {
    let (wbc, mut ws) = controller(&unlimited());
    let model = lru2();
    let mut data = etna_model::arm::ArmData::new(&model.tree);
    for case in cases(&model, 20, 11, 0.5, 0.02) {
        let s = step(&wbc, &mut ws, &case);
        assert_eq!(s.outcome, WholeBodyOutcome::Controlled);
        // q̇ = S v with S = blkdiag(R_z(θ) Σ, I), Σ = (1, 0, 0) for β = κ = 0.
        let h = 1e-6;
        let th = case.q[2];
        let mut qp = case.q;
        let mut qm = case.q;
        let qd: Vec<f64> = (0..9)
            .map(|i| match i {
                0 => th.cos() * case.v[0],
                1 => th.sin() * case.v[0],
                2 => 0.0,
                _ => case.v[i - 2],
            })
            .collect();
        for i in 0..9 {
            qp[i] += h * qd[i];
            qm[i] -= h * qd[i];
        }
        let mut fd = (ee_coordinates(&model, &mut data, &qp)
            - ee_coordinates(&model, &mut data, &qm))
            / (2.0 * h);
        for k in 3..6 {
            // Angles may wrap between the two evaluations.
            fd[k] = etna_model::angle::wrap_angle(fd[k] * 2.0 * h) / (2.0 * h);
        }
        let err = (fd - ws.task_velocity).amax();
        assert!(err < 1e-6, "J v vs finite differences: {err}");
    }
}

#[test]
fn null_space_projector_is_dynamically_consistent_at_random_configurations() {
    let (wbc, mut ws) = controller(&unlimited());
    for case in cases(&lru2(), 50, 3, 0.6, 0.05) {
        let s = step(&wbc, &mut ws, &case);
        assert_eq!(s.outcome, WholeBodyOutcome::Controlled);
        let j = dm(ws.jacobian());
        let m = dm(ws.mass_matrix());
        let n = dm(&ws.projection().projector);
        let m_inv = m.clone().try_inverse().expect("M invertible");
        // N Jᵀ = 0 (static consistency) and J M⁻¹ N = 0 (dynamic consistency).
        let njt = max_abs(&(&n * j.transpose())) / max_abs(&j);
        let jmn = max_abs(&(&j * &m_inv * &n)) / max_abs(&(&j * &m_inv));
        assert!(njt < 1e-10, "N Jᵀ = {njt}");
        assert!(jmn < 1e-10, "J M⁻¹ N = {jmn}");
        // N is a projector, and J^{M+} of (3.19) from plain inverses.
        assert!(max_abs(&(&n * &n - &n)) < 1e-10);
        let lambda = (&j * &m_inv * j.transpose()).try_inverse().unwrap();
        let pinv = &m_inv * j.transpose() * &lambda;
        let p = dm(&ws.projection().pseudo_inverse);
        assert!(max_abs(&(&p - &pinv)) < 1e-8 * max_abs(&pinv));
        let l = dm(&ws.projection().task_inertia);
        assert!(max_abs(&(&l - &lambda)) < 1e-8 * max_abs(&lambda));
        // τ_R ⟂ τ_N split: (I − N) τ + N τ = τ and F = (J^{M+})ᵀ τ.
        let split = ws.range_torque + ws.null_space_torque - ws.control_torque;
        assert!(split.amax() < 1e-9);
    }
}

#[test]
fn without_limits_and_q_u_zero_the_qp_is_the_closed_form() {
    // Q_N = I: well conditioned; the thesis' Q_N = diag(0, 1, …, 1) leaves
    // the (mostly platform) null-space direction nearly unweighted, so the
    // regularisation ε shows at the 10⁻⁵ level there.
    let mut tolerance = 1e-7;
    for q_n in [
        [1.0; 7],
        WholeBodyImpedanceConfig::default().null_space_weight,
    ] {
        closed_form(
            &WholeBodyImpedanceConfig {
                wheel_power_weight: 0.0,
                null_space_weight: q_n,
                ..unlimited()
            },
            tolerance,
        );
        tolerance = 1e-4;
    }
}

fn closed_form(config: &WholeBodyImpedanceConfig, tolerance: f64) {
    let (wbc, mut ws) = controller(config);
    let k = Matrix6::from_diagonal(&Vector6::from(config.stiffness));
    for case in cases(&lru2(), 50, 5, 0.5, 0.1) {
        let s = step(&wbc, &mut ws, &case);
        assert_eq!(s.outcome, WholeBodyOutcome::Controlled);
        assert!(!s.limit_active);
        let j = dm(ws.jacobian());
        let m_inv = dm(ws.mass_matrix()).try_inverse().unwrap();
        let lambda = (&j * &m_inv * j.transpose()).try_inverse().unwrap();
        let n = DMatrix::identity(7, 7) - j.transpose() * &lambda * &j * &m_inv;
        // F_imp = −K x̃ − D ẋ (3.15), x̃ from the desired coordinates.
        let x_des = etna_model::task::pose_coordinates(&case.desired);
        let mut e = ws.pose - x_des;
        for a in 3..6 {
            e[a] = etna_model::angle::wrap_angle(e[a]);
        }
        let xd = ws.jacobian() * nalgebra::SVector::<f64, 7>::from(case.v);
        let f_imp = -(k * e) - ws.damping * xd;
        assert!((f_imp - ws.impedance_wrench).amax() < 1e-9 * f_imp.amax().max(1.0));
        // τ_0: 20 N m/rad joint impedance towards Home, zero on ν.
        let mut tau0 = DVector::zeros(7);
        for i in 0..6 {
            tau0[1 + i] = -20.0 * etna_model::angle::wrap_angle(case.q[3 + i] - HOME[i]);
        }
        let f = DVector::from_column_slice(f_imp.as_slice());
        let g = DVector::from_column_slice(ws.gravity.as_slice());
        let expected = &g + j.transpose() * &f + &n * &tau0;
        let got = DVector::from_column_slice(ws.generalized_force.as_slice());
        let err = (&got - &expected).amax();
        assert!(
            err < tolerance * expected.amax().max(1.0),
            "τ = g + Jᵀ F_imp + N τ_0 (3.20, 3.21): error {err}"
        );
        assert!((ws.wrench - f_imp).amax() < tolerance * f_imp.amax().max(1.0));
        assert!(s.sqrt_range_cost < 1e-3 && s.sqrt_null_space_cost < 1e-3);
        let qp = s.qp.expect("a QP was solved");
        assert_eq!((qp.status, qp.active), (QpStatus::Optimal, 0));
    }
}

/// Exp. 3.5: joint 2 at 5 N m, Q_N = 0.1 I, the end effector pushed 10 cm /
/// 0.3 rad away from its setpoint.
fn exp_3_5() -> WholeBodyImpedanceConfig {
    WholeBodyImpedanceConfig {
        null_space_weight: [0.1; 7],
        torque_limit_override: vec![TorqueLimitOverride {
            joint: 2,
            limit: 5.0,
        }],
        ..WholeBodyImpedanceConfig::default()
    }
}

#[test]
fn joint_2_limited_to_5_nm_stays_within_and_matches_clarabel() {
    for limits_include_gravity in [true, false] {
        let (wbc, mut ws) = controller(&WholeBodyImpedanceConfig {
            limits_include_gravity,
            ..exp_3_5()
        });
        assert_eq!(wbc.arm_torque_limits()[1], 5.0);
        let mut limited = 0;
        for case in cases(&lru2(), 60, 7, 0.5, 0.1) {
            let s = step(&wbc, &mut ws, &case);
            assert_eq!(s.outcome, WholeBodyOutcome::Controlled);
            // (3.27) on g + τ, or on τ = τ_R + τ_N alone.
            let tau = if limits_include_gravity {
                ws.generalized_force
            } else {
                ws.control_torque
            };
            for i in 0..6 {
                let lim = wbc.arm_torque_limits()[i];
                assert!(
                    tau[1 + i].abs() <= lim * (1.0 + 1e-12),
                    "joint {} at {}",
                    i + 1,
                    tau[1 + i]
                );
            }
            assert!(ws.generalized_force.iter().all(|t| t.is_finite()));
            limited += usize::from(ws.limit_active[2]);
            let reference = solve_with_clarabel(ws.qp(), 1e-10).expect("clarabel solves it");
            let z = ws.control_torque;
            let scale = z.amax().max(1.0);
            let diff = (0..7).fold(0.0_f64, |a, i| a.max((z[i] - reference.z[i]).abs()));
            assert!(
                diff < 1e-5 * scale,
                "GI vs clarabel: {diff} (scale {scale})"
            );
            // The exact active set is never worse than the interior point.
            let (o_gi, o_cl) = (
                ws.qp().objective(&z.into()),
                ws.qp().objective(&reference.z),
            );
            assert!(o_gi <= o_cl + 1e-9 * o_cl.abs().max(1.0), "{o_gi} > {o_cl}");
        }
        assert!(
            limited >= 10,
            "joint 2 was limited in only {limited} of 60 cases"
        );
    }
}

#[test]
fn active_limit_trades_null_space_for_range_space() {
    // Same cases with and without the joint-2 limit: where it binds, the
    // range-space error grows by less than the null-space error (Q_R = 10 Q_N).
    let (free, mut wf) = controller(&WholeBodyImpedanceConfig {
        torque_limit_override: vec![],
        ..exp_3_5()
    });
    let (lim, mut wl) = controller(&exp_3_5());
    let mut compared = 0;
    for case in cases(&lru2(), 60, 7, 0.5, 0.1) {
        step(&free, &mut wf, &case);
        let s = step(&lim, &mut wl, &case);
        if !wl.limit_active[2] || wf.limit_active.iter().any(|a| *a) {
            continue;
        }
        compared += 1;
        let total = wl.costs.range + wl.costs.null_space + wl.costs.input;
        let total_free = wf.costs.range + wf.costs.null_space + wf.costs.input;
        assert!(total >= total_free - 1e-9);
        assert!(wl.control_torque[2].abs() < wf.control_torque[2].abs());
        assert!(s.limit_active);
    }
    assert!(
        compared >= 5,
        "only {compared} cases where the limit binds alone"
    );
}

#[test]
fn double_diagonalization_gives_the_requested_damping_ratios() {
    let (wbc, mut ws) = controller(&unlimited());
    let k = Matrix6::from_diagonal(&Vector6::new(450.0, 450.0, 450.0, 12.5, 12.5, 12.5));
    for (n_case, case) in cases(&lru2(), 30, 13, 0.6, 0.05).iter().enumerate() {
        step(&wbc, &mut ws, case);
        let lambda = ws.projection().task_inertia;
        // Independent generalized eigenproblem K w = λ Λ w via Λ^{-1/2}.
        let el = SymmetricEigen::new(lambda);
        let l_isqrt = el.eigenvectors
            * Matrix6::from_diagonal(&el.eigenvalues.map(|v| 1.0 / v.sqrt()))
            * el.eigenvectors.transpose();
        let ek = SymmetricEigen::new(l_isqrt * k * l_isqrt);
        let w = l_isqrt * ek.eigenvectors;
        assert!((w.transpose() * lambda * w - Matrix6::identity()).amax() < 1e-8);
        for zeta in [[0.5; 6], [0.7; 6], [1.0; 6]] {
            let d = double_diagonalization_damping(&lambda, &k, &zeta).unwrap();
            let modal = w.transpose() * d * w;
            for i in 0..6 {
                let expected = 2.0 * zeta[i] * ek.eigenvalues[i].sqrt();
                assert!((modal[(i, i)] - expected).abs() < 1e-6 * expected);
                for c in 0..6 {
                    if c != i {
                        assert!(modal[(i, c)].abs() < 1e-6 * expected, "not diagonal");
                    }
                }
            }
            // D = Λ^{1/2} (2ζ (Λ^{-1/2} K Λ^{-1/2})^{1/2}) Λ^{1/2} for a uniform ζ.
            let l_sqrt = l_isqrt.try_inverse().unwrap();
            let root = ek.eigenvectors
                * Matrix6::from_diagonal(&ek.eigenvalues.map(|v| v.sqrt()))
                * ek.eigenvectors.transpose();
            let d_ref = l_sqrt * (2.0 * zeta[0] * root) * l_sqrt;
            assert!((d - d_ref).amax() < 1e-6 * d_ref.amax(), "case {n_case}");
        }
        // Distinct ratios: still modal (diagonal), each mode gets one of them.
        let zeta = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8];
        let d = double_diagonalization_damping(&lambda, &k, &zeta).unwrap();
        let modal = w.transpose() * d * w;
        for i in 0..6 {
            let ratio = modal[(i, i)] / (2.0 * ek.eigenvalues[i].sqrt());
            assert!(
                zeta.iter().any(|z| (z - ratio).abs() < 1e-6),
                "ratio {ratio}"
            );
        }
        assert!(d.symmetric_eigenvalues().min() > 0.0);
    }
    // Uncoupled Λ and K: every Cartesian direction gets its own ratio.
    let lambda = Matrix6::from_diagonal(&Vector6::new(30.0, 20.0, 10.0, 0.5, 0.4, 0.3));
    let zeta = [0.3, 0.4, 0.5, 0.6, 0.7, 0.8];
    let d = double_diagonalization_damping(&lambda, &k, &zeta).unwrap();
    for i in 0..6 {
        let expected = 2.0 * zeta[i] * (k[(i, i)] * lambda[(i, i)]).sqrt();
        assert!((d[(i, i)] - expected).abs() < 1e-9 * expected);
    }
}

#[test]
fn feed_forward_jacobian_rate_matches_finite_differences() {
    let config = WholeBodyImpedanceConfig {
        feed_forward: true,
        ..unlimited()
    };
    let (wbc, mut ws) = controller(&config);
    let (_, mut ws2) = controller(&config);
    for case in cases(&lru2(), 20, 17, 0.5, 0.05) {
        step(&wbc, &mut ws, &case);
        let j_dot = *ws.jacobian_rate();
        // J(q(t ± h)) along q̇ = S v (S constant for β = κ = 0 except for θ, which stays: θ̇ = 0).
        let h = 1e-6;
        let th = case.q[2];
        let qd = |i: usize| match i {
            0 => th.cos() * case.v[0],
            1 => th.sin() * case.v[0],
            2 => 0.0,
            _ => case.v[i - 2],
        };
        let mut cp = case.clone();
        let mut cm = case.clone();
        for i in 0..9 {
            cp.q[i] += h * qd(i);
            cm.q[i] -= h * qd(i);
        }
        step(&wbc, &mut ws2, &cp);
        let jp = *ws2.jacobian();
        step(&wbc, &mut ws2, &cm);
        let jm = *ws2.jacobian();
        let fd = (jp - jm) / (2.0 * h);
        let err = (fd - j_dot).amax();
        assert!(err < 1e-5 * j_dot.amax().max(1.0), "J̇: {err}");
        // The feed-forward adds M_c ẍ_des + C_c ẋ_des: zero for a resting desired.
        let (_, mut ws3) = controller(&unlimited());
        step(&wbc, &mut ws3, &case);
        assert!((ws3.impedance_wrench - ws.impedance_wrench).amax() < 1e-9);
    }
}

#[test]
fn feed_forward_adds_task_inertia_times_desired_acceleration() {
    let config = WholeBodyImpedanceConfig {
        feed_forward: true,
        ..unlimited()
    };
    let (wbc, mut ws) = controller(&config);
    let (plain, mut wp) = controller(&unlimited());
    let case = &cases(&lru2(), 1, 19, 0.3, 0.05)[0];
    let acc = Vector6::new(0.2, -0.1, 0.3, 0.1, -0.2, 0.05);
    step_moving(&wbc, &mut ws, case, Vector6::zeros(), acc);
    step_moving(&plain, &mut wp, case, Vector6::zeros(), acc);
    let expected = wp.impedance_wrench + ws.projection().task_inertia * acc;
    assert!((ws.impedance_wrench - expected).amax() < 1e-9 * expected.amax());
}

#[test]
fn non_finite_input_gives_zero_or_hold_torque_and_is_counted() {
    let (wbc, mut ws) = controller(&exp_3_5());
    let good = cases(&lru2(), 1, 23, 0.3, 0.05).remove(0);
    let mut counters = WholeBodyFaultCounters::default();
    let s = step(&wbc, &mut ws, &good);
    counters.record(&s.outcome, s.limit_active);
    assert_eq!(s.outcome, WholeBodyOutcome::Controlled);

    let mut bad_state = good.clone();
    bad_state.q[5] = f64::NAN;
    let s = step(&wbc, &mut ws, &bad_state);
    counters.record(&s.outcome, s.limit_active);
    assert_eq!(
        s.outcome,
        WholeBodyOutcome::ZeroTorque(WholeBodyFault::NonFiniteState)
    );
    assert!(ws.generalized_force.iter().all(|t| *t == 0.0));
    assert_eq!(ws.arm_torques(), [0.0; 6]);
    assert_eq!(ws.platform_force(), 0.0);

    let mut bad_desired = good.clone();
    bad_desired.desired.translation.x = f64::INFINITY;
    let s = step(&wbc, &mut ws, &bad_desired);
    counters.record(&s.outcome, s.limit_active);
    assert_eq!(
        s.outcome,
        WholeBodyOutcome::Hold(WholeBodyFault::NonFiniteDesired)
    );
    // Hold = gravity compensation, within the limits.
    for i in 0..7 {
        let g = ws.gravity[i];
        let lim = if i == 0 {
            f64::INFINITY
        } else {
            wbc.arm_torque_limits()[i - 1]
        };
        assert!((ws.generalized_force[i] - g.clamp(-lim, lim)).abs() < 1e-12);
    }
    assert!(ws.generalized_force.iter().all(|t| t.is_finite()));

    let mut bad_wheel = good.clone();
    bad_wheel.wheel_speeds[2] = f64::NAN;
    let s = step(&wbc, &mut ws, &bad_wheel);
    counters.record(&s.outcome, s.limit_active);
    assert_eq!(s.outcome.fault(), Some(WholeBodyFault::NonFiniteState));
    assert_eq!(
        (
            counters.non_finite_state,
            counters.non_finite_desired,
            counters.faults()
        ),
        (2, 1, 3)
    );
    // Recovers on the next good sample.
    assert_eq!(
        step(&wbc, &mut ws, &good).outcome,
        WholeBodyOutcome::Controlled
    );
}

#[test]
fn platform_force_goes_to_the_wheels_and_the_body_x_axis() {
    let (wbc, mut ws) = controller(&unlimited());
    for case in cases(&lru2(), 10, 29, 0.4, 0.1) {
        step(&wbc, &mut ws, &case);
        // φ_i = 0: every wheel pushes along body x, b = (1, 1, 1, 1).
        let f = ws.platform_force();
        for fw in ws.wheel_forces {
            assert!((fw - f / 4.0).abs() < 1e-9 * f.abs().max(1.0));
        }
        assert!(
            (ws.body_wrench - nalgebra::Vector3::new(f, 0.0, 0.0)).amax() < 1e-9 * f.abs().max(1.0)
        );
    }
}

#[test]
fn wheel_force_limit_bounds_the_platform_force() {
    let config = WholeBodyImpedanceConfig {
        wheel_force_limit: Some(2.0),
        ..WholeBodyImpedanceConfig::default()
    };
    let (wbc, mut ws) = controller(&config);
    let mut bound = 0;
    for case in cases(&lru2(), 30, 31, 0.4, 0.2) {
        step(&wbc, &mut ws, &case);
        assert!(ws.platform_force().abs() <= 8.0 * (1.0 + 1e-12));
        assert!(ws
            .wheel_forces
            .iter()
            .all(|f| f.abs() <= 2.0 * (1.0 + 1e-12)));
        bound += usize::from(ws.limit_active[0]);
    }
    assert!(bound > 0);
}

#[test]
fn default_config_is_experiments_3_3_to_3_5_and_parses_from_toml() {
    let d = WholeBodyImpedanceConfig::default();
    assert_eq!(d.stiffness, [450.0, 450.0, 450.0, 12.5, 12.5, 12.5]);
    assert_eq!(d.damping_ratio, [0.5; 6]);
    assert_eq!(d.null_space_weight, [0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
    assert_eq!(d.null_space_stiffness, [20.0; 6]);
    let empty: WholeBodyImpedanceConfig = toml::from_str("").unwrap();
    assert_eq!(empty, d);
    let text = "null_space_weight = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]\n\
                [[torque_limit_override]]\njoint = 2\nlimit = 5.0\n";
    let cfg: WholeBodyImpedanceConfig = toml::from_str(text).unwrap();
    assert_eq!(cfg, exp_3_5());
    let wbc = WholeBodyImpedance::new(lru2(), &d).unwrap();
    // Table 2.2 peak torques from the URDF, 25 N m / 0.1 m per wheel.
    assert_eq!(
        *wbc.arm_torque_limits(),
        [29.0, 55.0, 29.0, 15.7, 15.7, 15.7]
    );
    assert_eq!(wbc.wheel_force_limit(), 250.0);
}

#[test]
fn bad_config_errors_name_the_key() {
    let key = |c: WholeBodyImpedanceConfig| WholeBodyImpedance::new(lru2(), &c).unwrap_err().key;
    let d = WholeBodyImpedanceConfig::default;
    let mut stiffness = d();
    stiffness.stiffness[3] = -1.0;
    assert_eq!(key(stiffness), "stiffness");
    let mut zeta = d();
    zeta.damping_ratio[0] = f64::NAN;
    assert_eq!(key(zeta), "damping_ratio");
    let mut qn = d();
    qn.null_space_weight[6] = -0.1;
    assert_eq!(key(qn), "null_space_weight");
    let mut qr = d();
    qr.range_weight[2] = 0.0;
    assert_eq!(key(qr), "range_weight");
    let mut posture = d();
    posture.posture[1] = f64::INFINITY;
    assert_eq!(key(posture), "posture");
    let joint = WholeBodyImpedanceConfig {
        torque_limit_override: vec![TorqueLimitOverride {
            joint: 7,
            limit: 5.0,
        }],
        ..d()
    };
    assert_eq!(key(joint), "joint");
    let limit = WholeBodyImpedanceConfig {
        torque_limit_override: vec![TorqueLimitOverride {
            joint: 2,
            limit: -5.0,
        }],
        ..d()
    };
    assert_eq!(key(limit), "limit");
    let wheel = WholeBodyImpedanceConfig {
        wheel_force_limit: Some(0.0),
        ..d()
    };
    assert_eq!(key(wheel), "wheel_force_limit");
    let tl = WholeBodyImpedanceConfig {
        torque_limit: Some([10.0, 10.0, -1.0, 10.0, 10.0, 10.0]),
        ..d()
    };
    assert_eq!(key(tl), "torque_limit");
    let reg = WholeBodyImpedanceConfig {
        regularization: 1.0,
        ..d()
    };
    assert_eq!(key(reg), "regularization");
    // Unknown keys and wrong lengths are refused by the parser, naming them.
    let unknown = toml::from_str::<WholeBodyImpedanceConfig>("stifness = [1.0]").unwrap_err();
    assert!(unknown.to_string().contains("stifness"), "{unknown}");
    let short = toml::from_str::<WholeBodyImpedanceConfig>("stiffness = [1.0, 2.0]").unwrap_err();
    assert!(short.to_string().contains("stiffness"), "{short}");
    let e = key(WholeBodyImpedanceConfig {
        damping_ratio: [-0.5; 6],
        ..d()
    });
    assert_eq!(e, "damping_ratio");
}
