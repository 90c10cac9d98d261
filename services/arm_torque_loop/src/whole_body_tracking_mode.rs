//! The whole-body tracking mode of the arm loop (§3.3): the controller of
//! `etna_control::whole_body_tracking` over the LRU2 (the scenario's
//! platform with the Jaco2 at its mount). The end effector tracks the
//! scenario's trajectory relative to its pose at the switch; the steering
//! (β_ref, κ_ref) follows from the kinematic stability condition and goes
//! to the steering loop through the rate limit of Table 2.2. On the torque
//! interface the platform gets the reduced wrench τ_ν at the steering sent
//! (allocated with (3.12)–(3.14) by the wheel interface).
//!
//! On the velocity interface, (3.52)–(3.58), the platform gets no force:
//! the wheel interface drives the ν sent along (β, κ) on its velocity
//! interface (`steering_drive::VELOCITY`), and the arm takes the arm rows
//! of the law, which contain the inertia-coupling compensation of (3.58).
//!
//! With `trajectory_source = "obc"` the trajectory comes from the planner
//! on `etna/obc/arm_reference` (task offsets). Every sample is checked
//! ([`TaskTrajectory::check_streamed`]); a missing, stale or bad one holds
//! the last accepted desired pose at rest and counts as a reference fault
//! (outcome HOLD_FAULT). Before the first sample after the switch the
//! anchor is held without a fault: the OBC sees the switch one hop late.
//!
//! ν_ref is limited to `inconsistent_speed` in the law while the steering
//! was not consistent on the previous tick (Remark 1, Exp. 3.7's 0.5 m/s).

use etna_contracts::{
    ee_reference, tracking_outcome, tracking_steering, ArmReference, Sample,
    WholeBodyTrackingStatus, WHOLE_BODY_NV,
};
use etna_control::whole_body::N_ARM;
use etna_control::whole_body_tracking::{
    LimitedSteeringReference, PlatformInterface, SteeringReferenceGenerator,
    SteeringReferenceLimits, StreamedSampleFault, TaskTrajectory, TaskTrajectorySample,
    TrackingDesired, TrackingOutcome, TrackingState, TrajectorySource, WholeBodyTracking,
    WholeBodyTrackingSection, WholeBodyTrackingWorkspace,
};
use etna_model::arm::{self, ArmData, Pose};
use etna_model::wmm::WmmModel;
use etna_model::PlatformModel;
use nalgebra::Vector6;

use crate::whole_body_mode::{end_effector_coordinates, PlatformFeedback};

/// Below this measured speed the steering at the switch is taken as β = κ = 0, m/s.
const STANDSTILL_SPEED: f64 = 0.01;

/// What one tracking step commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingCommand {
    /// Arm joint torques, N m.
    pub arm: [f64; N_ARM],
    /// Platform force along ν (reduced wrench), N; 0 on the velocity interface.
    pub platform_force: f64,
    /// The steering reference for the steering loop.
    pub steering: LimitedSteeringReference,
    /// The step's outcome.
    pub outcome: TrackingOutcome,
    /// The streamed trajectory sample was refused: the desired pose is held.
    pub reference_fault: Option<StreamedSampleFault>,
}

/// The last accepted streamed sample and its time (`ArmReference::t`).
#[derive(Debug, Clone, Copy)]
struct Accepted {
    sample: TaskTrajectorySample,
    t: f64,
}

/// The mode: controller, workspace, trajectory, the anchor latched at the switch.
pub struct WholeBodyTrackingMode {
    wbt: WholeBodyTracking,
    ws: WholeBodyTrackingWorkspace,
    section: WholeBodyTrackingSection,
    trajectory: TaskTrajectory,
    steering: SteeringReferenceGenerator,
    kinematics: ArmData,
    /// x(switch) and the time of the switch.
    anchor: Option<(Vector6<f64>, f64)>,
    posture: [f64; N_ARM],
    consistent: bool,
    status: WholeBodyTrackingStatus,
    /// `trajectory_source = "obc"`: the last accepted sample since the switch.
    accepted: Option<Accepted>,
    reference_timeout_ticks: u64,
    /// Weights of the null-space coordinates' stiffness torque, faded
    /// towards the form of the last step (`null_space_release_s`).
    null_space_weight: [f64; 3],
    /// The last step solved the locked form (only the last q_y kept).
    locked: bool,
}

impl WholeBodyTrackingMode {
    /// The LRU2: `platform` with the built-in Jaco2 at its default mount.
    pub fn new(
        platform: &PlatformModel,
        section: &WholeBodyTrackingSection,
    ) -> Result<Self, String> {
        let err =
            |e: etna_control::parameter::InvalidParameter| format!("[arm.whole_body_tracking] {e}");
        section.validate().map_err(err)?;
        let model = WmmModel::new(platform.clone(), arm::jaco2(), WmmModel::default_mount());
        let kinematics = ArmData::new(&model.tree);
        let wbt = WholeBodyTracking::new(model, &section.gains)
            .map_err(|e| format!("[arm.whole_body_tracking.gains] {e}"))?;
        let ws = WholeBodyTrackingWorkspace::new(&wbt);
        let limits = SteeringReferenceLimits {
            inconsistent_speed: section.inconsistent_speed,
            ..SteeringReferenceLimits::for_platform(platform)
        };
        let steering = SteeringReferenceGenerator::new(platform, &limits).map_err(err)?;
        let trajectory = TaskTrajectory::new(&section.trajectory)
            .map_err(|e| format!("[arm.whole_body_tracking.trajectory] {e}"))?;
        Ok(Self {
            posture: section.posture,
            wbt,
            ws,
            section: section.clone(),
            trajectory,
            steering,
            kinematics,
            anchor: None,
            consistent: false,
            status: WholeBodyTrackingStatus::zeroed(),
            accepted: None,
            reference_timeout_ticks: etna_contracts::ticks_from_seconds(
                section.reference_timeout_s,
            ),
            null_space_weight: [1.0; 3],
            locked: false,
        })
    }

    /// The configuration.
    pub fn section(&self) -> &WholeBodyTrackingSection {
        &self.section
    }

    /// Forgets the anchor: the next step latches the pose, posture and
    /// steering it finds and starts the trajectory there.
    pub fn restart(&mut self) {
        self.anchor = None;
        self.accepted = None;
        self.null_space_weight = [1.0; 3];
        self.locked = false;
    }

    /// The null-space weights for this step: towards 1 for the coordinates
    /// of the last step's form, towards 0 for the dropped ones, at
    /// 1/`null_space_release_s` per second; `None` (the thesis' law) with
    /// a release time of 0.
    fn fade_null_space(&mut self) -> Option<[f64; 3]> {
        let release = self.section.null_space_release_s;
        if release <= 0.0 {
            return None;
        }
        let step = etna_contracts::TICK_S / release;
        for (i, w) in self.null_space_weight.iter_mut().enumerate() {
            let target = if self.locked && i + 1 < 3 { 0.0 } else { 1.0 };
            *w = if *w < target {
                (*w + step).min(target)
            } else {
                (*w - step).max(target)
            };
        }
        Some(self.null_space_weight)
    }

    /// The desired offset of this tick: evaluated here, or the OBC's
    /// streamed sample if it passes the checks (else the last accepted one
    /// at rest, and the fault).
    fn desired_offset(
        &mut self,
        tick: u64,
        t: f64,
        streamed: Option<&ArmReference>,
    ) -> (TaskTrajectorySample, Option<StreamedSampleFault>) {
        if self.section.trajectory_source == TrajectorySource::Rtc {
            return (self.trajectory.at(t), None);
        }
        let at_rest = |a: Option<Accepted>| {
            a.map_or(self.trajectory.at(0.0), |a| TaskTrajectorySample {
                velocity: nalgebra::Vector6::zeros(),
                acceleration: nalgebra::Vector6::zeros(),
                ..a.sample
            })
        };
        let fresh = streamed.filter(|r| {
            r.header.is_fresh_at(tick, self.reference_timeout_ticks)
                && r.ee_pose_valid == ee_reference::TASK_OFFSET
        });
        let Some(r) = fresh else {
            // Nothing streamed yet since the switch: hold the anchor.
            let fault = self.accepted.map(|_| StreamedSampleFault::Missing);
            return (at_rest(self.accepted), fault);
        };
        let sample = TaskTrajectorySample {
            offset: r.ee_pose.into(),
            velocity: r.ee_velocity.into(),
            acceleration: r.ee_acceleration.into(),
            stopped: r.ee_stopped != 0,
        };
        let previous = self.accepted.map(|a| (a.sample, r.t - a.t));
        match self
            .trajectory
            .check_streamed(&sample, previous.as_ref().map(|(s, dt)| (s, *dt)))
        {
            Ok(()) => {
                self.accepted = Some(Accepted { sample, t: r.t });
                (sample, None)
            }
            Err(f) => (at_rest(self.accepted), Some(f)),
        }
    }

    /// The platform interface the mode commands.
    pub fn interface(&self) -> PlatformInterface {
        self.section.interface
    }

    /// The null-space posture η_des in use.
    pub fn posture(&self) -> &[f64; N_ARM] {
        &self.posture
    }

    /// The status of the last step.
    pub fn status(&self) -> &WholeBodyTrackingStatus {
        &self.status
    }

    /// One step at `tick` (time `t`, s), with the OBC's newest arm
    /// reference (read with `trajectory_source = "obc"`).
    pub fn step(
        &mut self,
        tick: u64,
        t: f64,
        streamed: Option<&ArmReference>,
        eta: &[f64; N_ARM],
        eta_dot: &[f64; N_ARM],
        platform: &PlatformFeedback,
    ) -> TrackingCommand {
        let q = platform.configuration(eta);
        let vb = platform.body_velocity;
        let (x0, t0) = match self.anchor {
            Some(a) => a,
            None => {
                let x = end_effector_coordinates(self.wbt.model(), &mut self.kinematics, &q);
                if self.section.posture_at_switch {
                    self.posture = *eta;
                }
                let speed = vb[0].hypot(vb[1]);
                let (beta, kappa) = if speed > STANDSTILL_SPEED {
                    (vb[1].atan2(vb[0]), vb[2] / speed)
                } else {
                    (0.0, 0.0)
                };
                self.steering.reset(beta, kappa);
                self.ws.hold_steering(beta, kappa);
                self.consistent = false;
                self.anchor = Some((x, t));
                (x, t)
            }
        };
        let (s, reference_fault) = self.desired_offset(tick, t - t0, streamed);
        let x_des = x0 + s.offset;
        let desired = TrackingDesired {
            pose: Pose::from_xyz_rpy(
                [x_des[0], x_des[1], x_des[2]],
                [x_des[5], x_des[4], x_des[3]],
            ),
            velocity: s.velocity,
            acceleration: s.acceleration,
            posture: self.posture,
            posture_velocity: [0.0; N_ARM],
            posture_acceleration: [0.0; N_ARM],
            end_of_trajectory: s.stopped,
            null_space_weight: self.fade_null_space(),
            nu_limit: if self.consistent {
                f64::INFINITY
            } else {
                self.section.inconsistent_speed
            },
        };
        let outcome = self.wbt.step(
            &mut self.ws,
            &TrackingState {
                q: &q,
                body_velocity: &vb,
                joint_velocity: eta_dot,
            },
            &desired,
        );
        let r = self.ws.reference;
        if outcome.fault().is_none() {
            self.locked = r.holding;
        }
        let steering = if outcome.fault().is_some() {
            // No reference this tick: keep the steering where it was sent.
            let (beta, kappa) = self.steering.current();
            self.steering.step(
                etna_contracts::TICK_S,
                beta,
                kappa,
                0.0,
                platform.steering_consistent,
            )
        } else {
            self.steering.step(
                etna_contracts::TICK_S,
                r.beta,
                r.kappa,
                r.nu,
                platform.steering_consistent,
            )
        };
        self.consistent = steering.consistent;
        self.fill_status(outcome, t - t0, &x_des, platform, &steering);
        TrackingCommand {
            arm: self.ws.arm_torques(),
            platform_force: match self.section.interface {
                PlatformInterface::Torque => self.ws.platform_force(),
                PlatformInterface::Velocity => 0.0,
            },
            steering,
            outcome,
            reference_fault,
        }
    }

    fn fill_status(
        &mut self,
        outcome: TrackingOutcome,
        t: f64,
        x_des: &Vector6<f64>,
        platform: &PlatformFeedback,
        steering: &LimitedSteeringReference,
    ) {
        let ws = &self.ws;
        let s = &mut self.status;
        s.header.flags = etna_contracts::flags::VALID;
        s.outcome = match outcome {
            TrackingOutcome::Tracking => tracking_outcome::TRACKING,
            TrackingOutcome::SteeringHeld => tracking_outcome::STEERING_HELD,
            TrackingOutcome::Regulating(_) => tracking_outcome::REGULATING,
            TrackingOutcome::Hold(_) => tracking_outcome::HOLD_FAULT,
            TrackingOutcome::ZeroTorque(_) => tracking_outcome::ZERO_TORQUE,
        };
        s.steering_flags = [
            (steering.consistent, tracking_steering::CONSISTENT),
            (steering.rate_limited, tracking_steering::RATE_LIMITED),
            (steering.speed_limited, tracking_steering::SPEED_LIMITED),
        ]
        .iter()
        .filter(|(set, _)| *set)
        .fold(0, |bits, (_, bit)| bits | bit);
        s.trajectory_time = t;
        for i in 0..6 {
            s.ee_pose[i] = ws.pose[i];
            s.ee_pose_des[i] = x_des[i];
            s.pose_error[i] = ws.pose_error[i];
        }
        s.storage = [ws.storage.kinetic, ws.storage.task, ws.storage.null_space];
        s.platform_pose = platform.pose;
        let r = ws.reference;
        s.steering_reference = [r.beta, r.kappa, r.nu];
        s.steering_sent = [steering.beta, steering.kappa, steering.nu];
        s.nu = ws.velocity[0];
        for i in 0..WHOLE_BODY_NV {
            s.command[i] = ws.torque[i];
        }
        s.null_space_error = [0.0; 3];
        let locked = r.holding;
        for (slot, (k, _)) in s
            .null_space_error
            .iter_mut()
            .zip(self.wbt.null_space_joints(locked))
        {
            *slot = ws.joint_error[k];
        }
        for v in [
            &mut s.ee_pose[..],
            &mut s.pose_error[..],
            &mut s.storage[..],
            &mut s.steering_reference[..],
            &mut s.null_space_error[..],
            &mut s.command[..],
        ] {
            for x in v.iter_mut().filter(|x| !x.is_finite()) {
                *x = 0.0;
            }
        }
    }
}
