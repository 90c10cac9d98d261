//! Reference time τ of the tracking controller: the time at which the
//! trajectory is sampled, ξ_des(τ), instead of the scenario time t.
//!
//! Remark 1 stops the wheels while the measured steering is not consistent
//! with its setpoints. A reference that runs on meanwhile leaves the robot
//! behind, and with the NLC's K_x = 0.045 1/s (§4.2.2) the lag decays with a
//! time constant of about 22 s. Two departures from the thesis avoid it:
//!
//! - **Pre-steering**: τ stays 0 until the steering is consistent with the
//!   first command computed from the reference.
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
    /// That status was computed after the first command of the controller
    /// reached the steering loop (its setpoints follow the reference).
    pub after_first_command: bool,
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
    pub fn step(&mut self, tick: u64, tracking: bool, steering: SteeringGate) -> ReferenceTime {
        // The first step accounts for the time since the graph started.
        let elapsed = tick.saturating_sub(self.last_tick.unwrap_or(0));
        self.last_tick = Some(tick);
        if !self.options.any() {
            self.tau_ticks += elapsed;
            return self.time(1.0);
        }
        if !self.started {
            self.started = tracking && steering.consistent && steering.after_first_command;
            return self.time(0.0);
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

    const CONSISTENT: SteeringGate = SteeringGate {
        consistent: true,
        after_first_command: true,
    };
    const TURNING: SteeringGate = SteeringGate {
        consistent: false,
        after_first_command: true,
    };
    /// Straight and consistent, but from before the first command.
    const NOT_YET: SteeringGate = SteeringGate {
        consistent: true,
        after_first_command: false,
    };

    #[test]
    fn a_resumed_clock_continues_from_the_given_time_without_pre_steering() {
        let mut c = clock(true, true);
        c.resume(5000, 3.2);
        assert!(c.started());
        // No jump for the ticks before the resume; it runs on from 3.2 s.
        assert_eq!(c.step(5000, true, TURNING).tau, 3.2);
        let t = c.step(5010, true, CONSISTENT).tau;
        assert!((t - 3.21).abs() < 1e-12, "{t}");
        // Held while the steering is not consistent (time scaling).
        assert!((c.step(5020, true, TURNING).tau - 3.21).abs() < 1e-12);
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
        assert_eq!(c.step(40, false, TURNING).tau, 0.040);
        assert_eq!(c.step(60, true, TURNING).tau, 0.060);
        let r = c.step(1060, false, NOT_YET);
        assert_eq!((r.tau, r.scaling), (1.060, 1.0));
    }

    #[test]
    fn pre_steering_waits_for_a_consistent_status_after_the_first_command() {
        let mut c = clock(true, false);
        assert_eq!(c.step(0, true, NOT_YET).tau, 0.0);
        for tick in (20..=200).step_by(20) {
            let r = c.step(tick, true, TURNING);
            assert_eq!((r.tau, r.scaling), (0.0, 0.0), "tick {tick}");
        }
        assert!(!c.started());
        // Consistent at tick 220: τ starts from 0 there, then runs whatever the steering does.
        assert_eq!(c.step(220, true, CONSISTENT).tau, 0.0);
        assert!(c.started());
        assert_eq!(c.step(240, true, TURNING).tau, 0.020);
        assert_eq!(c.step(260, false, TURNING).tau, 0.040);
    }

    #[test]
    fn time_scaling_holds_tau_while_the_wheels_are_held() {
        let mut c = clock(false, true);
        assert_eq!(c.step(0, true, CONSISTENT).tau, 0.0);
        assert_eq!(c.step(20, true, CONSISTENT).tau, 0.020);
        let held = c.step(40, true, TURNING);
        assert_eq!((held.tau, held.scaling), (0.020, 0.0));
        // No command (no reference or stale feedback): the wheels stand still too.
        assert_eq!(c.step(60, false, CONSISTENT).tau, 0.020);
        let r = c.step(80, true, CONSISTENT);
        assert_eq!((r.tau, r.scaling), (0.040, 1.0));
    }

    #[test]
    fn both_options_hold_tau_at_zero_then_scale() {
        let mut c = clock(true, true);
        assert_eq!(c.step(0, true, TURNING).tau, 0.0);
        assert_eq!(c.step(20, true, CONSISTENT).tau, 0.0);
        assert_eq!(c.step(40, true, CONSISTENT).tau, 0.020);
        assert_eq!(c.step(60, true, TURNING).tau, 0.020);
        assert_eq!(c.step(80, true, CONSISTENT).tau, 0.040);
    }
}
