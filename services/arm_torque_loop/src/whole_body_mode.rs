//! The whole-body impedance mode of the arm loop (§3.2): the controller of
//! `etna_control::whole_body` over the LRU2 (the scenario's platform with
//! the Jaco2 at its mount), regulating the end effector to a world-frame
//! setpoint: the pose at the switch plus the scenario's offsets
//! (`[arm.whole_body]`). It commands the arm torques and the platform
//! force τ_ν along ν at the static steering φ_i = 0 (ν is the body x: the
//! node sends the body wrench `(τ_ν, 0, 0)` to the torque interface).

use etna_contracts::{whole_body_outcome, Sample, WholeBodyStatus, WHOLE_BODY_NV};
use etna_control::whole_body::{
    StaticSteering, WholeBodyDesired, WholeBodyImpedance, WholeBodyInput, WholeBodyOutcome,
    WholeBodySection, WholeBodyState, WholeBodyWorkspace, N_ARM, N_TASK,
};
use etna_model::arm::{self, ArmData, Pose};
use etna_model::platform::constraints::velocity_basis;
use etna_model::task::pose_coordinates;
use etna_model::wmm::{WmmModel, N_PLATFORM};
use etna_model::{PlatformModel, N_WHEELS};

/// The platform as the whole-body mode sees it this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformFeedback {
    /// (x, y, θ) in the world frame: the newest fix propagated with odometry.
    pub pose: [f64; 3],
    /// Odometry body velocity (v_x, v_y, ω).
    pub body_velocity: [f64; 3],
    /// Wheel contact speeds v_w,i = r_w ω_i, m/s (Q_u's power weight, 3.28).
    pub wheel_speeds: [f64; N_WHEELS],
    /// The steering loop reports its wheels at the setpoints (Remark 1).
    pub steering_consistent: bool,
}

impl PlatformFeedback {
    /// q = (x, y, θ, η) of the whole-body model.
    pub fn configuration(&self, eta: &[f64; N_ARM]) -> [f64; N_PLATFORM + N_ARM] {
        let mut q = [0.0; N_PLATFORM + N_ARM];
        q[..N_PLATFORM].copy_from_slice(&self.pose);
        q[N_PLATFORM..].copy_from_slice(eta);
        q
    }
}

/// The end-effector coordinates x = (p, ψ, θ, ϕ) of `model` at `q`
/// (forward kinematics into `data`).
pub(crate) fn end_effector_coordinates(
    model: &WmmModel,
    data: &mut ArmData,
    q: &[f64],
) -> nalgebra::Vector6<f64> {
    arm::forward_kinematics(&model.tree, data, q);
    pose_coordinates(&arm::frame_placement(&model.tree, data, model.tree.tip))
}

/// What one whole-body step commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WholeBodyCommand {
    /// Arm joint torques g + τ, N m.
    pub arm: [f64; N_ARM],
    /// Platform force along ν, N.
    pub platform_force: f64,
    /// The step's outcome.
    pub outcome: WholeBodyOutcome,
    /// Arm joints at their limit.
    pub saturated_joints: usize,
}

/// The mode: controller, workspace, the setpoint anchor latched at the switch.
pub struct WholeBodyMode {
    wbc: WholeBodyImpedance,
    ws: WholeBodyWorkspace,
    section: WholeBodySection,
    kinematics: ArmData,
    /// x(switch), the end-effector pose coordinates when the mode started.
    anchor: Option<[f64; N_TASK]>,
    posture: [f64; N_ARM],
    status: WholeBodyStatus,
}

impl WholeBodyMode {
    /// The LRU2: `platform` with the built-in Jaco2 at its default mount (as
    /// `hal_sim`'s `physics.arm.wmm = "lru2"`).
    pub fn new(platform: &PlatformModel, section: &WholeBodySection) -> Result<Self, String> {
        section
            .validate()
            .map_err(|e| format!("[arm.whole_body] {e}"))?;
        let model = WmmModel::new(platform.clone(), arm::jaco2(), WmmModel::default_mount());
        let kinematics = ArmData::new(&model.tree);
        let wbc = WholeBodyImpedance::new(model, &section.impedance)
            .map_err(|e| format!("[arm.whole_body.impedance] {e}"))?;
        let ws = WholeBodyWorkspace::new(&wbc);
        Ok(Self {
            posture: section.impedance.posture,
            wbc,
            ws,
            section: section.clone(),
            kinematics,
            anchor: None,
            status: WholeBodyStatus::zeroed(),
        })
    }

    /// The configuration.
    pub fn section(&self) -> &WholeBodySection {
        &self.section
    }

    /// |τ_i| limits of the arm joints, N m, and whether they bound g + τ.
    pub fn arm_torque_limits(&self) -> (&[f64; N_ARM], bool) {
        (
            self.wbc.arm_torque_limits(),
            self.wbc.config().limits_include_gravity,
        )
    }

    /// Forgets the anchor: the next step latches the pose (and posture) it finds.
    pub fn restart(&mut self) {
        self.anchor = None;
    }

    /// The null-space posture η_des in use.
    pub fn posture(&self) -> &[f64; N_ARM] {
        &self.posture
    }

    /// The status of the last step (outcome INACTIVE before any).
    pub fn status(&self) -> &WholeBodyStatus {
        &self.status
    }

    /// One step at time `t`, s.
    pub fn step(
        &mut self,
        t: f64,
        eta: &[f64; N_ARM],
        eta_dot: &[f64; N_ARM],
        platform: &PlatformFeedback,
    ) -> WholeBodyCommand {
        let q = platform.configuration(eta);
        // ν of the static steering φ_i = 0 (β = κ = 0): ν = σᵀ v_b / ‖σ‖², (2.14).
        let sigma = velocity_basis(0.0, 0.0);
        let vb = platform.body_velocity;
        let nu = (sigma[0] * vb[0] + sigma[1] * vb[1] + sigma[2] * vb[2]) / sigma.norm_squared();
        let mut v = [0.0; WHOLE_BODY_NV];
        v[0] = nu;
        v[1..].copy_from_slice(eta_dot);
        let anchor = match self.anchor {
            Some(a) => a,
            None => {
                let x = end_effector_coordinates(self.wbc.model(), &mut self.kinematics, &q);
                let a: [f64; N_TASK] = std::array::from_fn(|i| x[i]);
                self.anchor = Some(a);
                if self.section.posture_at_switch {
                    self.posture = *eta;
                }
                a
            }
        };
        let offset = self.section.offset_at(t);
        let x_des: [f64; N_TASK] = std::array::from_fn(|i| anchor[i] + offset[i]);
        let desired = Pose::from_xyz_rpy(
            [x_des[0], x_des[1], x_des[2]],
            [x_des[5], x_des[4], x_des[3]],
        );
        let zero = nalgebra::Vector6::zeros();
        let posture = self.posture;
        let step = self.wbc.step(
            &mut self.ws,
            &WholeBodyInput {
                state: WholeBodyState {
                    q: &q,
                    v: &v,
                    wheel_speeds: &platform.wheel_speeds,
                },
                steering: StaticSteering::default(),
                desired: WholeBodyDesired {
                    pose: desired,
                    velocity: zero,
                    acceleration: zero,
                    posture: Some(&posture),
                },
            },
        );
        self.fill_status(&step.outcome, &x_des, platform, nu);
        self.status.sqrt_range_cost = step.sqrt_range_cost;
        self.status.sqrt_null_space_cost = step.sqrt_null_space_cost;
        WholeBodyCommand {
            arm: self.ws.arm_torques(),
            platform_force: self.ws.platform_force(),
            outcome: step.outcome,
            saturated_joints: self.ws.limit_active[1..].iter().filter(|a| **a).count(),
        }
    }

    fn fill_status(
        &mut self,
        outcome: &WholeBodyOutcome,
        x_des: &[f64; N_TASK],
        platform: &PlatformFeedback,
        nu: f64,
    ) {
        let ws = &self.ws;
        let s = &mut self.status;
        s.header.flags = etna_contracts::flags::VALID;
        s.outcome = match outcome {
            WholeBodyOutcome::Controlled => whole_body_outcome::CONTROLLED,
            WholeBodyOutcome::Clipped(_) => whole_body_outcome::CLIPPED,
            WholeBodyOutcome::Hold(_) => whole_body_outcome::HOLD_FAULT,
            WholeBodyOutcome::ZeroTorque(_) => whole_body_outcome::ZERO_TORQUE,
        };
        s.limit_active = ws
            .limit_active
            .iter()
            .enumerate()
            .fold(0, |m, (i, a)| m | (u32::from(*a) << i));
        let impedance_torque = ws.jacobian().transpose() * ws.impedance_wrench;
        let null_reference = ws.projection().projector * ws.null_space_reference;
        s.ee_pose_des = *x_des;
        for i in 0..N_TASK {
            s.ee_pose[i] = ws.pose[i];
            s.pose_error[i] = ws.pose_error[i];
            s.impedance_wrench[i] = ws.impedance_wrench[i];
        }
        for i in 0..WHOLE_BODY_NV {
            s.impedance_torque[i] = impedance_torque[i];
            s.range_torque[i] = ws.range_torque[i];
            s.null_space_torque[i] = ws.null_space_torque[i];
            s.null_space_reference[i] = null_reference[i];
            s.command[i] = ws.generalized_force[i];
        }
        s.platform_pose = platform.pose;
        s.nu = nu;
        // The outputs never hold NaN (the controller's contract), but a
        // diagnostic from a singular step must not poison the sample either.
        sanitize(&mut s.ee_pose);
        sanitize(&mut s.pose_error);
        sanitize(&mut s.impedance_torque);
        sanitize(&mut s.null_space_reference);
    }
}

fn sanitize(v: &mut [f64]) {
    for x in v.iter_mut().filter(|x| !x.is_finite()) {
        *x = 0.0;
    }
}
