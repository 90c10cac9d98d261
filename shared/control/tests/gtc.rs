//! The GTC (Eq. 3.95) on the Jaco2 j2n6s300 model against the properties
//! §3.4 derives for it, with the arm dynamics (2.25)
//! M η̈ + C η̇ + g = τ + τ_ext integrated in the test with the same model
//! ("perfect model"): RK4 at 1 kHz, the plant's C η̇ + g from RNEA (not the
//! controller's Coriolis matrix).

// Joint-indexed numerics read best with index loops.
#![allow(clippy::needless_range_loop)]

use etna_control::gtc::{
    ArmState, DampingGain, Gtc, GtcConfig, GtcDesired, GtcFault, GtcFaultCounters, GtcOutcome,
    GtcWorkspace, Law, MomentumObserver, ObserverWorkspace, StiffnessGain, TaskDesired,
    TaskSpaceGtc, TaskSpaceGtcConfig, TaskSpaceWorkspace, EXP_3_11_OBSERVER_GAIN,
};
use etna_model::arm::{self, ArmData, ArmModel};
use nalgebra::{DMatrix, DVector, Vector6};
use std::path::Path;

const N: usize = 6;
const DT: f64 = 1e-3;
/// The configuration's default armature, the simulator's `joint_armature`.
const ARMATURE: f64 = 0.02;

fn jaco() -> ArmModel {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/robots/j2n6s300.urdf");
    ArmModel::from_urdf_file(&path, Some("ee")).expect("j2n6s300.urdf builds")
}

/// Table 3.3 (tracking) scaled to the Jaco2: the crate's default gains.
fn table_3_3(stiffness: StiffnessGain) -> GtcConfig {
    GtcConfig {
        stiffness: Some(stiffness),
        torque_limit: Some(vec![1e6; N]),
        ..GtcConfig::default()
    }
}

/// Desired joint trajectory: η_des = c + a sin(w t + φ), with its derivatives.
#[derive(Clone, Copy)]
struct Sinusoid {
    amplitude: f64,
}

impl Sinusoid {
    const CENTER: [f64; N] = [0.0, 3.0, 2.5, 0.5, 0.3, 0.0];
    const W: [f64; N] = [1.1, 0.9, 1.3, 1.7, 1.9, 2.3];
    fn sample(&self, t: f64) -> [[f64; N]; 3] {
        let mut s = [[0.0; N]; 3];
        for i in 0..N {
            let (w, ph) = (Self::W[i], 0.4 * i as f64);
            let a = self.amplitude;
            s[0][i] = Self::CENTER[i] + a * (w * t + ph).sin();
            s[1][i] = a * w * (w * t + ph).cos();
            s[2][i] = -a * w * w * (w * t + ph).sin();
        }
        s
    }
}

/// The plant (2.25) with the same model (and armature) as the controller.
struct Plant {
    model: ArmModel,
    data: ArmData,
    armature: f64,
}

impl Plant {
    fn new(armature: f64) -> Self {
        let model = jaco();
        let data = ArmData::new(&model);
        Self {
            model,
            data,
            armature,
        }
    }

    /// η̈ = M⁻¹ (τ + τ_ext − C η̇ − g).
    fn acceleration(&mut self, q: &[f64], qd: &[f64], tau: &[f64]) -> [f64; N] {
        let h = arm::nonlinear_effects(&self.model, &mut self.data, q, qd).clone();
        let mut m = arm::crba(&self.model, &mut self.data, q).clone();
        for i in 0..N {
            m[(i, i)] += self.armature;
        }
        let rhs = DVector::from_iterator(N, (0..N).map(|i| tau[i] - h[i]));
        let a = m.cholesky().expect("M is s.p.d.").solve(&rhs);
        std::array::from_fn(|i| a[i])
    }
}

/// One RK4 step of (q, q̇, s) where ṡ = σᵀ τ_ext is the supplied energy;
/// `torque(t, q, q̇)` returns (τ + τ_ext, σᵀ τ_ext). With `zoh`, the torque
/// of the step's start is held (a 1 kHz controller); otherwise the law is
/// evaluated at every stage (the continuous-time closed loop).
fn rk4<F>(
    plant: &mut Plant,
    t: f64,
    q: &mut [f64; N],
    qd: &mut [f64; N],
    supply: &mut f64,
    zoh: bool,
    mut torque: F,
) where
    F: FnMut(f64, &[f64; N], &[f64; N]) -> ([f64; N], f64),
{
    let held = torque(t, q, qd);
    let mut eval = |plant: &mut Plant, tt: f64, qq: &[f64; N], vv: &[f64; N]| {
        let (tau, p) = if zoh { held } else { torque(tt, qq, vv) };
        (plant.acceleration(qq, vv, &tau), p)
    };
    let add = |a: &[f64; N], b: &[f64; N], h: f64| -> [f64; N] {
        std::array::from_fn(|i| a[i] + h * b[i])
    };
    let (a1, p1) = eval(plant, t, q, qd);
    let (q2, v2) = (add(q, qd, DT / 2.0), add(qd, &a1, DT / 2.0));
    let (a2, p2) = eval(plant, t + DT / 2.0, &q2, &v2);
    let (q3, v3) = (add(q, &v2, DT / 2.0), add(qd, &a2, DT / 2.0));
    let (a3, p3) = eval(plant, t + DT / 2.0, &q3, &v3);
    let (q4, v4) = (add(q, &v3, DT), add(qd, &a3, DT));
    let (a4, p4) = eval(plant, t + DT, &q4, &v4);
    for i in 0..N {
        q[i] += DT / 6.0 * (qd[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
        qd[i] += DT / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i]);
    }
    *supply += DT / 6.0 * (p1 + 2.0 * p2 + 2.0 * p3 + p4);
}

fn desired<'a>(s: &'a [[f64; N]; 3], beta: f64) -> GtcDesired<'a> {
    GtcDesired {
        position: &s[0],
        velocity: &s[1],
        acceleration: &s[2],
        beta,
    }
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Closed-loop run of `gtc` on the sinusoid; `tau_ext(t)` disturbs the
/// plant. Returns per 1 ms sample (t, V_GTC, V*_GTC, supply ∫σᵀτ_ext, η̃, η̃̇).
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
fn run(
    gtc: &Gtc,
    armature: f64,
    traj: Sinusoid,
    offset: ([f64; N], [f64; N]),
    seconds: f64,
    zoh: bool,
    beta: fn(f64) -> f64,
    tau_ext: fn(f64) -> [f64; N],
) -> Vec<(f64, f64, Option<f64>, f64, [f64; N], [f64; N])> {
    let mut ws = GtcWorkspace::new(gtc);
    let mut plant = Plant::new(armature);
    let s0 = traj.sample(0.0);
    let mut q: [f64; N] = std::array::from_fn(|i| s0[0][i] + offset.0[i]);
    let mut qd: [f64; N] = std::array::from_fn(|i| s0[1][i] + offset.1[i]);
    let mut supply = 0.0;
    let mut out = Vec::new();
    let steps = (seconds / DT).round() as usize;
    for k in 0..=steps {
        let t = k as f64 * DT;
        let s = traj.sample(t);
        let step = gtc.step(
            &mut ws,
            &ArmState {
                position: &q,
                velocity: &qd,
            },
            &desired(&s, beta(t)),
        );
        assert_eq!(step.outcome, GtcOutcome::Tracking, "t = {t}");
        let st = step.storage.unwrap();
        let e: [f64; N] = std::array::from_fn(|i| q[i] - s[0][i]);
        let ed: [f64; N] = std::array::from_fn(|i| qd[i] - s[1][i]);
        out.push((t, st.v_gtc, st.v_gtc_star, supply, e, ed));
        if k == steps {
            break;
        }
        let mut law = |tt: f64, qq: &[f64; N], vv: &[f64; N]| {
            let s = traj.sample(tt);
            let step = gtc.step(
                &mut ws,
                &ArmState {
                    position: qq,
                    velocity: vv,
                },
                &desired(&s, beta(tt)),
            );
            assert_eq!(step.outcome, GtcOutcome::Tracking);
            let ext = tau_ext(tt);
            let tau: [f64; N] = std::array::from_fn(|i| ws.torque()[i] + ext[i]);
            let sigma_ext: f64 = (0..N).map(|i| ws.sigma()[i] * ext[i]).sum();
            (tau, sigma_ext)
        };
        rk4(&mut plant, t, &mut q, &mut qd, &mut supply, zoh, &mut law);
        assert!(q.iter().chain(&qd).all(|x| x.is_finite()), "t = {t}");
    }
    out
}

fn no_beta(_: f64) -> f64 {
    0.0
}
fn no_ext(_: f64) -> [f64; N] {
    [0.0; N]
}
const OFFSET: ([f64; N], [f64; N]) = (
    [0.05, -0.04, 0.03, 0.06, -0.05, 0.04],
    [0.1, 0.05, -0.1, 0.2, -0.15, 0.1],
);

#[test]
fn v_gtc_decays_as_exp_minus_2_alpha_t_with_h_alpha_m_and_omega_alpha_i() {
    // Eq. (3.109)–(3.112): H = α M(η), Ω = α I, any constant K.
    let alpha = 2.0;
    let cfg = GtcConfig {
        omega: vec![alpha; N],
        damping: DampingGain::Inertia { alpha },
        stiffness: Some(StiffnessGain::Diagonal {
            values: vec![40.0, 60.0, 30.0, 5.0, 3.0, 1.0],
        }),
        torque_limit: Some(vec![1e6; N]),
        ..GtcConfig::default()
    };
    let gtc = Gtc::new(jaco(), &cfg).unwrap();
    let rows = run(
        &gtc,
        ARMATURE,
        Sinusoid { amplitude: 0.3 },
        OFFSET,
        5.0,
        false,
        no_beta,
        no_ext,
    );
    let v0 = rows[0].1;
    assert!(v0 > 1e-3, "V(0) = {v0}");
    let mut worst = 0.0f64;
    for &(t, v, ..) in &rows {
        let expected = v0 * (-2.0 * alpha * t).exp();
        worst = worst.max((v / expected - 1.0).abs());
    }
    assert!(worst < 0.01, "max |V / (V0 e^(−2αt)) − 1| = {worst}");
}

#[test]
fn with_a_time_varying_beta_the_exponential_is_an_upper_bound() {
    // Remark 13, Eq. (3.114)–(3.115): H = (α + β(t)) M, Ω = α I.
    let alpha = 2.0;
    let cfg = GtcConfig {
        omega: vec![alpha; N],
        damping: DampingGain::InertiaBoosted { alpha },
        stiffness: Some(StiffnessGain::Diagonal {
            values: vec![40.0, 60.0, 30.0, 5.0, 3.0, 1.0],
        }),
        torque_limit: Some(vec![1e6; N]),
        ..GtcConfig::default()
    };
    let gtc = Gtc::new(jaco(), &cfg).unwrap();
    let beta = |t: f64| 1.0 + (3.0 * t).sin();
    let rows = run(
        &gtc,
        ARMATURE,
        Sinusoid { amplitude: 0.3 },
        OFFSET,
        3.0,
        false,
        beta,
        no_ext,
    );
    let v0 = rows[0].1;
    for &(t, v, ..) in &rows[1..] {
        assert!(v <= v0 * (-2.0 * alpha * t).exp() * (1.0 + 1e-6), "t = {t}");
    }
    // And β > 0 does make it strictly faster than the bound.
    let (t, v, ..) = rows[rows.len() - 1];
    assert!(v < 0.5 * v0 * (-2.0 * alpha * t).exp());
}

#[test]
fn zero_effective_stiffness_km_minus_h_omega_is_stable_and_the_velocity_error_converges() {
    // Exp. 3.9's K_m = −H Ω (K_m,eff = 0 in 3.104), Table 3.3 gains, the
    // controller at 1 kHz (zero-order hold).
    let cfg = table_3_3(StiffnessGain::Effective {
        values: vec![0.0; N],
    });
    let gtc = Gtc::new(jaco(), &cfg).unwrap();
    let ws = {
        let mut ws = GtcWorkspace::new(&gtc);
        let s = Sinusoid { amplitude: 0.3 }.sample(0.0);
        gtc.step(
            &mut ws,
            &ArmState {
                position: &s[0],
                velocity: &s[1],
            },
            &desired(&s, 0.0),
        );
        ws
    };
    // K_m is indeed −H Ω (the GTC's K_m is not p.d. here).
    for i in 0..N {
        let h = ws.damping_matrix()[(i, i)];
        assert!((ws.stiffness_matrix()[(i, i)] + h * 30.0).abs() < 1e-12);
    }
    // Tracking: the velocity error falls to a residual of the Coriolis part
    // −C Ω of the effective P-gain (Table 3.2) acting on the position error
    // that is no longer pulled back.
    let rows = run(
        &gtc,
        ARMATURE,
        Sinusoid { amplitude: 0.3 },
        OFFSET,
        5.0,
        true,
        no_beta,
        no_ext,
    );
    let ed0 = norm(&rows[0].5);
    let rms = |from: f64| {
        let tail: Vec<_> = rows.iter().filter(|r| r.0 >= from).collect();
        (tail.iter().map(|r| norm(&r.5).powi(2)).sum::<f64>() / tail.len() as f64).sqrt()
    };
    assert!(
        rms(1.0) < 0.1 * ed0,
        "RMS ‖η̃̇‖ in 1–5 s: {}, initial {ed0}",
        rms(1.0)
    );
    let e_max = rows.iter().map(|r| norm(&r.4)).fold(0.0, f64::max);
    assert!(
        e_max < 2.0 * norm(&rows[0].4),
        "‖η̃‖ stays bounded: max {e_max}"
    );
    // Regulation (Exp. 3.11's case): C η̇ vanishes with η̇, the velocity
    // error converges to zero and the position error stays where it was.
    let rows = run(
        &gtc,
        ARMATURE,
        Sinusoid { amplitude: 0.0 },
        OFFSET,
        5.0,
        true,
        no_beta,
        no_ext,
    );
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    assert!(
        norm(&last.5) < 1e-6 * norm(&first.5),
        "‖η̃̇(5 s)‖ = {}",
        norm(&last.5)
    );
    assert!(
        norm(&last.4) > 0.5 * norm(&first.4) && norm(&last.4) < 2.0 * norm(&first.4),
        "zero effective stiffness: ‖η̃‖ {} → {}",
        norm(&first.4),
        norm(&last.4)
    );
}

/// (M, C, g) from the model, with M including `armature`.
fn model_terms(
    model: &ArmModel,
    q: &[f64],
    qd: &[f64],
    armature: f64,
) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
    let mut data = ArmData::new(model);
    let mut m = arm::crba(model, &mut data, q).clone();
    for i in 0..N {
        m[(i, i)] += armature;
    }
    let c = arm::coriolis_matrix(model, &mut data, q, qd).clone();
    let g = arm::gravity(model, &mut data, q).clone();
    (m, c, g)
}

#[test]
fn effective_gains_of_table_3_2_are_reproduced_by_finite_differences() {
    let model = jaco();
    let q = [0.3, 2.8, 2.2, 0.7, -0.4, 0.9];
    let qd = [0.2, -0.3, 0.4, 0.5, -0.6, 0.7];
    let q_des = [0.25, 2.85, 2.1, 0.6, -0.3, 0.8];
    let qd_des = [0.1, -0.2, 0.3, 0.2, -0.1, 0.3];
    let qdd_des = [0.5, -0.4, 0.3, -0.2, 0.1, 0.6];
    let (m, c, g) = model_terms(&model, &q, &qd, ARMATURE);
    let omega = DMatrix::from_diagonal_element(N, N, 30.0);
    let h_diag = DMatrix::from_diagonal(&DVector::from_vec(vec![5.0, 5.0, 5.0, 2.0, 1.0, 0.5]));
    let k_diag =
        DMatrix::from_diagonal(&DVector::from_vec(vec![80.0, 90.0, 70.0, 20.0, 10.0, 5.0]));
    let d_pd = DMatrix::from_diagonal(&DVector::from_vec(vec![8.0, 9.0, 7.0, 2.0, 1.0, 0.3]));
    let base = GtcConfig {
        torque_limit: Some(vec![1e6; N]),
        ..GtcConfig::default()
    };
    let cases: Vec<(&str, GtcConfig, DMatrix<f64>, DMatrix<f64>)> = vec![
        (
            "PD+",
            GtcConfig {
                law: Law::PdPlus,
                pd_damping: Some(d_pd.diagonal().as_slice().to_vec()),
                stiffness: Some(StiffnessGain::Diagonal {
                    values: k_diag.diagonal().as_slice().to_vec(),
                }),
                ..base.clone()
            },
            -&k_diag,
            -&d_pd,
        ),
        (
            "SLC",
            base.slc(),
            -&c * &omega - &h_diag * &omega,
            -&m * &omega - &h_diag,
        ),
        (
            "GTC",
            GtcConfig {
                stiffness: Some(StiffnessGain::Diagonal {
                    values: k_diag.diagonal().as_slice().to_vec(),
                }),
                ..base.clone()
            },
            -&c * &omega - &h_diag * &omega - &k_diag,
            -&m * &omega - &h_diag,
        ),
        (
            "GTC, H = αM",
            GtcConfig {
                damping: DampingGain::Inertia { alpha: 30.0 },
                stiffness: Some(StiffnessGain::Diagonal {
                    values: k_diag.diagonal().as_slice().to_vec(),
                }),
                ..base.clone()
            },
            -&c * &omega - 30.0 * &m * &omega - &k_diag,
            -&m * &omega - 30.0 * &m,
        ),
    ];
    for (name, cfg, p_expected, d_expected) in cases {
        let gtc = Gtc::new(model.clone(), &cfg).unwrap();
        let mut ws = GtcWorkspace::new(&gtc);
        // τ minus the "+" part M η̈_des + C(η, η̇) η̇_des + g of (3.86).
        let mut feedback = |q_des: &[f64; N], qd_des: &[f64; N]| -> DVector<f64> {
            let s = gtc.step(
                &mut ws,
                &ArmState {
                    position: &q,
                    velocity: &qd,
                },
                &GtcDesired {
                    position: q_des,
                    velocity: qd_des,
                    acceleration: &qdd_des,
                    beta: 0.0,
                },
            );
            assert_eq!(s.outcome, GtcOutcome::Tracking);
            let plus =
                &m * DVector::from_row_slice(&qdd_des) + &c * DVector::from_row_slice(qd_des) + &g;
            DVector::from_row_slice(ws.torque()) - plus
        };
        let delta = 1e-6;
        let mut p = DMatrix::zeros(N, N);
        let mut d = DMatrix::zeros(N, N);
        for j in 0..N {
            // η̃_j ± δ: η_des_j ∓ δ with the state fixed.
            let (mut lo, mut hi) = (q_des, q_des);
            lo[j] += delta;
            hi[j] -= delta;
            p.set_column(
                j,
                &((feedback(&hi, &qd_des) - feedback(&lo, &qd_des)) / (2.0 * delta)),
            );
            // η̃̇_j ± δ: η̇_des_j ∓ δ with η̇ fixed.
            let (mut lo, mut hi) = (qd_des, qd_des);
            lo[j] += delta;
            hi[j] -= delta;
            d.set_column(
                j,
                &((feedback(&q_des, &hi) - feedback(&q_des, &lo)) / (2.0 * delta)),
            );
        }
        let dev_p = (&p - &p_expected).abs().max() / p_expected.abs().max();
        let dev_d = (&d - &d_expected).abs().max() / d_expected.abs().max();
        assert!(
            dev_p < 1e-7,
            "{name}: P-gain off by {dev_p}\n{p}\n{p_expected}"
        );
        assert!(
            dev_d < 1e-7,
            "{name}: D-gain off by {dev_d}\n{d}\n{d_expected}"
        );
    }
}

fn disturbance(t: f64) -> [f64; N] {
    // Exp. 3.10-like pulses on joints 1–3 (±2 N m, the Jaco2's scale of the
    // LWR's ±20 N m) between 1 and 3 s, plus a smooth push on the wrist.
    let pulse = if (1.0..3.0).contains(&t) { 2.0 } else { 0.0 };
    let sign = if t < 2.0 { 1.0 } else { -1.0 };
    [
        sign * pulse,
        -sign * pulse,
        sign * pulse,
        0.3 * (2.0 * t).sin(),
        0.2 * (3.0 * t).cos(),
        0.1 * t.sin(),
    ]
}

#[test]
fn closed_loop_is_passive_from_tau_ext_to_sigma() {
    // Remark 11: ∫₀ᵗ σᵀ τ_ext ds ≥ V(t) − V(0) at every sample, for V_GTC
    // with K_m = γ H Ω, γ = 1 and for V*_GTC (3.105) with γ = −0.5.
    for (gamma, star) in [(1.0, false), (0.0, false), (-0.5, true)] {
        let cfg = table_3_3(StiffnessGain::ScaledDamping { gamma });
        let gtc = Gtc::new(jaco(), &cfg).unwrap();
        let rows = run(
            &gtc,
            ARMATURE,
            Sinusoid { amplitude: 0.3 },
            OFFSET,
            4.0,
            false,
            no_beta,
            disturbance,
        );
        let storage = |r: &(f64, f64, Option<f64>, f64, [f64; N], [f64; N])| {
            if star {
                r.2.expect("V* with constant diagonal H")
            } else {
                r.1
            }
        };
        let v0 = storage(&rows[0]);
        let mut min_margin = f64::INFINITY;
        for r in &rows {
            let margin = r.3 - (storage(r) - v0);
            min_margin = min_margin.min(margin);
            assert!(margin >= -1e-9, "γ = {gamma}, t = {}: margin {margin}", r.0);
        }
        // The disturbance did inject energy (the test is not vacuous).
        let max_supply = rows.iter().map(|r| r.3.abs()).fold(0.0, f64::max);
        assert!(max_supply > 1e-3, "γ = {gamma}: supply {max_supply}");
        assert!(min_margin.is_finite());
    }
}

#[test]
fn omega_to_zero_is_pd_plus_and_k_zero_is_slotine_li() {
    let model = jaco();
    let q = [0.3, 2.8, 2.2, 0.7, -0.4, 0.9];
    let qd = [0.2, -0.3, 0.4, 0.5, -0.6, 0.7];
    let q_des = [0.25, 2.85, 2.1, 0.6, -0.3, 0.8];
    let qd_des = [0.1, -0.2, 0.3, 0.2, -0.1, 0.3];
    let qdd_des = [0.5, -0.4, 0.3, -0.2, 0.1, 0.6];
    let (m, c, g) = model_terms(&model, &q, &qd, 0.02);
    let v = |a: &[f64]| DVector::from_row_slice(a);
    let e = v(&q) - v(&q_des);
    let ed = v(&qd) - v(&qd_des);
    let k = vec![80.0, 90.0, 70.0, 20.0, 10.0, 5.0];
    let h = vec![5.0, 5.0, 5.0, 2.0, 1.0, 0.5];
    let torque = |cfg: &GtcConfig| {
        let gtc = Gtc::new(model.clone(), cfg).unwrap();
        let mut ws = GtcWorkspace::new(&gtc);
        gtc.step(
            &mut ws,
            &ArmState {
                position: &q,
                velocity: &qd,
            },
            &GtcDesired {
                position: &q_des,
                velocity: &qd_des,
                acceleration: &qdd_des,
                beta: 0.0,
            },
        );
        v(ws.torque())
    };
    let base = GtcConfig {
        torque_limit: Some(vec![1e6; N]),
        armature: vec![0.02; N],
        ..GtcConfig::default()
    };
    // PD+ (3.86), written out independently.
    let kk = DMatrix::from_diagonal(&v(&k));
    let hh = DMatrix::from_diagonal(&v(&h));
    let pd_plus = &m * v(&qdd_des) + &c * v(&qd_des) + &g - &kk * &e - &hh * &ed;
    let pd_cfg = GtcConfig {
        law: Law::PdPlus,
        pd_damping: Some(h.clone()),
        stiffness: Some(StiffnessGain::Diagonal { values: k.clone() }),
        ..base.clone()
    };
    let dev = (torque(&pd_cfg) - &pd_plus).abs().max();
    assert!(dev < 1e-10, "law = pd_plus vs (3.86): {dev}");
    // The GTC with Ω → 0 tends to it.
    for w in [1e-3, 1e-6] {
        let gtc_cfg = GtcConfig {
            omega: vec![w; N],
            damping: DampingGain::Diagonal { values: h.clone() },
            stiffness: Some(StiffnessGain::Diagonal { values: k.clone() }),
            ..base.clone()
        };
        let dev = (torque(&gtc_cfg) - &pd_plus).abs().max();
        assert!(dev < 100.0 * w, "Ω = {w}: GTC − PD+ = {dev}");
    }
    // SLC (3.89)–(3.91), written out independently.
    let omega = 30.0;
    let qd_ref = v(&qd_des) - omega * &e;
    let qdd_ref = v(&qdd_des) - omega * &ed;
    let sigma = &ed + omega * &e;
    let slc = &m * qdd_ref + &c * qd_ref + &g - &hh * sigma;
    let slc_cfg = GtcConfig {
        damping: DampingGain::Diagonal { values: h.clone() },
        ..base.slc()
    };
    let dev = (torque(&slc_cfg) - &slc).abs().max();
    assert!(dev < 1e-10, "law = slc vs (3.89): {dev}");
    let gtc_k0 = GtcConfig {
        damping: DampingGain::Diagonal { values: h.clone() },
        stiffness: Some(StiffnessGain::Diagonal {
            values: vec![0.0; N],
        }),
        ..base.clone()
    };
    assert_eq!(
        torque(&gtc_k0),
        torque(&slc_cfg),
        "GTC with K = 0 is the SLC"
    );
}

#[test]
fn momentum_observer_converges_to_a_constant_external_torque_within_5_percent_in_0_2_s() {
    // Regulation as in Exp. 3.11 with the Jaco2 gains; τ_ext from t = 0.5 s.
    let armature = ARMATURE;
    let cfg = GtcConfig {
        armature: vec![armature; N],
        ..table_3_3(StiffnessGain::ScaledDamping { gamma: 0.0 })
    };
    let gtc = Gtc::new(jaco(), &cfg).unwrap();
    let mut ws = GtcWorkspace::new(&gtc);
    let observer =
        MomentumObserver::new(jaco(), EXP_3_11_OBSERVER_GAIN, DT, &[armature; N]).unwrap();
    let mut ows = ObserverWorkspace::new(&observer);
    let mut plant = Plant::new(armature);
    let applied = [2.0, -3.0, 1.5, 0.5, -0.3, 0.2];
    let start = 0.5;
    let hold: [f64; N] = Sinusoid::CENTER;
    let mut q = hold;
    let mut qd = [0.0; N];
    q[1] += 0.05;
    qd[0] = 0.2;
    let still = [[0.0; N]; 2];
    let mut supply = 0.0;
    let mut checked = 0;
    for k in 0..1500 {
        let t = k as f64 * DT;
        gtc.step(
            &mut ws,
            &ArmState {
                position: &q,
                velocity: &qd,
            },
            &GtcDesired {
                position: &hold,
                velocity: &still[0],
                acceleration: &still[1],
                beta: 0.0,
            },
        );
        let tau: [f64; N] = std::array::from_fn(|i| ws.torque()[i]);
        let r = observer.step(&mut ows, &q, &qd, &tau).to_vec();
        let ext = if t >= start { applied } else { [0.0; N] };
        let err: Vec<f64> = (0..N).map(|i| r[i] - ext[i]).collect();
        if t < start {
            assert!(norm(&r) < 0.01 * norm(&applied), "t = {t}: r = {r:?}");
        }
        if t >= start + 0.2 {
            assert!(
                norm(&err) <= 0.05 * norm(&applied),
                "t = {t}: r = {r:?}, applied {applied:?}"
            );
            checked += 1;
        }
        let total: [f64; N] = std::array::from_fn(|i| tau[i] + ext[i]);
        rk4(
            &mut plant,
            t,
            &mut q,
            &mut qd,
            &mut supply,
            true,
            |_, _, _| (total, 0.0),
        );
    }
    assert!(checked > 700);
}

#[test]
fn bad_desired_samples_hold_with_gravity_compensation_and_are_counted() {
    let model = jaco();
    let gtc = Gtc::new(model.clone(), &GtcConfig::default()).unwrap();
    let mut ws = GtcWorkspace::new(&gtc);
    let q = [0.3, 2.8, 2.2, 0.7, -0.4, 0.9];
    let qd = [0.2, -0.3, 0.4, 0.5, -0.6, 0.7];
    let good = [[0.3, 2.8, 2.2, 0.7, -0.4, 0.9], [0.0; N], [0.0; N]];
    let (m, _, g) = model_terms(&model, &q, &qd, ARMATURE);
    let hh = DMatrix::from_diagonal(&DVector::from_vec(vec![5.0, 5.0, 5.0, 2.0, 1.0, 0.5]));
    let hold = &g - (&m * 30.0 + &hh) * DVector::from_row_slice(&qd);
    let mut counters = GtcFaultCounters::default();
    let mut cases: Vec<([[f64; N]; 3], GtcFault)> = Vec::new();
    for (which, joint) in [(0, 2), (1, 4), (2, 0)] {
        let mut s = good;
        s[which][joint] = f64::NAN;
        cases.push((s, GtcFault::NonFiniteDesired { joint }));
    }
    let mut s = good;
    s[0][1] = 0.5; // below joint 2's 50° (Table 2.2)
    cases.push((s, GtcFault::DesiredBeyondPositionLimit { joint: 1 }));
    let mut s = good;
    s[0][2] = 6.2; // above joint 3's 341°
    cases.push((s, GtcFault::DesiredBeyondPositionLimit { joint: 2 }));
    let mut s = good;
    s[1][3] = 2.5; // beyond joint 4's 108 °/s
    cases.push((s, GtcFault::DesiredBeyondVelocityLimit { joint: 3 }));
    let mut s = good;
    s[2][5] = f64::INFINITY;
    cases.push((s, GtcFault::NonFiniteDesired { joint: 5 }));
    for (s, fault) in &cases {
        let step = gtc.step(
            &mut ws,
            &ArmState {
                position: &q,
                velocity: &qd,
            },
            &desired(s, 0.0),
        );
        assert_eq!(step.outcome, GtcOutcome::Hold(*fault));
        assert!(step.storage.is_none());
        counters.record(&step.outcome);
        let dev = (DVector::from_row_slice(ws.torque()) - &hold).abs().max();
        assert!(dev < 1e-10, "{fault:?}: hold torque off by {dev}");
    }
    // At rest the hold torque is exactly the gravity torque.
    let step = gtc.step(
        &mut ws,
        &ArmState {
            position: &q,
            velocity: &[0.0; N],
        },
        &desired(&cases[0].0, 0.0),
    );
    assert!(matches!(step.outcome, GtcOutcome::Hold(_)));
    assert!((DVector::from_row_slice(ws.torque()) - &g).abs().max() < 1e-12);
    counters.record(&step.outcome);
    // A good sample tracks and is not counted; a NaN measurement gives zero torque.
    let step = gtc.step(
        &mut ws,
        &ArmState {
            position: &q,
            velocity: &qd,
        },
        &desired(&good, 0.0),
    );
    assert_eq!(step.outcome, GtcOutcome::Tracking);
    counters.record(&step.outcome);
    let mut bad_q = q;
    bad_q[3] = f64::NAN;
    let step = gtc.step(
        &mut ws,
        &ArmState {
            position: &bad_q,
            velocity: &qd,
        },
        &desired(&good, 0.0),
    );
    assert_eq!(
        step.outcome,
        GtcOutcome::ZeroTorque(GtcFault::NonFiniteState { joint: 3 })
    );
    assert_eq!(ws.torque(), &[0.0; N]);
    counters.record(&step.outcome);
    assert_eq!(counters.non_finite_desired, 5);
    assert_eq!(counters.desired_beyond_position_limit, 2);
    assert_eq!(counters.desired_beyond_velocity_limit, 1);
    assert_eq!(counters.non_finite_state, 1);
    assert_eq!(counters.faults(), 9);
}

#[test]
fn a_trajectory_that_turns_nan_brings_the_arm_to_rest_without_falling() {
    let armature = ARMATURE;
    let cfg = GtcConfig {
        armature: vec![armature; N],
        ..GtcConfig::default()
    };
    let gtc = Gtc::new(jaco(), &cfg).unwrap();
    let mut ws = GtcWorkspace::new(&gtc);
    let mut plant = Plant::new(armature);
    let traj = Sinusoid { amplitude: 0.3 };
    let s0 = traj.sample(0.0);
    let (mut q, mut qd) = (s0[0], s0[1]);
    let mut counters = GtcFaultCounters::default();
    let mut supply = 0.0;
    let mut q_at_fault = q;
    for k in 0..3000 {
        let t = k as f64 * DT;
        let mut s = traj.sample(t);
        if t >= 1.0 {
            s[0][1] = f64::NAN;
        }
        if k == 1000 {
            q_at_fault = q;
        }
        let step = gtc.step(
            &mut ws,
            &ArmState {
                position: &q,
                velocity: &qd,
            },
            &desired(&s, 0.0),
        );
        counters.record(&step.outcome);
        let tau: [f64; N] = std::array::from_fn(|i| ws.torque()[i]);
        rk4(
            &mut plant,
            t,
            &mut q,
            &mut qd,
            &mut supply,
            true,
            |_, _, _| (tau, 0.0),
        );
    }
    assert_eq!(counters.non_finite_desired, 2000);
    assert!(norm(&qd) < 1e-3, "at rest: ‖η̇‖ = {}", norm(&qd));
    let drift: Vec<f64> = (0..N).map(|i| q[i] - q_at_fault[i]).collect();
    assert!(
        norm(&drift) < 0.1,
        "the arm stopped near where it was: {drift:?}"
    );
}

#[test]
fn configuration_is_read_from_toml_and_bad_values_are_refused_by_key() {
    let text = r#"
        law = "gtc"
        omega = [30, 30, 30, 30, 30, 30]
        armature = [0.02, 0.02, 0.02, 0.02, 0.02, 0.02]
        [damping]
        kind = "diagonal"
        values = [5, 5, 5, 2, 1, 0.5]
        [stiffness]
        kind = "effective"
        values = [0, 0, 0, 0, 0, 0]
    "#;
    let cfg: GtcConfig = toml::from_str(text).unwrap();
    assert!(Gtc::new(jaco(), &cfg).is_ok());
    // `law = "slc"` needs no stiffness; `law = "gtc"` must state one.
    let slc: GtcConfig = toml::from_str("law = \"slc\"\n").unwrap();
    assert!(slc.stiffness.is_none() && Gtc::new(jaco(), &slc).is_ok());
    let gtc: GtcConfig = toml::from_str("law = \"gtc\"\n").unwrap();
    assert_eq!(Gtc::new(jaco(), &gtc).unwrap_err().key, "stiffness");
    let unknown = "law = \"gtc\"\nomegaa = [1]\n";
    assert!(toml::from_str::<GtcConfig>(unknown).is_err());
    let unknown_law = "law = \"pid\"\n";
    assert!(toml::from_str::<GtcConfig>(unknown_law).is_err());
    let key = |cfg: GtcConfig| Gtc::new(jaco(), &cfg).unwrap_err().key;
    let d = GtcConfig::default();
    assert_eq!(
        key(GtcConfig {
            omega: vec![30.0; 5],
            ..d.clone()
        }),
        "omega"
    );
    assert_eq!(
        key(GtcConfig {
            stiffness: Some(StiffnessGain::ScaledDamping { gamma: -1.0 }),
            ..d.clone()
        }),
        "gamma"
    );
    assert_eq!(
        key(GtcConfig {
            law: Law::PdPlus,
            ..d.clone()
        }),
        "pd_damping"
    );
    assert_eq!(
        key(GtcConfig {
            law: Law::PdPlus,
            pd_damping: Some(vec![1.0; N]),
            ..d.clone()
        }),
        "stiffness"
    );
    assert_eq!(
        key(GtcConfig {
            law: Law::Slc,
            ..d.clone()
        }),
        "stiffness"
    );
    assert_eq!(
        key(GtcConfig {
            damping: DampingGain::Inertia { alpha: 0.0 },
            ..d.clone()
        }),
        "alpha"
    );
    assert_eq!(
        key(GtcConfig {
            torque_limit: Some(vec![29.0, 55.0, 29.0, 15.7, 15.7, -1.0]),
            ..d.clone()
        }),
        "torque_limit"
    );
    let err = Gtc::new(
        jaco(),
        &GtcConfig {
            omega: vec![30.0; 5],
            ..d
        },
    )
    .unwrap_err();
    assert!(err.to_string().contains("6 expected, got 5"), "{err}");
}

#[test]
fn default_torque_limits_are_table_2_2_and_torques_are_clipped() {
    let gtc = Gtc::new(jaco(), &GtcConfig::default()).unwrap();
    assert_eq!(
        gtc.torque_limit().as_slice(),
        &[29.0, 55.0, 29.0, 15.7, 15.7, 15.7]
    );
    let mut ws = GtcWorkspace::new(&gtc);
    let q = [0.3, 2.8, 2.2, 0.7, -0.4, 0.9];
    let far = [[1.3, 3.8, 3.2, 1.7, 0.6, 1.9], [0.0; N], [0.0; N]];
    let step = gtc.step(
        &mut ws,
        &ArmState {
            position: &q,
            velocity: &[0.0; N],
        },
        &desired(&far, 0.0),
    );
    assert_eq!(step.saturated_joints, N);
    for (t, l) in ws.torque().iter().zip(gtc.torque_limit().iter()) {
        assert_eq!(t.abs(), *l);
    }
}

/// Tip pose, twist and twist rate of the joint trajectory `s` (η, η̇, η̈).
fn tip_sample(model: &ArmModel, s: &[[f64; N]; 3]) -> TaskDesired {
    let mut data = ArmData::new(model);
    arm::frame_jacobian_time_variation(model, &mut data, &s[0], &s[1], model.tip);
    let pose = arm::frame_placement(model, &data, model.tip);
    let j = data.jacobian.clone();
    let bias = arm::frame_acceleration_bias(model, &mut data, &s[0], &s[1], model.tip);
    let twist = &j * DVector::from_row_slice(&s[1]);
    let acc = &j * DVector::from_row_slice(&s[2]);
    TaskDesired {
        position: pose.translation,
        rotation: pose.rotation,
        twist: Vector6::from_fn(|i, _| twist[i]),
        acceleration: Vector6::from_fn(|i, _| acc[i] + bias[i]),
    }
}

#[test]
fn task_space_gtc_tracks_the_tip_pose_of_a_joint_trajectory() {
    // Remark 14: the GTC in task space. The desired tip motion is the
    // forward kinematics of the sinusoid, so the arm can follow it exactly;
    // the plant starts off it by OFFSET.
    let model = jaco();
    let cfg = TaskSpaceGtcConfig::default();
    let gtc = TaskSpaceGtc::new(model.clone(), &cfg).unwrap();
    let mut ws = TaskSpaceWorkspace::new(&gtc);
    let mut plant = Plant::new(cfg.armature[0]);
    let traj = Sinusoid { amplitude: 0.2 };
    let s0 = traj.sample(0.0);
    let mut q: [f64; N] = std::array::from_fn(|i| s0[0][i] + 0.3 * OFFSET.0[i]);
    let mut qd: [f64; N] = std::array::from_fn(|i| s0[1][i] + 0.3 * OFFSET.1[i]);
    let mut supply = 0.0;
    let mut first = None;
    let mut v_max = 0.0f64;
    for k in 0..=3000 {
        let t = k as f64 * DT;
        let des = tip_sample(&model, &traj.sample(t));
        let step = gtc.step(&mut ws, &q, &qd, &des);
        assert_eq!(step.outcome, GtcOutcome::Tracking, "t = {t}");
        let v = step.storage.unwrap().v_gtc;
        let e = ws.task_error().norm();
        let v0 = *first.get_or_insert((e, v));
        v_max = v_max.max(v);
        if k == 3000 {
            let s = traj.sample(t);
            let dq: Vec<f64> = (0..N).map(|i| q[i] - s[0][i]).collect();
            // What remains is the 1 kHz zero-order hold of the feed-forward.
            assert!(e < 2e-3 * v0.0, "‖x̃(3 s)‖ = {e}, initial {}", v0.0);
            assert!(norm(&dq) < 1e-3, "joints back on the trajectory: {dq:?}");
            assert!(v < 1e-6 * v0.1, "V(3 s) = {v}, V(0) = {}", v0.1);
            break;
        }
        let tau = *ws.torque();
        rk4(
            &mut plant,
            t,
            &mut q,
            &mut qd,
            &mut supply,
            true,
            |_, _, _| (tau, 0.0),
        );
    }
    assert!(
        v_max <= first.unwrap().1 * 1.05,
        "V grew from {:?} to {v_max}",
        first
    );
    // A NaN in the desired pose holds with gravity compensation.
    let mut des = tip_sample(&model, &traj.sample(0.0));
    des.position[1] = f64::NAN;
    let step = gtc.step(&mut ws, &q, &[0.0; N], &des);
    assert_eq!(
        step.outcome,
        GtcOutcome::Hold(GtcFault::NonFiniteDesired { joint: 0 })
    );
    let (_, _, g) = model_terms(&model, &q, &[0.0; N], cfg.armature[0]);
    assert!((DVector::from_row_slice(ws.torque()) - g).abs().max() < 1e-12);
}
