//! Reference time τ of the tracking controller: the time at which the
//! trajectory is sampled, ξ_des(τ), instead of the scenario time t.
//!
//! Remark 1 stops the wheels while the measured steering is not consistent
//! with its setpoints. A reference that runs on meanwhile leaves the robot
//! behind, and with the NLC's K_x = 0.045 1/s (§4.2.2) the lag decays with a
//! time constant of about 22 s. Two departures from the thesis avoid it:
//!
//! - **Pre-steering**: τ stays 0 until the steering is consistent with the
//!   first command computed from the reference. The wait is defined on the
//!   steering status' own ticks, not on the controller's steps: τ runs from
//!   the first tick at which a status computed at least one controller
//!   period after the first command is consistent, however late the
//!   controller sees it.
//! - **Reference time scaling**: dτ/dt = s with s = 1 while the steering is
//!   consistent and s = 0 while Remark 1 holds the wheels, so the reference
//!   waits where the robot waits.
//!
//! τ is kept in whole ticks (s ∈ {0, 1}), so that with both options off it is
//! exactly the tick time and a run is byte-identical to one without the clock.

/// Which of the two departures are active (`[controller] pre_steering`,
/// `reference_time_scaling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReferenceClockOptions {
    /// Start τ only once the steering is consistent with the first reference.
    pub pre_steering: bool,
    /// Hold τ while Remark 1 holds the wheels.
    pub time_scaling: bool,
}

impl ReferenceClockOptions {
    /// `true` if τ may differ from the scenario time.
    pub fn any(&self) -> bool {
        self.pre_steering || self.time_scaling
    }
}

/// What the steering status says this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SteeringGate {
    /// A fresh status reports every wheel within the Remark 1 tolerance.
    pub consistent: bool,
    /// The tick that status was computed at.
    pub status_tick: u64,
    /// The first tick whose status counts for pre-steering: one controller
    /// period after the controller's first command, so that the steering
    /// step had that command (its setpoints follow the reference). `None`
    /// before the first command.
    pub counts_from: Option<u64>,
}

impl SteeringGate {
    /// No fresh status this step.
    pub const NO_STATUS: SteeringGate = SteeringGate {
        consistent: false,
        status_tick: 0,
        counts_from: None,
    };

    /// The status was computed at least one controller period after the first command.
    pub fn after_first_command(&self) -> bool {
        self.counts_from
            .is_some_and(|from| self.status_tick >= from)
    }
}

/// τ and its rate s of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceTime {
    /// τ, s.
    pub tau: f64,
    /// s = dτ/dt over the step that led here, in [0, 1].
    pub scaling: f64,
}

/// The reference clock: advances τ by s·Δt at every controller step.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceClock {
    options: ReferenceClockOptions,
    started: bool,
    /// Pre-steering: status tick of the first of the consistent statuses
    /// seen at every step since (after the first command, with a command).
    consistent_since: Option<u64>,
    last_tick: Option<u64>,
    tau_ticks: u64,
    ticks_per_s: f64,
}

impl ReferenceClock {
    /// A clock at τ = 0 on a graph clock of `ticks_per_s` ticks per second.
    pub fn new(options: ReferenceClockOptions, ticks_per_s: f64) -> Self {
        Self {
            options,
            started: !options.pre_steering,
            consistent_since: None,
            last_tick: None,
            tau_ticks: 0,
            ticks_per_s,
        }
    }

    /// τ after the last step, s.
    pub fn tau(&self) -> f64 {
        self.tau_ticks as f64 / self.ticks_per_s
    }

    /// `true` once pre-steering is over (always with pre-steering off).
    pub fn started(&self) -> bool {
        self.started
    }

    /// Resumes at τ = `tau_s` at `tick`, pre-steering over: a controller
    /// restarted mid-run takes the reference time its predecessor reached
    /// (the planner's window starts at it) instead of going back to the
    /// start of the trajectory.
    pub fn resume(&mut self, tick: u64, tau_s: f64) {
        self.started = true;
        self.last_tick = Some(tick);
        self.tau_ticks = (tau_s.max(0.0) * self.ticks_per_s).round() as u64;
    }

    /// Advances to `tick`. `tracking` says whether the controller computes a
    /// command this step (reference and feedback present): without one the
    /// wheels stand still, so a scaled clock holds. With both options off τ
    /// is the tick time whatever the inputs.
    ///
    /// Pre-steering ends at the first step whose status is consistent and
    /// counts (computed from `counts_from` on). τ = 0 at the tick from
    /// which the steering is known to have been consistent: `counts_from`
    /// if an earlier step already saw it consistent (and every step since,
    /// each with a command), else the status' own tick; at this step τ is
    /// the ticks since then. So τ's start does not depend on where the
    /// controller's steps fall: a controller whose step after the first
    /// command came early (a late first step), or saw the status of the
    /// tick before, starts τ at the same tick as one that saw the status
    /// at `counts_from` itself. (The rover drives from the first command
    /// whenever the steering is already consistent, so a later start would
    /// leave it ahead of ξ_des(τ) by the difference, which the NLC removes
    /// only over tens of seconds.)
    pub fn step(&mut self, tick: u64, tracking: bool, steering: SteeringGate) -> ReferenceTime {
        // The first step accounts for the time since the graph started.
        let elapsed = tick.saturating_sub(self.last_tick.unwrap_or(0));
        self.last_tick = Some(tick);
        if !self.options.any() {
            self.tau_ticks += elapsed;
            return self.time(1.0);
        }
        if !self.started {
            if !(tracking && steering.consistent && steering.counts_from.is_some()) {
                self.consistent_since = None;
                return self.time(0.0);
            }
            let since = *self.consistent_since.get_or_insert(steering.status_tick);
            let Some(from) = steering
                .counts_from
                .filter(|_| steering.after_first_command())
            else {
                return self.time(0.0);
            };
            self.started = true;
            self.tau_ticks = tick.saturating_sub(from.max(since));
            return self.time(if self.tau_ticks > 0 { 1.0 } else { 0.0 });
        }
        let runs = !self.options.time_scaling || (tracking && steering.consistent);
        if !runs {
            return self.time(0.0);
        }
        self.tau_ticks += elapsed;
        self.time(1.0)
    }

    fn time(&self, scaling: f64) -> ReferenceTime {
        ReferenceTime {
            tau: self.tau(),
            scaling,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A status of `tick` after the first command (counted from tick 0).
    fn status(consistent: bool, tick: u64) -> SteeringGate {
        SteeringGate {
            consistent,
            status_tick: tick,
            counts_from: Some(0),
        }
    }

    /// Straight and consistent, but from before the first command.
    fn not_yet(tick: u64) -> SteeringGate {
        SteeringGate {
            consistent: true,
            status_tick: tick,
            counts_from: None,
        }
    }

    #[test]
    fn a_resumed_clock_continues_from_the_given_time_without_pre_steering() {
        let mut c = clock(true, true);
        c.resume(5000, 3.2);
        assert!(c.started());
        // No jump for the ticks before the resume; it runs on from 3.2 s.
        assert_eq!(c.step(5000, true, status(false, 5000)).tau, 3.2);
        let t = c.step(5010, true, status(true, 5010)).tau;
        assert!((t - 3.21).abs() < 1e-12, "{t}");
        // Held while the steering is not consistent (time scaling).
        assert!((c.step(5020, true, status(false, 5020)).tau - 3.21).abs() < 1e-12);
    }

    fn clock(pre_steering: bool, time_scaling: bool) -> ReferenceClock {
        ReferenceClock::new(
            ReferenceClockOptions {
                pre_steering,
                time_scaling,
            },
            1000.0,
        )
    }

    #[test]
    fn without_options_tau_is_the_tick_time() {
        let mut c = clock(false, false);
        assert_eq!(c.step(40, false, status(false, 40)).tau, 0.040);
        assert_eq!(c.step(60, true, status(false, 60)).tau, 0.060);
        let r = c.step(1060, false, not_yet(1060));
        assert_eq!((r.tau, r.scaling), (1.060, 1.0));
    }

    #[test]
    fn pre_steering_waits_for_a_consistent_status_after_the_first_command() {
        let mut c = clock(true, false);
        assert_eq!(c.step(0, true, not_yet(0)).tau, 0.0);
        for tick in (20..=200).step_by(20) {
            let r = c.step(tick, true, status(false, tick));
            assert_eq!((r.tau, r.scaling), (0.0, 0.0), "tick {tick}");
        }
        assert!(!c.started());
        // Consistent at tick 220: τ starts from 0 there, then runs whatever the steering does.
        assert_eq!(c.step(220, true, status(true, 220)).tau, 0.0);
        assert!(c.started());
        assert_eq!(c.step(240, true, status(false, 240)).tau, 0.020);
        assert_eq!(c.step(260, false, status(false, 260)).tau, 0.040);
    }

    #[test]
    fn time_scaling_holds_tau_while_the_wheels_are_held() {
        let mut c = clock(false, true);
        assert_eq!(c.step(0, true, status(true, 0)).tau, 0.0);
        assert_eq!(c.step(20, true, status(true, 20)).tau, 0.020);
        let held = c.step(40, true, status(false, 40));
        assert_eq!((held.tau, held.scaling), (0.020, 0.0));
        // No command (no reference or stale feedback): the wheels stand still too.
        assert_eq!(c.step(60, false, status(true, 60)).tau, 0.020);
        let r = c.step(80, true, status(true, 80));
        assert_eq!((r.tau, r.scaling), (0.040, 1.0));
    }

    #[test]
    fn both_options_hold_tau_at_zero_then_scale() {
        let mut c = clock(true, true);
        assert_eq!(c.step(0, true, status(false, 0)).tau, 0.0);
        assert_eq!(c.step(20, true, status(true, 20)).tau, 0.0);
        assert_eq!(c.step(40, true, status(true, 40)).tau, 0.020);
        assert_eq!(c.step(60, true, status(false, 60)).tau, 0.020);
        assert_eq!(c.step(80, true, status(true, 80)).tau, 0.040);
    }

    /// The ticks τ has run for at each step of a controller with the first
    /// command at `first`, pre-steering counting statuses from `first + 20`,
    /// stepping at `steps` and seeing the status of `tick - status_age`,
    /// consistent from `consistent_from` on. `None` while τ has not started.
    fn tau_ticks(
        first: u64,
        steps: &[u64],
        status_age: u64,
        consistent_from: u64,
    ) -> Vec<(u64, Option<u64>)> {
        let mut c = clock(true, true);
        let mut commanded = false;
        steps
            .iter()
            .map(|&tick| {
                let status_tick = tick - status_age;
                let gate = SteeringGate {
                    consistent: status_tick >= consistent_from,
                    status_tick,
                    // The controller records its first command after the step.
                    counts_from: commanded.then_some(first + 20),
                };
                commanded |= tick >= first;
                let r = c.step(tick, true, gate);
                let ticks = (r.tau * 1000.0).round() as u64;
                (tick, c.started().then_some(ticks))
            })
            .collect()
    }

    /// Once started, τ is the time since `start`: the same reference time at the same tick.
    fn assert_runs_from(run: &[(u64, Option<u64>)], start: u64) {
        assert!(
            run.iter().any(|(_, t)| t.is_some()),
            "never started: {run:?}"
        );
        for &(tick, ticks) in run {
            if let Some(ticks) = ticks {
                assert_eq!(ticks, tick - start, "at tick {tick}: {run:?}");
            } else {
                assert!(tick < start + 20, "still waiting at {tick}: {run:?}");
            }
        }
    }

    #[test]
    fn a_straight_start_runs_tau_from_one_period_after_the_first_command_whatever_the_steps() {
        // The steering is consistent throughout (straight start): τ = 0 at
        // tick 120, one controller period after the first command at 100,
        // wherever the controller's steps fall relative to it.
        let on_grid: Vec<u64> = (100..=300).step_by(20).collect();
        // A late first step (8 ms), the rest on the process' own grid.
        let late_first: Vec<u64> = [100].into_iter().chain((111..=311).step_by(20)).collect();
        // Every step reads the HAL tick before the grid's.
        let early: Vec<u64> = [100].into_iter().chain((119..=319).step_by(20)).collect();
        for (name, steps, status_age) in [
            ("lockstep (status of the tick before)", &on_grid, 1),
            ("realtime, status of the same tick", &on_grid, 0),
            ("realtime, late first step", &late_first, 1),
            ("realtime, steps a tick early", &early, 0),
        ] {
            let run = tau_ticks(100, steps, status_age, 0);
            eprintln!("{name}: {run:?}");
            assert_runs_from(&run, 120);
        }
    }

    #[test]
    fn a_curved_start_runs_tau_from_the_first_consistent_status_seen() {
        // The steering turns until tick 300: τ runs from the tick of the
        // first consistent status the controller saw (not before: the
        // wheels were held until the steering was consistent).
        let lockstep = tau_ticks(100, &(100..=500).step_by(20).collect::<Vec<_>>(), 1, 300);
        assert_runs_from(&lockstep, 319);
        let realtime = tau_ticks(100, &(111..=511).step_by(20).collect::<Vec<_>>(), 0, 300);
        assert_runs_from(&realtime, 311);
    }

    #[test]
    fn a_step_without_a_command_or_an_inconsistent_status_restarts_the_wait() {
        let mut c = clock(true, true);
        let gate = |consistent, status_tick| SteeringGate {
            consistent,
            status_tick,
            counts_from: Some(120),
        };
        c.step(100, true, not_yet(99));
        // Consistent at 110, but the next step has no command (the wheels stop).
        c.step(111, true, gate(true, 110));
        c.step(131, false, gate(true, 130));
        let r = c.step(151, true, gate(true, 150));
        assert_eq!(r.tau, 0.001, "runs from the status of 150, not from 120");
        let mut c = clock(true, true);
        c.step(100, true, not_yet(99));
        c.step(111, true, gate(true, 110));
        c.step(131, true, gate(false, 130));
        assert_eq!(c.step(151, true, gate(true, 150)).tau, 0.001);
        // Consistent at every step: from 120.
        let mut c = clock(true, true);
        c.step(100, true, not_yet(99));
        c.step(111, true, gate(true, 110));
        let r = c.step(131, true, gate(true, 130));
        assert_eq!((r.tau, r.scaling), (0.011, 1.0));
    }
}
