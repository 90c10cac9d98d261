//! Node of the OBC planner: publishes a window of the reference trajectory
//! (TRAJECTORY_POINTS samples from now) at its rate.
//!
//! "Now" is the tick time, or, when the tracking controller owns the
//! reference clock (`[controller] pre_steering` / `reference_time_scaling`
//! with the NLC or the velocity-level passivity controller), the newest
//! reference time τ of `etna/obc/tracking` (0 before the first one): τ only
//! advances by the controller's steps, so it stays inside the window.
//!
//! With `[arm.reference]` or `[[arm.mode_schedule]]` it also publishes the
//! arm's desired motion every tick (`etna/obc/arm_reference`, for the tick
//! it will be used at: one tick ahead) and the scheduled mode requests
//! (`etna/obc/arm_mode`, repeated every 100 ms so a late subscriber sees them).
//! With `[arm.whole_body_tracking] trajectory_source = "obc"` it streams the
//! end-effector trajectory of the tracking mode in the same sample (task
//! offsets, `ee_reference::TASK_OFFSET`), timed from the tick the arm
//! status first reports the mode; it reads `etna/rtc/arm_status` for that.

use etna_contracts::{
    arm_control_mode, ee_reference, flags, ArmModeCmd, ArmReference, Sample, SourceId,
    Trajectory as TrajectorySample, TICK_S, TRAJECTORY_POINTS,
};
use etna_control::arm_pd::JACO2_JOINTS;
use etna_control::arm_section::{ArmModeName, ArmSection};
use etna_control::trajectory::{fill_window, Trajectory, WindowMut};
use etna_control::whole_body_tracking::TaskTrajectory;
use etna_runtime::{Bus, Node, Outbox, Side, StepContext, Topic, TopicSet};
use etna_scenario::Scenario;

mod planner_section;
pub use planner_section::PlannerSection;

/// The planner node.
pub struct PlannerNode {
    trajectory: Trajectory,
    period: u64,
    dt: f64,
    trajectory_id: u32,
    follows_reference_time: bool,
    /// `[arm]`, when the planner publishes arm samples.
    arm: Option<ArmSection>,
    /// Centre of the arm reference: configured, or latched from the first arm state.
    arm_center: Option<[f64; JACO2_JOINTS]>,
    /// Index of the newest mode request sent.
    arm_request: Option<usize>,
    /// The tracking mode's end-effector trajectory, when streamed from here.
    task_trajectory: Option<TaskTrajectory>,
    /// Tick at which the arm status first reported the tracking mode.
    tracking_since: Option<u64>,
}

/// Mode requests are repeated this often, ticks.
const MODE_REPEAT_TICKS: u64 = 100;

fn mode_value(m: ArmModeName) -> u32 {
    match m {
        ArmModeName::Hold => etna_contracts::arm_control_mode::HOLD,
        ArmModeName::Gtc => etna_contracts::arm_control_mode::GTC,
        ArmModeName::WholeBody => etna_contracts::arm_control_mode::WHOLE_BODY,
        ArmModeName::WholeBodyTracking => etna_contracts::arm_control_mode::WHOLE_BODY_TRACKING,
    }
}

impl PlannerNode {
    /// Builds the node from the scenario's `[trajectory]` and `[planner]`.
    pub fn from_scenario(s: &Scenario) -> Result<Self, String> {
        let section = s.section("planner");
        let config: PlannerSection = section.parse().map_err(|e| e.to_string())?;
        let period = etna_scenario::period_ticks(&section, "rate_hz", config.rate_hz)
            .map_err(|e| e.to_string())?;
        if !(config.window_dt_s.is_finite() && config.window_dt_s > 0.0) {
            return Err(section
                .error_at("window_dt_s", "[planner] `window_dt_s` must be > 0")
                .to_string());
        }
        // The tracking controller owns the reference clock; the planner only
        // needs to know whether it runs one.
        let controller: etna_control::tracking_controller::ControllerSection =
            s.section("controller").parse().map_err(|e| e.to_string())?;
        let arm: ArmSection = s
            .section("arm")
            .parse_checked(|a: &ArmSection| a.validate(JACO2_JOINTS))
            .map_err(|e| e.to_string())?;
        let arm_center = arm.reference.configured_center().map(|c| {
            let mut q = [0.0; JACO2_JOINTS];
            q.copy_from_slice(&c[..JACO2_JOINTS]);
            q
        });
        let task_trajectory = match &arm.whole_body_tracking {
            Some(w) if arm.streams_task_trajectory() => Some(
                TaskTrajectory::new(&w.trajectory)
                    .map_err(|e| format!("[arm.whole_body_tracking.trajectory] {e}"))?,
            ),
            _ => None,
        };
        Ok(Self {
            task_trajectory,
            tracking_since: None,
            trajectory: s.trajectory.clone(),
            period,
            dt: config.window_dt_s,
            trajectory_id: 1,
            follows_reference_time: controller.follows_reference_clock(),
            arm: arm.planner_publishes().then_some(arm),
            arm_center,
            arm_request: None,
        })
    }
}

impl Node for PlannerNode {
    fn name(&self) -> &'static str {
        "planner"
    }
    fn source(&self) -> SourceId {
        SourceId::Planner
    }
    fn side(&self) -> Side {
        Side::Obc
    }
    fn inputs(&self) -> TopicSet {
        let mut t = if self.follows_reference_time {
            TopicSet::of(&[Topic::tracking])
        } else {
            TopicSet::EMPTY
        };
        if self.arm.is_some() && self.arm_center.is_none() {
            t = t.with(Topic::arm_state);
        }
        if self.task_trajectory.is_some() {
            t = t.with(Topic::arm_status);
        }
        t
    }
    fn outputs(&self) -> TopicSet {
        if self.arm.is_some() {
            TopicSet::of(&[Topic::trajectory, Topic::arm_reference, Topic::arm_mode])
        } else {
            TopicSet::of(&[Topic::trajectory])
        }
    }
    fn period_ticks(&self) -> u64 {
        if self.arm.is_some() {
            1
        } else {
            self.period
        }
    }
    fn publish_period_ticks(&self, topic: Topic) -> u64 {
        // With an arm it steps every tick for the arm reference; the
        // trajectory window keeps its own rate.
        match topic {
            Topic::trajectory => self.period,
            _ => self.period_ticks(),
        }
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        if self.arm.is_some() {
            self.step_arm(ctx, bus, out);
            if !ctx.tick.is_multiple_of(self.period) {
                return;
            }
        }
        let mut w = TrajectorySample::zeroed();
        let t0 = if self.follows_reference_time {
            bus.tracking
                .filter(|s| s.header.is_valid())
                .map_or(0.0, |s| s.reference_time)
        } else {
            etna_contracts::seconds_from_ticks(ctx.tick)
        };
        let fill = fill_window(
            &self.trajectory,
            t0,
            self.dt,
            TRAJECTORY_POINTS,
            &mut WindowMut {
                x: &mut w.x,
                y: &mut w.y,
                theta: &mut w.theta,
                v: &mut w.v,
                omega: &mut w.omega,
            },
        );
        w.header.flags = flags::VALID;
        w.trajectory_id = self.trajectory_id;
        w.n_points = fill.n_points as u32;
        w.dt = self.dt;
        w.t0 = t0;
        w.finished = u32::from(fill.finished);
        out.trajectory = Some(w);
    }
}

impl PlannerNode {
    /// The arm reference for the next tick and the scheduled mode request.
    fn step_arm(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
        let Some(arm) = &self.arm else {
            return;
        };
        if self.arm_center.is_none() {
            if let Some(s) = bus
                .arm_state
                .filter(|s| s.header.is_valid() && s.n_joints as usize >= JACO2_JOINTS)
            {
                let mut q = [0.0; JACO2_JOINTS];
                q.copy_from_slice(&s.q[..JACO2_JOINTS]);
                self.arm_center = Some(q);
            }
        }
        let mut r = ArmReference::zeroed();
        r.header.flags = flags::VALID;
        let mut publish = false;
        if let (true, Some(center)) = (arm.reference.is_some(), self.arm_center) {
            // Used by the arm loop at the next tick (one hop).
            let t = (ctx.tick + 1) as f64 * TICK_S;
            let d = arm.reference.sample(t, &center);
            r.n_joints = JACO2_JOINTS as u32;
            r.t = t;
            r.q[..JACO2_JOINTS].copy_from_slice(&d.q);
            r.qd[..JACO2_JOINTS].copy_from_slice(&d.qd);
            r.qdd[..JACO2_JOINTS].copy_from_slice(&d.qdd);
            publish = true;
        }
        if let Some(task) = &self.task_trajectory {
            let tracking = bus
                .arm_status
                .filter(|s| s.header.is_valid())
                .and_then(|s| {
                    (s.mode == arm_control_mode::WHOLE_BODY_TRACKING).then_some(s.header.tick)
                });
            self.tracking_since = match (self.tracking_since, tracking) {
                (_, None) => None,
                (None, Some(since)) => Some(since),
                (kept, Some(_)) => kept,
            };
            if let Some(since) = self.tracking_since {
                // Trajectory time of the tick the arm loop uses it at.
                let t = (ctx.tick + 1).saturating_sub(since) as f64 * TICK_S;
                let d = task.at(t);
                r.ee_pose_valid = ee_reference::TASK_OFFSET;
                r.t = t;
                r.ee_pose = d.offset.into();
                r.ee_velocity = d.velocity.into();
                r.ee_acceleration = d.acceleration.into();
                r.ee_stopped = u32::from(d.stopped);
                publish = true;
            }
        }
        if publish {
            out.arm_reference = Some(r);
        }
        let now = etna_contracts::seconds_from_ticks(ctx.tick);
        let due = arm.mode_schedule.iter().rposition(|m| m.at_s <= now + 1e-9);
        if let Some(i) = due {
            if self.arm_request != Some(i) || ctx.tick.is_multiple_of(MODE_REPEAT_TICKS) {
                self.arm_request = Some(i);
                let mut c = ArmModeCmd::zeroed();
                c.header.flags = flags::VALID;
                c.mode = mode_value(arm.mode_schedule[i].mode);
                c.request_id = i as u32 + 1;
                out.arm_mode = Some(c);
            }
        }
    }
}
