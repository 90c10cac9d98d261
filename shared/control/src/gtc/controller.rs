//! Generalized robot tracking controller (GTC), Eq. (3.95):
//!
//! τ = M_m(η) η̈_ref + C_m(η, η̇) η̇_ref + g_m(η) − K_m η̃ − H_m(η) σ
//!
//! with the reference velocity η̇_ref = η̇_des − Ω_m η̃ (3.90), the sliding
//! variable σ = η̇ − η̇_ref = η̃̇ + Ω_m η̃ (3.91) and η̈_ref = η̈_des − Ω_m η̃̇.
//! M_m, C_m (Ṁ − 2C skew) and g_m come from the arm model in every step.
//! PD+ (3.86) is the same law with Ω_m = 0 and H_m = D_m; the SLC (3.89) is
//! the same law with K_m = 0.

use super::config::{DampingGain, GtcConfig, Law, StiffnessGain};
use super::outcome::{GtcFault, GtcOutcome};
use super::storage::{v_gtc, v_gtc_star, Storage};
use crate::parameter::{wrap_angle, InvalidParameter};
use etna_model::arm::{self, ArmData, ArmModel, JointKind};
use nalgebra::{DMatrix, DVector};

/// Measured arm state: η (rad) and η̇ (rad/s), one entry per joint.
#[derive(Debug, Clone, Copy)]
pub struct ArmState<'a> {
    pub position: &'a [f64],
    pub velocity: &'a [f64],
}

/// One sample of the desired trajectory: η_des, η̇_des, η̈_des and, for
/// H_m = (α + β(t)) M_m (3.114), β(t) ≥ 0 (ignored by the other choices).
#[derive(Debug, Clone, Copy)]
pub struct GtcDesired<'a> {
    pub position: &'a [f64],
    pub velocity: &'a [f64],
    pub acceleration: &'a [f64],
    pub beta: f64,
}

/// H_m, resolved from the configuration.
#[derive(Debug, Clone, PartialEq)]
enum Damping {
    Diagonal(DVector<f64>),
    Inertia { alpha: f64 },
    InertiaBoosted { alpha: f64 },
}

/// K_m, resolved from the configuration.
#[derive(Debug, Clone, PartialEq)]
enum Stiffness {
    Zero,
    Diagonal(DVector<f64>),
    ScaledDamping { gamma: f64 },
    Effective(DVector<f64>),
}

/// The controller's immutable model: the arm, its limits and the gains.
#[derive(Debug, Clone)]
pub struct Gtc {
    model: ArmModel,
    law: Law,
    /// Diagonal of Ω_m (zero for PD+).
    omega: DVector<f64>,
    damping: Damping,
    stiffness: Stiffness,
    torque_limit: DVector<f64>,
    armature: DVector<f64>,
    /// Revolute joints without position limits: η̃ is wrapped to (−π, π].
    continuous: Vec<bool>,
}

/// Preallocated workspace of [`Gtc::step`]: the arm algorithms' data and
/// every intermediate vector and matrix. Nothing is allocated per step.
#[derive(Debug, Clone)]
pub struct GtcWorkspace {
    data: ArmData,
    /// M_m(η) including the armature.
    m: DMatrix<f64>,
    h: DMatrix<f64>,
    k: DMatrix<f64>,
    /// η̃ = η − η_des.
    e: DVector<f64>,
    /// η̃̇ = η̇ − η̇_des.
    ed: DVector<f64>,
    qd_ref: DVector<f64>,
    qdd_ref: DVector<f64>,
    sigma: DVector<f64>,
    torque: DVector<f64>,
}

/// Result of one step; the torque is in the workspace ([`GtcWorkspace::torque`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GtcStep {
    pub outcome: GtcOutcome,
    /// V_GTC (3.98) and V*_GTC (3.105) of the tracking error; `None` when
    /// the step did not track.
    pub storage: Option<Storage>,
    /// Joints whose torque was clipped to the torque limit.
    pub saturated_joints: usize,
}

impl GtcWorkspace {
    /// Allocates every buffer for `gtc`'s arm.
    pub fn new(gtc: &Gtc) -> Self {
        let n = gtc.nq();
        Self {
            data: ArmData::new(&gtc.model),
            m: DMatrix::zeros(n, n),
            h: DMatrix::zeros(n, n),
            k: DMatrix::zeros(n, n),
            e: DVector::zeros(n),
            ed: DVector::zeros(n),
            qd_ref: DVector::zeros(n),
            qdd_ref: DVector::zeros(n),
            sigma: DVector::zeros(n),
            torque: DVector::zeros(n),
        }
    }

    /// Commanded joint torques of the last step, N m (within the limits).
    pub fn torque(&self) -> &[f64] {
        self.torque.as_slice()
    }

    /// σ of the last tracking step, Eq. (3.91).
    pub fn sigma(&self) -> &[f64] {
        self.sigma.as_slice()
    }

    /// η̃ of the last tracking step.
    pub fn position_error(&self) -> &[f64] {
        self.e.as_slice()
    }

    /// M_m(η) of the last step (with armature).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.m
    }

    /// H_m of the last step.
    pub fn damping_matrix(&self) -> &DMatrix<f64> {
        &self.h
    }

    /// K_m of the last step.
    pub fn stiffness_matrix(&self) -> &DMatrix<f64> {
        &self.k
    }
}

impl Gtc {
    /// Builds the controller for `model` (e.g. the Jaco2 from
    /// `config/robots/j2n6s300.urdf`); refuses an invalid configuration.
    pub fn new(model: ArmModel, config: &GtcConfig) -> Result<Self, InvalidParameter> {
        let n = model.nq();
        config.validate(n)?;
        let vec = |v: &[f64]| DVector::from_column_slice(v);
        let (omega, damping) = match config.law {
            Law::PdPlus => (
                DVector::zeros(n),
                Damping::Diagonal(vec(config.pd_damping.as_deref().unwrap_or(&[]))),
            ),
            Law::Gtc | Law::Slc => (
                vec(&config.omega),
                match &config.damping {
                    DampingGain::Diagonal { values } => Damping::Diagonal(vec(values)),
                    DampingGain::Inertia { alpha } => Damping::Inertia { alpha: *alpha },
                    DampingGain::InertiaBoosted { alpha } => {
                        Damping::InertiaBoosted { alpha: *alpha }
                    }
                },
            ),
        };
        let stiffness = match &config.stiffness {
            None => Stiffness::Zero,
            Some(StiffnessGain::Diagonal { values }) => Stiffness::Diagonal(vec(values)),
            Some(StiffnessGain::ScaledDamping { gamma }) => {
                Stiffness::ScaledDamping { gamma: *gamma }
            }
            Some(StiffnessGain::Effective { values }) => Stiffness::Effective(vec(values)),
        };
        let torque_limit = match &config.torque_limit {
            Some(l) => vec(l),
            None => DVector::from_iterator(n, model.joints.iter().map(|j| j.limits.effort)),
        };
        if let Some(i) = torque_limit.iter().position(|l| l.is_nan() || *l <= 0.0) {
            return Err(InvalidParameter::new(
                "torque_limit",
                format!(
                    "joint {} ({}) has no positive effort limit in the model: give torque_limit",
                    i + 1,
                    model.joints[i].name
                ),
            ));
        }
        let continuous = model
            .joints
            .iter()
            .map(|j| {
                j.kind == JointKind::Revolute
                    && j.limits.lower == f64::NEG_INFINITY
                    && j.limits.upper == f64::INFINITY
            })
            .collect();
        Ok(Self {
            law: config.law,
            omega,
            damping,
            stiffness,
            torque_limit,
            armature: vec(&config.armature),
            continuous,
            model,
        })
    }

    /// Number of joints.
    pub fn nq(&self) -> usize {
        self.model.nq()
    }

    /// The arm model.
    pub fn model(&self) -> &ArmModel {
        &self.model
    }

    /// The law that runs.
    pub fn law(&self) -> Law {
        self.law
    }

    /// Diagonal of Ω_m (zero for PD+).
    pub fn omega(&self) -> &DVector<f64> {
        &self.omega
    }

    /// Torque limits, N m.
    pub fn torque_limit(&self) -> &DVector<f64> {
        &self.torque_limit
    }

    /// The first fault of a desired sample, if any.
    pub fn desired_fault(&self, des: &GtcDesired) -> Option<GtcFault> {
        for i in 0..self.nq() {
            let (q, qd, qdd) = (des.position[i], des.velocity[i], des.acceleration[i]);
            if !(q.is_finite() && qd.is_finite() && qdd.is_finite()) {
                return Some(GtcFault::NonFiniteDesired { joint: i });
            }
            let lim = &self.model.joints[i].limits;
            if q < lim.lower || q > lim.upper {
                return Some(GtcFault::DesiredBeyondPositionLimit { joint: i });
            }
            if qd.abs() > lim.velocity {
                return Some(GtcFault::DesiredBeyondVelocityLimit { joint: i });
            }
        }
        if matches!(self.damping, Damping::InertiaBoosted { .. })
            && !(des.beta.is_finite() && des.beta >= 0.0)
        {
            return Some(GtcFault::InvalidBeta);
        }
        None
    }

    /// M_m(η) (with armature) into `ws.m`, then H_m into `ws.h`.
    fn mass_and_damping(&self, ws: &mut GtcWorkspace, q: &[f64], beta: f64) {
        arm::crba(&self.model, &mut ws.data, q);
        ws.m.copy_from(&ws.data.mass_matrix);
        for i in 0..self.nq() {
            ws.m[(i, i)] += self.armature[i];
        }
        match &self.damping {
            Damping::Diagonal(d) => {
                ws.h.fill(0.0);
                ws.h.set_diagonal(d);
            }
            Damping::Inertia { alpha } => {
                ws.h.copy_from(&ws.m);
                ws.h *= *alpha;
            }
            Damping::InertiaBoosted { alpha } => {
                ws.h.copy_from(&ws.m);
                ws.h *= *alpha + beta;
            }
        }
    }

    /// K_m into `ws.k` (after H_m).
    fn stiffness_matrix(&self, ws: &mut GtcWorkspace) {
        let n = self.nq();
        match &self.stiffness {
            Stiffness::Zero => ws.k.fill(0.0),
            Stiffness::Diagonal(k) => {
                ws.k.fill(0.0);
                ws.k.set_diagonal(k);
            }
            Stiffness::ScaledDamping { gamma } => {
                for i in 0..n {
                    for j in 0..n {
                        ws.k[(i, j)] = gamma * ws.h[(i, j)] * self.omega[j];
                    }
                }
            }
            Stiffness::Effective(k_eff) => {
                for i in 0..n {
                    for j in 0..n {
                        ws.k[(i, j)] = -ws.h[(i, j)] * self.omega[j];
                    }
                    ws.k[(i, i)] += k_eff[i];
                }
            }
        }
    }

    /// Clips `ws.torque` to the limits; returns the number of clipped joints.
    fn clip(&self, ws: &mut GtcWorkspace) -> usize {
        let mut clipped = 0;
        for i in 0..self.nq() {
            let l = self.torque_limit[i];
            if ws.torque[i].abs() > l {
                clipped += 1;
            }
            ws.torque[i] = ws.torque[i].clamp(-l, l);
        }
        clipped
    }

    /// One control step, Eq. (3.95) (or 3.86 / 3.89 by [`Law`]): the torque
    /// goes to `ws.torque()`. A desired sample with a NaN, beyond the model's
    /// position or velocity limits, or with an invalid β(t) gives the hold
    /// torque of [`GtcOutcome::Hold`]; a non-finite measurement gives zero
    /// torque. Panics if a slice length differs from the model's joints.
    pub fn step(&self, ws: &mut GtcWorkspace, state: &ArmState, des: &GtcDesired) -> GtcStep {
        let n = self.nq();
        for (what, v) in [
            ("η", state.position),
            ("η̇", state.velocity),
            ("η_des", des.position),
            ("η̇_des", des.velocity),
            ("η̈_des", des.acceleration),
        ] {
            assert_eq!(
                v.len(),
                n,
                "{what} has {} entries, the arm {n} joints",
                v.len()
            );
        }
        let (q, qd) = (state.position, state.velocity);
        if let Some(i) = (0..n).find(|&i| !(q[i].is_finite() && qd[i].is_finite())) {
            ws.torque.fill(0.0);
            return GtcStep {
                outcome: GtcOutcome::ZeroTorque(GtcFault::NonFiniteState { joint: i }),
                storage: None,
                saturated_joints: 0,
            };
        }
        if let Some(fault) = self.desired_fault(des) {
            // Hold: η_des = η, η̇_des = η̈_des = 0, K_m = 0:
            // τ = g − M Ω η̇ − H η̇ (η̇_ref = 0, η̈_ref = −Ω η̇, σ = η̇).
            self.mass_and_damping(ws, q, 0.0);
            arm::gravity(&self.model, &mut ws.data, q);
            for i in 0..n {
                let mut t = ws.data.gravity[i];
                for (j, v) in qd.iter().enumerate() {
                    t -= (ws.m[(i, j)] * self.omega[j] + ws.h[(i, j)]) * v;
                }
                ws.torque[i] = t;
            }
            let saturated_joints = self.clip(ws);
            return GtcStep {
                outcome: GtcOutcome::Hold(fault),
                storage: None,
                saturated_joints,
            };
        }
        for i in 0..n {
            let raw = q[i] - des.position[i];
            let e = if self.continuous[i] {
                wrap_angle(raw)
            } else {
                raw
            };
            let ed = qd[i] - des.velocity[i];
            let w = self.omega[i];
            ws.e[i] = e;
            ws.ed[i] = ed;
            ws.qd_ref[i] = des.velocity[i] - w * e; // (3.90)
            ws.qdd_ref[i] = des.acceleration[i] - w * ed;
            ws.sigma[i] = ed + w * e; // (3.91)
        }
        self.mass_and_damping(ws, q, des.beta);
        self.stiffness_matrix(ws);
        arm::coriolis_matrix(&self.model, &mut ws.data, q, qd);
        arm::gravity(&self.model, &mut ws.data, q);
        let c = &ws.data.coriolis_matrix;
        for i in 0..n {
            let mut t = ws.data.gravity[i];
            for j in 0..n {
                t += ws.m[(i, j)] * ws.qdd_ref[j] + c[(i, j)] * ws.qd_ref[j]
                    - ws.k[(i, j)] * ws.e[j]
                    - ws.h[(i, j)] * ws.sigma[j];
            }
            ws.torque[i] = t;
        }
        let v = v_gtc(&ws.m, &ws.k, &ws.sigma, &ws.e);
        let v_star = match &self.damping {
            Damping::Diagonal(h) => {
                Some(v_gtc_star(&ws.m, &ws.k, h, &self.omega, &ws.sigma, &ws.e))
            }
            _ => None,
        };
        let saturated_joints = self.clip(ws);
        GtcStep {
            outcome: GtcOutcome::Tracking,
            storage: Some(Storage {
                v_gtc: v,
                v_gtc_star: v_star,
            }),
            saturated_joints,
        }
    }
}
