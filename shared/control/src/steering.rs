//! Core of the RTC steering position loop: steering setpoints from a body
//! velocity (2.7) or a steering reference (β, κ, ν) (2.16), with wheel-flip
//! selection, setpoint holding near the singularity and the consistency
//! check of Remark 1 (§2.1.4).
//!
//! The drives position-control the steering (Table 2.2: ±150°, ±80 °/s), so
//! this core only chooses setpoints; it does not rate-limit them. The
//! `consistent` flag tells the wheel interface when the measured steering has
//! caught up, see [`crate::wheel_velocity`].

use crate::parameter::{non_negative, positive, InvalidParameter};
use etna_model::platform::velocity_kinematics::{
    wheel_steering, wheel_steering_from_parameters, BodyVelocity, SteeringParameters,
};
use etna_model::platform::{PlatformModel, N_WHEELS};
use serde::Deserialize;
use std::f64::consts::PI;

/// Configuration of the steering position loop.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteeringLoopConfig {
    /// The steering is consistent when every |φ_meas − φ_setpoint| is at most
    /// this, deg. Default 2°: well above the position noise of the drives,
    /// and the lateral slip it permits (sin 2° ≈ 3.5 % of the wheel speed) is
    /// small against the slip the thesis measures on soil (§4.1).
    pub consistency_tolerance_deg: f64,
    /// A wheel whose commanded speed |v_w,i| (2.8) is below this holds its
    /// previous setpoint, m/s. Default 0.005 m/s (a tenth of the slowest
    /// thesis trajectory, Exp. 3.6): below it atan2 of (2.7) is dominated by
    /// numerical noise and the wheel would swing around for no motion.
    pub hold_speed: f64,
    /// For a (β, κ, ν) reference, a wheel whose speed per unit ν,
    /// |(sin β + l_x κ, cos β − l_y κ)| of (2.17), is below this sits at the
    /// ICR and holds its setpoint (dimensionless). Default 0.01. The test is
    /// per unit ν so that the steering can be positioned while ν = 0.
    pub hold_speed_per_nu: f64,
    /// A velocity command or steering reference older than this is stale:
    /// the steering holds its setpoints, s. Default 0.04 s, two periods of
    /// the 50 Hz tracking controller (the watchdog bound of issue 16; the
    /// graph checks it against the producer's rate). Applied by the
    /// steering loop's node; the core only sees the command it chose.
    pub command_timeout_s: f64,
}

impl Default for SteeringLoopConfig {
    fn default() -> Self {
        Self {
            consistency_tolerance_deg: 2.0,
            hold_speed: 0.005,
            hold_speed_per_nu: 0.01,
            command_timeout_s: 0.04,
        }
    }
}

impl SteeringLoopConfig {
    /// Checks every value; the error names the key.
    pub fn validate(&self) -> Result<(), InvalidParameter> {
        positive("consistency_tolerance_deg", self.consistency_tolerance_deg)?;
        non_negative("hold_speed", self.hold_speed)?;
        non_negative("hold_speed_per_nu", self.hold_speed_per_nu)?;
        // One 1 kHz cycle: a shorter timeout makes every command stale.
        const ONE_CYCLE_S: f64 = 1e-3;
        if !(self.command_timeout_s.is_finite() && self.command_timeout_s >= ONE_CYCLE_S) {
            return Err(InvalidParameter::new(
                "command_timeout_s",
                format!(
                    "must be ≥ {ONE_CYCLE_S} s (one cycle), got {}",
                    self.command_timeout_s
                ),
            ));
        }
        Ok(())
    }
}

/// What the steering should realise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SteeringCommand {
    /// Commanded body velocity (v_x, v_y, ω); angles from (2.7).
    BodyVelocity(BodyVelocity),
    /// Steering reference (β, κ, ν) of the whole-body controller; angles from (2.16).
    Parameters(SteeringParameters),
}

/// Output of one step of the steering loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteeringOutput {
    /// Steering setpoint per wheel, rad, within the steering limit.
    pub setpoint: [f64; N_WHEELS],
    /// +1, or −1 where the setpoint is the flipped (φ ± π) solution and the
    /// wheel must roll backwards.
    pub direction: [f64; N_WHEELS],
    /// max_i |φ_meas,i − φ_setpoint,i|, rad (∞ if a measurement is not finite).
    pub max_error: f64,
    /// Every wheel within the consistency tolerance (Remark 1).
    pub consistent: bool,
    /// At least one wheel holds its previous setpoint (see `held`).
    pub holding: bool,
    /// Per wheel: the setpoint was held instead of recomputed.
    pub held: [bool; N_WHEELS],
}

/// Steering position loop core: immutable geometry plus the held setpoints.
#[derive(Debug, Clone, PartialEq)]
pub struct SteeringPositionLoop {
    model: PlatformModel,
    tolerance: f64,
    hold_speed: f64,
    hold_speed_per_nu: f64,
    setpoint: [f64; N_WHEELS],
    direction: [f64; N_WHEELS],
    initialised: bool,
}

/// Chooses among φ + kπ (k = −2…2; odd k flips the rolling direction) the
/// candidate with |candidate| ≤ `limit` closest to `reference`. Returns
/// (setpoint, direction). Ties go to the unflipped candidate. With a limit of
/// at least π/2 (checked by `PlatformModel`) a candidate always exists.
pub fn select_steering_candidate(phi: f64, reference: f64, limit: f64) -> (f64, f64) {
    let mut best = (phi.clamp(-limit, limit), 1.0);
    let mut best_travel = f64::INFINITY;
    // Even k first so that an exact tie keeps the forward-rolling wheel.
    for k in [0i32, -2, 2, -1, 1] {
        let candidate = phi + f64::from(k) * PI;
        if candidate.abs() > limit + 1e-12 {
            continue;
        }
        let travel = (candidate - reference).abs();
        if travel < best_travel - 1e-12 {
            best_travel = travel;
            best = (
                candidate.clamp(-limit, limit),
                if k % 2 == 0 { 1.0 } else { -1.0 },
            );
        }
    }
    best
}

impl SteeringPositionLoop {
    /// Builds the loop for a platform; no setpoint is held until the first step.
    pub fn new(
        model: &PlatformModel,
        config: &SteeringLoopConfig,
    ) -> Result<Self, InvalidParameter> {
        config.validate()?;
        Ok(Self {
            model: model.clone(),
            tolerance: config.consistency_tolerance_deg.to_radians(),
            hold_speed: config.hold_speed,
            hold_speed_per_nu: config.hold_speed_per_nu,
            setpoint: [0.0; N_WHEELS],
            direction: [1.0; N_WHEELS],
            initialised: false,
        })
    }

    /// Forgets the held setpoints (the next step starts from the measurement).
    pub fn reset(&mut self) {
        self.initialised = false;
    }

    /// The consistency tolerance, rad.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// One cycle: new setpoints for `command`, given the measured steering angles (rad).
    pub fn step(
        &mut self,
        command: &SteeringCommand,
        measured: &[f64; N_WHEELS],
    ) -> SteeringOutput {
        let limit = self.model.limits.steering_angle;
        if !self.initialised {
            for (s, m) in self.setpoint.iter_mut().zip(measured) {
                *s = if m.is_finite() {
                    m.clamp(-limit, limit)
                } else {
                    0.0
                };
            }
            self.direction = [1.0; N_WHEELS];
            self.initialised = true;
        }

        // Wheel directions and a per-wheel "moving enough to define φ" test.
        let mut angle = [0.0; N_WHEELS];
        let mut defined = [false; N_WHEELS];
        match command {
            SteeringCommand::BodyVelocity(v) if v.iter().all(|x| x.is_finite()) => {
                for (i, w) in wheel_steering(&self.model, v).iter().enumerate() {
                    angle[i] = w.angle;
                    defined[i] = w.speed >= self.hold_speed && w.speed > 0.0;
                }
            }
            SteeringCommand::Parameters(p)
                if p.beta.is_finite() && p.kappa.is_finite() && p.nu.is_finite() =>
            {
                let unit = SteeringParameters {
                    nu: if p.nu < 0.0 { -1.0 } else { 1.0 },
                    ..*p
                };
                for (i, w) in wheel_steering_from_parameters(&self.model, &unit)
                    .iter()
                    .enumerate()
                {
                    angle[i] = w.angle;
                    defined[i] = w.speed >= self.hold_speed_per_nu && w.speed > 0.0;
                }
            }
            // A non-finite command never moves the steering.
            _ => {}
        }

        let mut held = [false; N_WHEELS];
        let mut max_error = 0.0f64;
        for i in 0..N_WHEELS {
            if defined[i] {
                let reference = if measured[i].is_finite() {
                    measured[i]
                } else {
                    self.setpoint[i]
                };
                let (s, d) = select_steering_candidate(angle[i], reference, limit);
                self.setpoint[i] = s;
                self.direction[i] = d;
            } else {
                held[i] = true;
            }
            let e = (measured[i] - self.setpoint[i]).abs();
            max_error = if e.is_finite() {
                max_error.max(e)
            } else {
                f64::INFINITY
            };
        }
        SteeringOutput {
            setpoint: self.setpoint,
            direction: self.direction,
            max_error,
            consistent: max_error <= self.tolerance,
            holding: held.iter().any(|&h| h),
            held,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn lru_loop() -> SteeringPositionLoop {
        SteeringPositionLoop::new(&PlatformModel::lru(), &SteeringLoopConfig::default()).unwrap()
    }

    #[test]
    fn defaults_are_documented_values_and_parse_with_deny_unknown_fields() {
        let c = SteeringLoopConfig::default();
        assert_eq!(c.consistency_tolerance_deg, 2.0);
        let parsed: SteeringLoopConfig = etna_config::parse_toml(
            std::path::Path::new("s.toml"),
            "consistency_tolerance_deg = 3.0\n",
        )
        .unwrap();
        assert_eq!(parsed.consistency_tolerance_deg, 3.0);
        assert_eq!(parsed.hold_speed, c.hold_speed);
        let err = etna_config::parse_toml::<SteeringLoopConfig>(
            std::path::Path::new("s.toml"),
            "hold_sped = 1.0\n",
        )
        .unwrap_err();
        assert_eq!(err.line, Some(1));
        let bad = SteeringLoopConfig {
            consistency_tolerance_deg: -1.0,
            ..c
        };
        assert_eq!(bad.validate().unwrap_err().key, "consistency_tolerance_deg");
    }

    #[test]
    fn candidate_selection_minimises_travel_within_the_limit() {
        let limit = 150f64.to_radians();
        // Driving backwards (φ = π) from 0: flipping to 0 and rolling backwards.
        assert_eq!(select_steering_candidate(PI, 0.0, limit), (0.0, -1.0));
        // φ = 100° from 120°: unflipped is closest.
        let (s, d) = select_steering_candidate(100f64.to_radians(), 120f64.to_radians(), limit);
        assert!((s - 100f64.to_radians()).abs() < 1e-12 && d == 1.0);
        // φ = 100° from −60°: −80° (flipped) is 20° away, 100° is 160° away.
        let (s, d) = select_steering_candidate(100f64.to_radians(), -60f64.to_radians(), limit);
        assert!((s + 80f64.to_radians()).abs() < 1e-12 && d == -1.0);
        // φ = −170° is outside ±150°: only the flip (10°) is admissible even from −140°.
        let (s, d) = select_steering_candidate(-170f64.to_radians(), -140f64.to_radians(), limit);
        assert!((s - 10f64.to_radians()).abs() < 1e-12 && d == -1.0);
        // Exact tie (±90° from 0): the forward-rolling wheel wins.
        let (s, d) = select_steering_candidate(FRAC_PI_2, 0.0, limit);
        assert!((s - FRAC_PI_2).abs() < 1e-12 && d == 1.0);
    }

    #[test]
    fn backwards_driving_flips_every_wheel_and_is_consistent_at_zero() {
        let mut l = lru_loop();
        let out = l.step(&SteeringCommand::BodyVelocity([-0.3, 0.0, 0.0]), &[0.0; 4]);
        assert_eq!(out.setpoint, [0.0; 4]);
        assert_eq!(out.direction, [-1.0; 4]);
        assert!(out.consistent && !out.holding);
        assert_eq!(out.max_error, 0.0);
    }

    #[test]
    fn consistency_follows_the_tolerance() {
        let mut l = lru_loop();
        let cmd = SteeringCommand::BodyVelocity([0.0, 0.3, 0.0]);
        let far = l.step(&cmd, &[0.0; 4]);
        assert!(!far.consistent);
        assert!((far.max_error - FRAC_PI_2).abs() < 1e-12);
        let m = FRAC_PI_2 - 1.9f64.to_radians();
        let near = l.step(&cmd, &[m, FRAC_PI_2, FRAC_PI_2, FRAC_PI_2]);
        assert!(near.consistent, "{near:?}");
        let off = l.step(
            &cmd,
            &[
                FRAC_PI_2 - 2.1f64.to_radians(),
                FRAC_PI_2,
                FRAC_PI_2,
                FRAC_PI_2,
            ],
        );
        assert!(!off.consistent);
    }

    #[test]
    fn zero_velocity_holds_the_previous_setpoint() {
        let mut l = lru_loop();
        let turn = l.step(&SteeringCommand::BodyVelocity([0.0, 0.0, 0.5]), &[0.0; 4]);
        assert!(!turn.holding);
        let measured = turn.setpoint;
        let stop = l.step(&SteeringCommand::BodyVelocity([0.0, 0.0, 0.0]), &measured);
        assert!(stop.holding && stop.held.iter().all(|&h| h));
        assert_eq!(stop.setpoint, turn.setpoint);
        assert_eq!(stop.direction, turn.direction);
        assert!(stop.consistent);
        // A non-finite command holds as well.
        let nan = l.step(
            &SteeringCommand::BodyVelocity([f64::NAN, 0.0, 0.0]),
            &measured,
        );
        assert!(nan.holding);
        assert_eq!(nan.setpoint, turn.setpoint);
    }

    #[test]
    fn first_step_at_standstill_holds_the_measured_angles() {
        let mut l = lru_loop();
        let meas = [0.1, -0.2, 0.3, 3.0];
        let out = l.step(&SteeringCommand::BodyVelocity([0.0; 3]), &meas);
        // 3.0 rad > 150°: clamped to the limit.
        assert_eq!(&out.setpoint[..3], &meas[..3]);
        assert!((out.setpoint[3] - 150f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn parameter_reference_positions_the_steering_at_zero_nu() {
        let mut l = lru_loop();
        let p = SteeringParameters {
            beta: 0.0,
            kappa: 1.0,
            nu: 0.0,
        };
        let out = l.step(&SteeringCommand::Parameters(p), &[0.0; 4]);
        assert!(!out.holding);
        // FL (0.35, 0.33): atan2(0.35, 0.67); RL (−0.35, 0.33): atan2(−0.35, 0.67).
        assert!((out.setpoint[0] - 0.35f64.atan2(0.67)).abs() < 1e-12);
        assert!((out.setpoint[2] + 0.35f64.atan2(0.67)).abs() < 1e-12);
        // The same (β, κ) with ν < 0 drives the same wheels backwards.
        let back = l.step(
            &SteeringCommand::Parameters(SteeringParameters { nu: -0.2, ..p }),
            &out.setpoint,
        );
        assert_eq!(back.direction, [-1.0; 4]);
        for i in 0..4 {
            assert!((back.setpoint[i] - out.setpoint[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn wheel_at_the_icr_holds() {
        let mut l = lru_loop();
        // ICR at the FL wheel (0.35, 0.33): β = atan2(−0.35, 0.33) + … choose
        // κ = 1/|p| and β ⟂ p so that sin β + l_x κ = 0 and cos β − l_y κ = 0.
        let (lx, ly) = (0.35f64, 0.33f64);
        let r = lx.hypot(ly);
        let p = SteeringParameters {
            beta: (-lx).atan2(ly),
            kappa: 1.0 / r,
            nu: 0.1,
        };
        let out = l.step(&SteeringCommand::Parameters(p), &[0.0; 4]);
        assert_eq!(out.held, [true, false, false, false]);
    }
}
