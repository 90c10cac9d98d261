//! The GTC in task space (Remark 14, [Lak+24]) for a non-redundant 6-DOF
//! arm: the end-effector error x̃ = (p − p_des, log(R R_desᵀ)) (world-aligned,
//! J the frame Jacobian of the tip), the task-space reference velocity
//! ẋ_ref = ẋ_des − Ω_x x̃ and sliding variable σ_x = J η̇ − ẋ_ref, mapped to
//! the joints by η̇_ref = J⁻¹ ẋ_ref and η̈_ref = J⁻¹ (ẍ_ref − J̇ η̇_ref) with
//! ẍ_ref = ẍ_des − Ω_x (J η̇ − ẋ_des):
//!
//! τ = M_m η̈_ref + C_m η̇_ref + g_m − Jᵀ (K_x x̃ + H_x σ_x).
//!
//! With σ = η̇ − η̇_ref = J⁻¹ σ_x the closed loop is
//! M_m σ̇ + (C_m + Jᵀ H_x J) σ + Jᵀ K_x x̃ = τ_ext, the task-space image of
//! (3.96), with the storage function ½ σᵀ M_m σ + ½ x̃ᵀ K_x x̃ (3.98). For
//! the position part the error rate is exactly the twist error; for the
//! orientation part it is so to first order in the rotation error.

use super::outcome::{GtcFault, GtcOutcome};
use super::storage::Storage;
use crate::parameter::{non_negative, positive, InvalidParameter};
use etna_model::arm::{self, ArmData, ArmModel};
use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};
use serde::Deserialize;

/// Gains of the task-space GTC: (x, y, z, roll, pitch, yaw) diagonals.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskSpaceGtcConfig {
    /// Ω_x, 1/s.
    pub omega: [f64; 6],
    /// H_x: N s/m (translation), N m s/rad (rotation).
    pub damping: [f64; 6],
    /// K_x ≥ 0: N/m, N m/rad.
    pub stiffness: [f64; 6],
    /// Reflected rotor inertia on the diagonal of M_m, kg m² per joint.
    pub armature: [f64; 6],
    /// |J| below this refuses to invert J (near a singularity): hold.
    pub min_abs_determinant: f64,
}

impl Default for TaskSpaceGtcConfig {
    fn default() -> Self {
        Self {
            omega: [10.0; 6],
            damping: [30.0, 30.0, 30.0, 1.0, 1.0, 1.0],
            stiffness: [300.0, 300.0, 300.0, 10.0, 10.0, 10.0],
            armature: [0.02; 6],
            min_abs_determinant: 1e-4,
        }
    }
}

/// One desired tip sample: position (m), rotation, twist (ṗ, ω) and its
/// rate, world-aligned.
#[derive(Debug, Clone, Copy)]
pub struct TaskDesired {
    pub position: Vector3<f64>,
    pub rotation: Matrix3<f64>,
    pub twist: Vector6<f64>,
    pub acceleration: Vector6<f64>,
}

/// The task-space controller's immutable model (a 6-joint arm).
#[derive(Debug, Clone)]
pub struct TaskSpaceGtc {
    model: ArmModel,
    config: TaskSpaceGtcConfig,
    torque_limit: Vector6<f64>,
}

/// Preallocated workspace of [`TaskSpaceGtc::step`].
#[derive(Debug, Clone)]
pub struct TaskSpaceWorkspace {
    data: ArmData,
    torque: [f64; 6],
    error: Vector6<f64>,
}

impl TaskSpaceWorkspace {
    pub fn new(gtc: &TaskSpaceGtc) -> Self {
        Self {
            data: ArmData::new(&gtc.model),
            torque: [0.0; 6],
            error: Vector6::zeros(),
        }
    }

    /// Commanded joint torques of the last step, N m.
    pub fn torque(&self) -> &[f64; 6] {
        &self.torque
    }

    /// x̃ of the last tracking step (position m, rotation vector rad).
    pub fn task_error(&self) -> &Vector6<f64> {
        &self.error
    }
}

/// Result of one task-space step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskSpaceStep {
    pub outcome: GtcOutcome,
    /// ½ σᵀ M σ + ½ x̃ᵀ K_x x̃ (V*_GTC is not defined here: `None`).
    pub storage: Option<Storage>,
    pub saturated_joints: usize,
}

/// World-frame rotation vector of R R_desᵀ.
fn rotation_error(r: &Matrix3<f64>, r_des: &Matrix3<f64>) -> Vector3<f64> {
    Rotation3::from_matrix_unchecked(r * r_des.transpose()).scaled_axis()
}

impl TaskSpaceGtc {
    /// Builds the controller; the arm must have 6 joints (J square).
    pub fn new(model: ArmModel, config: &TaskSpaceGtcConfig) -> Result<Self, InvalidParameter> {
        if model.nq() != 6 {
            return Err(InvalidParameter::new(
                "arm",
                format!(
                    "the task-space GTC needs a 6-joint arm, this one has {}",
                    model.nq()
                ),
            ));
        }
        for i in 0..6 {
            positive("omega", config.omega[i])?;
            positive("damping", config.damping[i])?;
            non_negative("stiffness", config.stiffness[i])?;
            non_negative("armature", config.armature[i])?;
        }
        positive("min_abs_determinant", config.min_abs_determinant)?;
        let torque_limit = Vector6::from_fn(|i, _| model.joints[i].limits.effort);
        Ok(Self {
            model,
            config: config.clone(),
            torque_limit,
        })
    }

    /// The arm model.
    pub fn model(&self) -> &ArmModel {
        &self.model
    }

    fn mass_matrix(&self, ws: &mut TaskSpaceWorkspace, q: &[f64]) -> Matrix6<f64> {
        arm::crba(&self.model, &mut ws.data, q);
        let mut m = Matrix6::from_fn(|i, j| ws.data.mass_matrix[(i, j)]);
        for i in 0..6 {
            m[(i, i)] += self.config.armature[i];
        }
        m
    }

    /// Hold with gravity compensation: τ = g − M Ω η̇ (η̇ braked at the rate Ω_x).
    fn hold(
        &self,
        ws: &mut TaskSpaceWorkspace,
        q: &[f64],
        qd: &[f64],
        fault: GtcFault,
    ) -> TaskSpaceStep {
        let m = self.mass_matrix(ws, q);
        arm::gravity(&self.model, &mut ws.data, q);
        let g = Vector6::from_fn(|i, _| ws.data.gravity[i]);
        let qd = Vector6::from_column_slice(qd);
        let brake = m * qd * self.config.omega[0];
        for i in 0..6 {
            ws.torque[i] = g[i] - brake[i];
        }
        let saturated_joints = self.clip(ws);
        TaskSpaceStep {
            outcome: GtcOutcome::Hold(fault),
            storage: None,
            saturated_joints,
        }
    }

    fn clip(&self, ws: &mut TaskSpaceWorkspace) -> usize {
        let mut n = 0;
        for i in 0..6 {
            let l = self.torque_limit[i];
            if ws.torque[i].abs() > l {
                n += 1;
            }
            ws.torque[i] = ws.torque[i].clamp(-l, l);
        }
        n
    }

    /// One step; the torque goes to `ws.torque()`. A non-finite desired
    /// sample, or a J too close to singular, holds with gravity
    /// compensation ([`GtcFault::NonFiniteDesired`] with joint 0 /
    /// [`GtcFault::SingularJacobian`]).
    pub fn step(
        &self,
        ws: &mut TaskSpaceWorkspace,
        q: &[f64; 6],
        qd: &[f64; 6],
        des: &TaskDesired,
    ) -> TaskSpaceStep {
        if let Some(joint) = (0..6).find(|&i| !(q[i].is_finite() && qd[i].is_finite())) {
            ws.torque = [0.0; 6];
            return TaskSpaceStep {
                outcome: GtcOutcome::ZeroTorque(GtcFault::NonFiniteState { joint }),
                storage: None,
                saturated_joints: 0,
            };
        }
        let finite = des.position.iter().all(|x| x.is_finite())
            && des.rotation.iter().all(|x| x.is_finite())
            && des.twist.iter().all(|x| x.is_finite())
            && des.acceleration.iter().all(|x| x.is_finite());
        if !finite {
            return self.hold(ws, q, qd, GtcFault::NonFiniteDesired { joint: 0 });
        }
        let tip = self.model.tip;
        arm::frame_jacobian_time_variation(&self.model, &mut ws.data, q, qd, tip);
        let j = Matrix6::from_fn(|r, c| ws.data.jacobian[(r, c)]);
        let jd = Matrix6::from_fn(|r, c| ws.data.jacobian_dot[(r, c)]);
        let pose = arm::frame_placement(&self.model, &ws.data, tip);
        if j.determinant().abs() < self.config.min_abs_determinant {
            return self.hold(ws, q, qd, GtcFault::SingularJacobian);
        }
        let lu = j.lu();
        let qd_v = Vector6::from_column_slice(qd);
        let mut e = Vector6::zeros();
        e.fixed_rows_mut::<3>(0)
            .copy_from(&(pose.translation - des.position));
        e.fixed_rows_mut::<3>(3)
            .copy_from(&rotation_error(&pose.rotation, &des.rotation));
        let omega = Vector6::from_column_slice(&self.config.omega);
        let h = Vector6::from_column_slice(&self.config.damping);
        let k = Vector6::from_column_slice(&self.config.stiffness);
        let xd = j * qd_v;
        let xd_ref = des.twist - omega.component_mul(&e);
        let xdd_ref = des.acceleration - omega.component_mul(&(xd - des.twist));
        let sigma_x = xd - xd_ref;
        let Some(qd_ref) = lu.solve(&xd_ref) else {
            return self.hold(ws, q, qd, GtcFault::SingularJacobian);
        };
        let Some(qdd_ref) = lu.solve(&(xdd_ref - jd * qd_ref)) else {
            return self.hold(ws, q, qd, GtcFault::SingularJacobian);
        };
        let m = self.mass_matrix(ws, q);
        arm::coriolis_matrix(&self.model, &mut ws.data, q, qd);
        let c = Matrix6::from_fn(|r, cc| ws.data.coriolis_matrix[(r, cc)]);
        arm::gravity(&self.model, &mut ws.data, q);
        let g6 = Vector6::from_fn(|i, _| ws.data.gravity[i]);
        let wrench = k.component_mul(&e) + h.component_mul(&sigma_x);
        let tau = m * qdd_ref + c * qd_ref + g6 - j.transpose() * wrench;
        let sigma = qd_v - qd_ref;
        let v = 0.5 * sigma.dot(&(m * sigma)) + 0.5 * e.dot(&k.component_mul(&e));
        for i in 0..6 {
            ws.torque[i] = tau[i];
        }
        ws.error = e;
        let saturated_joints = self.clip(ws);
        TaskSpaceStep {
            outcome: GtcOutcome::Tracking,
            storage: Some(Storage {
                v_gtc: v,
                v_gtc_star: None,
            }),
            saturated_joints,
        }
    }
}
