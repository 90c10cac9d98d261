//! The platform part of the whole-body controller at 1 kHz, on the
//! platform torque interface: passivity-based tracking, Eq. (3.35) with
//! (3.83)–(3.85) (`controller.kind = "passivity_torque"`), or the platform
//! impedance of Exp. 3.1/3.2 (`"platform_impedance"`).
//!
//! Pose: the newest fix of the scenario's pose source (ground truth or the
//! EKF) propagated with the wheel odometry of every tick, as the thesis'
//! controller runs on odometry between its external fixes (§3.3.4).
//! Out: the steering reference (β, κ, ν) for the steering loop and the
//! reduced wrench τ^r_plf (passivity) or the body wrench (impedance) for
//! the wheel interface.

use etna_contracts::{flags, wrench_kind, PlatformWrench, Sample, SteeringRef};
use etna_control::platform_impedance::PlatformImpedance;
use etna_control::platform_tracking::{
    PassivityTorqueOutput, PlatformPassivityController, ReferenceMotion, TrackingFeedback,
};
use etna_control::tracking_controller::{ControllerKind, ControllerSection, PoseSource};
use etna_estimation::PoseBetweenFixes;
use etna_model::PlatformModel;
use etna_runtime::{Bus, Outbox, StepContext};
use etna_scenario::window_reference;

/// Counters of the platform tracking stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlatformTrackingCounters {
    /// Ticks without a fresh pose fix (zero wrench, steering held).
    pub stale_pose: u64,
    /// Ticks without a reference.
    pub no_reference: u64,
    /// Ticks with the steering reference held (ν_ref below threshold).
    pub holding: u64,
    /// Ticks with |ν_ref| limited.
    pub saturated: u64,
}

/// Hands `pose` the newest valid fix of `source` on the bus (ground truth:
/// its planar part).
pub(crate) fn take_pose_fix(pose: &mut PoseBetweenFixes, source: PoseSource, bus: &Bus) {
    match source {
        PoseSource::GroundTruth => {
            if let Some(g) = bus.ground_truth.filter(|g| g.header.is_valid()) {
                pose.fix(
                    g.header.tick,
                    [g.position[0], g.position[1], g.orientation_rpy[2]],
                );
            }
        }
        PoseSource::Estimator => {
            if let Some(p) = bus.pose.filter(|p| p.header.is_valid()) {
                pose.fix(p.header.tick, p.pose);
            }
        }
    }
}

/// Which platform law runs.
enum PlatformLaw {
    Passivity(PlatformPassivityController),
    Impedance(PlatformImpedance),
}

/// The platform stage of the WBC node.
pub struct PlatformTrackingStage {
    law: PlatformLaw,
    pose: PoseBetweenFixes,
    pose_source: PoseSource,
    timeout_ticks: u64,
    counters: PlatformTrackingCounters,
    last: Option<PassivityTorqueOutput>,
}

impl PlatformTrackingStage {
    /// From the platform and the scenario's `[controller]` section.
    pub fn new(platform: &PlatformModel, controller: &ControllerSection) -> Result<Self, String> {
        let law = match controller.kind {
            ControllerKind::PlatformImpedance => PlatformLaw::Impedance(
                PlatformImpedance::new(&controller.impedance)
                    .map_err(|e| format!("[controller.impedance] {e}"))?,
            ),
            _ => PlatformLaw::Passivity(
                PlatformPassivityController::new(platform, &controller.passivity)
                    .map_err(|e| format!("[controller.passivity] {e}"))?,
            ),
        };
        Ok(Self {
            law,
            pose: PoseBetweenFixes::new(platform).map_err(|e| format!("platform geometry: {e}"))?,
            pose_source: controller.pose_source,
            timeout_ticks: etna_contracts::ticks_from_seconds(controller.pose_timeout_s),
            counters: PlatformTrackingCounters::default(),
            last: None,
        })
    }

    /// Counters so far.
    /// The age bound of the pose feedback, ticks (`[controller] pose_timeout_s`).
    pub fn pose_timeout_ticks(&self) -> u64 {
        self.timeout_ticks
    }

    /// The counters so far.
    pub fn counters(&self) -> PlatformTrackingCounters {
        self.counters
    }

    /// The last controller output (diagnostics, tests).
    pub fn last_output(&self) -> Option<&PassivityTorqueOutput> {
        self.last.as_ref()
    }

    /// One 1 kHz step: publishes `platform_wrench` and `steering_ref`.
    pub fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let Some(state) = bus.platform_state else {
            return;
        };
        take_pose_fix(&mut self.pose, self.pose_source, bus);
        let body_velocity = self.pose.advance(
            &state.steering_angle,
            &state.wheel_speed,
            etna_contracts::TICK_S,
        );
        let fresh_fix = self.pose.last_fix_tick().is_some_and(|t| {
            etna_contracts::header::is_fresh_tick(t, ctx.tick, self.timeout_ticks)
        });
        let t = etna_contracts::seconds_from_ticks(ctx.tick);
        let desired = bus.trajectory.and_then(|w| {
            let h = if w.dt > 0.0 {
                w.dt
            } else {
                etna_contracts::TICK_S
            };
            ReferenceMotion::from_sampler(|t| window_reference(&w, t), t, h)
        });

        let mut wrench = PlatformWrench::zeroed();
        wrench.kind = match self.law {
            PlatformLaw::Passivity(_) => wrench_kind::REDUCED,
            PlatformLaw::Impedance(_) => wrench_kind::BODY,
        };
        wrench.header.flags = flags::VALID;
        let mut steering = SteeringRef::zeroed();
        steering.header.flags = flags::VALID;
        let pose = self.pose.pose().filter(|_| fresh_fix);
        if let (PlatformLaw::Impedance(imp), Some(pose), Some(w)) =
            (&self.law, pose, bus.trajectory)
        {
            if let Some(reference) = window_reference(&w, t) {
                wrench.wrench = imp.wrench(&pose, &body_velocity, &reference);
                let [beta, kappa] = imp.config().steering;
                steering.beta = beta;
                steering.kappa = kappa;
                out.platform_wrench = Some(wrench);
                out.steering_ref = Some(steering);
                return;
            }
        }
        match (pose, desired, &mut self.law) {
            (Some(pose), Some(desired), PlatformLaw::Passivity(controller)) => {
                let o = controller.step(
                    &TrackingFeedback {
                        pose,
                        body_velocity,
                    },
                    &desired,
                );
                let r = o.reference;
                if r.holding {
                    self.counters.holding += 1;
                    steering.header.flags |= flags::HOLDING;
                }
                if r.saturated {
                    self.counters.saturated += 1;
                }
                wrench.wrench = [o.tau, 0.0, 0.0];
                steering.beta = r.beta;
                steering.kappa = r.kappa;
                steering.beta_rate = r.beta_dot;
                steering.kappa_rate = r.kappa_dot;
                steering.nu = r.nu;
                self.last = Some(o);
            }
            (pose, desired, _) => {
                if pose.is_none() {
                    self.counters.stale_pose += 1;
                    wrench.header.flags |= flags::STALE_INPUT;
                }
                if desired.is_none() {
                    self.counters.no_reference += 1;
                }
                // Zero wrench; the steering holds its last reference at ν = 0.
                wrench.header.flags |= flags::SAFE_STATE;
                steering.header.flags |= flags::SAFE_STATE | flags::HOLDING;
                self.hold_last_steering(&mut steering);
            }
        }
        out.platform_wrench = Some(wrench);
        out.steering_ref = Some(steering);
    }

    /// Safe state: zero wrench, steering held.
    pub fn safe_outputs(&mut self, out: &mut Outbox) {
        let mut wrench = PlatformWrench::zeroed();
        wrench.kind = wrench_kind::REDUCED;
        wrench.header.flags = flags::VALID | flags::SAFE_STATE;
        out.platform_wrench = Some(wrench);
        let mut steering = SteeringRef::zeroed();
        steering.header.flags = flags::VALID | flags::SAFE_STATE | flags::HOLDING;
        self.hold_last_steering(&mut steering);
        out.steering_ref = Some(steering);
    }

    /// The last steering reference (or the impedance's fixed one) at ν = 0.
    fn hold_last_steering(&self, steering: &mut SteeringRef) {
        match (&self.law, &self.last) {
            (PlatformLaw::Impedance(imp), _) => {
                [steering.beta, steering.kappa] = imp.config().steering;
            }
            (PlatformLaw::Passivity(_), Some(o)) => {
                steering.beta = o.reference.beta;
                steering.kappa = o.reference.kappa;
            }
            (PlatformLaw::Passivity(_), None) => {}
        }
    }
}
