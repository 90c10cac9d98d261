//! Momentum-based external-torque observer (De Luca et al. 2006, Haddadin
//! et al. 2017), as used in Exp. 3.11 with the gain K_O = 25 1/s:
//!
//! r = K_O (M_m(η) η̇ − ∫₀ᵗ (τ + C_mᵀ(η, η̇) η̇ − g_m(η) + r) ds − p₀),
//!
//! where p = M_m η̇ is the generalized momentum and p₀ its value at the
//! start. Because ṗ = τ + τ_ext + C_mᵀ η̇ − g_m along (2.25) (Ṁ = C + Cᵀ),
//! the estimate follows ṙ = K_O (τ_ext − r): a first-order filter of the
//! external torque with time constant 1/K_O. The integral is advanced by
//! forward Euler with the torque applied over the next period.

use crate::parameter::{positive, InvalidParameter};
use etna_model::arm::{self, ArmData, ArmModel};
use nalgebra::DVector;

/// Gain K_O of Exp. 3.11, 1/s.
pub const EXP_3_11_OBSERVER_GAIN: f64 = 25.0;

/// The observer's immutable model.
#[derive(Debug, Clone)]
pub struct MomentumObserver {
    model: ArmModel,
    gain: f64,
    dt: f64,
    armature: DVector<f64>,
}

/// The observer's state and preallocated buffers.
#[derive(Debug, Clone)]
pub struct ObserverWorkspace {
    data: ArmData,
    started: bool,
    p0: DVector<f64>,
    integral: DVector<f64>,
    estimate: DVector<f64>,
    momentum: DVector<f64>,
}

impl ObserverWorkspace {
    /// Allocates every buffer for `observer`'s arm.
    pub fn new(observer: &MomentumObserver) -> Self {
        let n = observer.model.nq();
        Self {
            data: ArmData::new(&observer.model),
            started: false,
            p0: DVector::zeros(n),
            integral: DVector::zeros(n),
            estimate: DVector::zeros(n),
            momentum: DVector::zeros(n),
        }
    }

    /// The estimate r of τ_ext after the last step, N m.
    pub fn estimate(&self) -> &[f64] {
        self.estimate.as_slice()
    }

    /// Forgets the history: the next step starts again with r = 0.
    pub fn reset(&mut self) {
        self.started = false;
        self.estimate.fill(0.0);
        self.integral.fill(0.0);
    }
}

impl MomentumObserver {
    /// An observer with gain K_O (1/s) sampled every `dt` s; `armature`
    /// (kg m² per joint) is added to the diagonal of M_m like the controller's.
    pub fn new(
        model: ArmModel,
        gain: f64,
        dt: f64,
        armature: &[f64],
    ) -> Result<Self, InvalidParameter> {
        positive("observer_gain", gain)?;
        positive("dt", dt)?;
        if gain * dt >= 1.0 {
            return Err(InvalidParameter::new(
                "observer_gain",
                format!(
                    "K_O dt must be < 1 for the discrete observer to converge, got {}",
                    gain * dt
                ),
            ));
        }
        if armature.len() != model.nq() {
            return Err(InvalidParameter::new(
                "armature",
                format!("needs {} values, got {}", model.nq(), armature.len()),
            ));
        }
        Ok(Self {
            armature: DVector::from_column_slice(armature),
            model,
            gain,
            dt,
        })
    }

    /// The gain K_O, 1/s.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// One sample: the measured η, η̇ and the torque τ commanded for the
    /// coming period. Returns the estimate r at this sample. The first call
    /// records p₀ = M_m η̇ and returns r = 0. Non-finite inputs leave the
    /// state unchanged and return the previous estimate.
    pub fn step<'w>(
        &self,
        ws: &'w mut ObserverWorkspace,
        q: &[f64],
        qd: &[f64],
        tau: &[f64],
    ) -> &'w [f64] {
        let n = self.model.nq();
        assert!(q.len() == n && qd.len() == n && tau.len() == n);
        if !(q.iter().chain(qd).chain(tau).all(|x| x.is_finite())) {
            return ws.estimate.as_slice();
        }
        arm::crba(&self.model, &mut ws.data, q);
        for i in 0..n {
            let mut p = self.armature[i] * qd[i];
            for (j, v) in qd.iter().enumerate() {
                p += ws.data.mass_matrix[(i, j)] * v;
            }
            ws.momentum[i] = p;
        }
        if !ws.started {
            ws.p0.copy_from(&ws.momentum);
            ws.integral.fill(0.0);
            ws.started = true;
        }
        for i in 0..n {
            ws.estimate[i] = self.gain * (ws.momentum[i] - ws.integral[i] - ws.p0[i]);
        }
        arm::coriolis_matrix(&self.model, &mut ws.data, q, qd);
        arm::gravity(&self.model, &mut ws.data, q);
        for (i, t) in tau.iter().enumerate() {
            // (Cᵀ η̇)_i = Σ_j C_ji η̇_j.
            let mut ct_qd = 0.0;
            for (j, v) in qd.iter().enumerate() {
                ct_qd += ws.data.coriolis_matrix[(j, i)] * v;
            }
            ws.integral[i] += self.dt * (t + ct_qd - ws.data.gravity[i] + ws.estimate[i]);
        }
        ws.estimate.as_slice()
    }
}
