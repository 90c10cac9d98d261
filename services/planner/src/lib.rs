//! Node of the OBC planner: publishes a window of the reference trajectory
//! (TRAJECTORY_POINTS samples from now) at its rate.
//!
//! "Now" is the tick time, or, when the tracking controller owns the
//! reference clock (`[controller] pre_steering` / `reference_time_scaling`
//! with the NLC or the velocity-level passivity controller), the newest
//! reference time τ of `etna/obc/tracking` (0 before the first one): τ only
//! advances by the controller's steps, so it stays inside the window.

use etna_contracts::{flags, Sample, SourceId, Trajectory as TrajectorySample, TRAJECTORY_POINTS};
use etna_control::trajectory::{fill_window, Trajectory, WindowMut};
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
        Ok(Self {
            trajectory: s.trajectory.clone(),
            period,
            dt: config.window_dt_s,
            trajectory_id: 1,
            follows_reference_time: controller.follows_reference_clock(),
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
        if self.follows_reference_time {
            TopicSet::of(&[Topic::tracking])
        } else {
            TopicSet::EMPTY
        }
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::trajectory])
    }
    fn period_ticks(&self) -> u64 {
        self.period
    }

    fn step(&mut self, ctx: &StepContext, bus: &Bus, out: &mut Outbox) {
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
