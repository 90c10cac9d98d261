//! The end-effector trajectory of the whole-body tracking experiments,
//! relative to the pose at the switch into the mode: per task coordinate
//! (x, y, z, ψ, θ, ϕ) a quintic ramp plus a periodic part,
//!
//! ```text
//! Δx_i(t) = c_i t + r_i σ(t / T_r) + a_i (cos φ_i − cos(2π t / T_i + φ_i)),
//! σ(s) = 10 s³ − 15 s⁴ + 6 s⁵ (s clamped to [0, 1]),
//! ```
//!
//! (c_i a constant rate, e.g. Exp. 3.8's line at −5 cm/s) until `stop_s`,
//! after which every desired value stays where it was
//! (ẋ_des ≡ 0) and the end of the trajectory is signalled (§3.3.3).
//!
//! Exp. 3.7's trajectory (Fig. 3.12) is only given as a plot: periodic in
//! (x, y, z, ψ), "a 10 cm ramp in z" in the initial phase, the other
//! coordinates constant, translational speed up to 0.14 m/s. The scenario
//! `deploy/scenarios/exp3_7_*.toml` reconstructs it with this form.
//!
//! ```toml
//! [arm.whole_body_tracking.trajectory]
//! ramp_s = 5.0
//! ramp = [0.0, 0.0, 0.10, 0.0, 0.0, 0.0]
//! amplitude = [0.5, 0.3, 0.03, 0.25, 0.0, 0.0]
//! period_s = [25.0, 25.0, 12.5, 25.0, 25.0, 25.0]
//! phase = [0.0, 1.5708, 0.0, 1.5708, 0.0, 0.0]
//! stop_s = 60.0
//! ```

use super::kinematic_stability::M;
use crate::parameter::InvalidParameter;
use nalgebra::Vector6;
use serde::Deserialize;
use std::f64::consts::TAU;

/// Largest translation of x and y over the trajectory, m (the platform
/// carries the end effector that far).
pub const MAX_PLANAR_TRAVEL_M: f64 = 5.0;
/// Largest z travel, m (within the Jaco2's reach above the platform).
pub const MAX_HEIGHT_TRAVEL_M: f64 = 0.4;
/// Largest travel of pitch and roll, rad (away from the yaw-pitch-roll
/// singularity at ±90° pitch).
pub const MAX_TILT_TRAVEL_RAD: f64 = 0.8;

/// `[…trajectory]` of a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskTrajectoryConfig {
    /// T_r, s.
    pub ramp_s: f64,
    /// r_i: the offset the ramp reaches, m / rad.
    pub ramp: [f64; M],
    /// a_i, m / rad.
    pub amplitude: [f64; M],
    /// T_i, s.
    pub period_s: [f64; M],
    /// φ_i, rad.
    pub phase: [f64; M],
    /// c_i, a constant rate, m/s / rad/s (needs `stop_s`).
    pub velocity: [f64; M],
    /// The trajectory stops this long after the switch, s; `None`: runs
    /// until the mode is left.
    pub stop_s: Option<f64>,
    /// Largest translational speed |ṗ_des|, m/s (the LRU2's 0.5 m/s safety
    /// limit).
    pub max_speed: f64,
    /// Largest rate of any angle, rad/s.
    pub max_angular_rate: f64,
}

impl Default for TaskTrajectoryConfig {
    fn default() -> Self {
        Self {
            ramp_s: 1.0,
            ramp: [0.0; M],
            amplitude: [0.0; M],
            period_s: [20.0; M],
            phase: [0.0; M],
            velocity: [0.0; M],
            stop_s: None,
            max_speed: 0.5,
            max_angular_rate: 1.0,
        }
    }
}

/// Desired offsets from the anchor at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskTrajectorySample {
    /// Δx.
    pub offset: Vector6<f64>,
    /// ẋ_des.
    pub velocity: Vector6<f64>,
    /// ẍ_des.
    pub acceleration: Vector6<f64>,
    /// Past `stop_s`.
    pub stopped: bool,
}

/// Why a streamed trajectory sample was refused at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StreamedSampleFault {
    /// Missing, stale, or not a task offset.
    Missing,
    /// A value is NaN or infinite.
    NonFinite,
    /// The offset is beyond the reachable travel.
    Unreachable,
    /// The velocity is beyond `max_speed` or `max_angular_rate`.
    TooFast,
    /// The offset jumped further than the rate limits allow since the last
    /// accepted sample.
    Jump,
}

/// The trajectory (validated).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskTrajectory {
    config: TaskTrajectoryConfig,
}

fn ramp(s: f64) -> [f64; 3] {
    if !(0.0..1.0).contains(&s) {
        return [s.clamp(0.0, 1.0), 0.0, 0.0];
    }
    let (s2, s3) = (s * s, s * s * s);
    [
        10.0 * s3 - 15.0 * s2 * s2 + 6.0 * s3 * s2,
        30.0 * s2 - 60.0 * s3 + 30.0 * s2 * s2,
        60.0 * s - 180.0 * s2 + 120.0 * s3,
    ]
}

impl TaskTrajectory {
    /// Checks the configuration: finite values, positive times, travel and
    /// speeds within the limits (sampled over the ramp and two of the
    /// longest periods). The error names the key.
    pub fn new(config: &TaskTrajectoryConfig) -> Result<Self, InvalidParameter> {
        let c = config;
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(InvalidParameter::new(
                    key,
                    format!("must be finite and > 0, got {v}"),
                ))
            }
        };
        positive("ramp_s", c.ramp_s)?;
        positive("max_speed", c.max_speed)?;
        positive("max_angular_rate", c.max_angular_rate)?;
        for (key, values) in [
            ("ramp", &c.ramp),
            ("amplitude", &c.amplitude),
            ("phase", &c.phase),
            ("velocity", &c.velocity),
        ] {
            if let Some(x) = values.iter().find(|x| !x.is_finite()) {
                return Err(InvalidParameter::new(
                    key,
                    format!("must be finite, got {x}"),
                ));
            }
        }
        for t in c.period_s {
            positive("period_s", t)?;
        }
        if let Some(s) = c.stop_s {
            positive("stop_s", s)?;
        }
        let drift_s = match c.stop_s {
            Some(s) => s,
            None if c.velocity.iter().any(|v| *v != 0.0) => {
                return Err(InvalidParameter::new(
                    "velocity",
                    "a constant rate needs `stop_s`: the trajectory would travel without bound",
                ));
            }
            None => 0.0,
        };
        for i in 0..M {
            let travel =
                c.ramp[i].abs() + 2.0 * c.amplitude[i].abs() + c.velocity[i].abs() * drift_s;
            let (limit, what) = match i {
                0 | 1 => (MAX_PLANAR_TRAVEL_M, "m in x/y"),
                2 => (MAX_HEIGHT_TRAVEL_M, "m in z"),
                3 => (std::f64::consts::PI, "rad in yaw"),
                _ => (MAX_TILT_TRAVEL_RAD, "rad in pitch/roll"),
            };
            if travel > limit {
                return Err(InvalidParameter::new(
                    if c.velocity[i].abs() * drift_s
                        > c.ramp[i].abs().max(2.0 * c.amplitude[i].abs())
                    {
                        "velocity"
                    } else if c.ramp[i].abs() > c.amplitude[i].abs() {
                        "ramp"
                    } else {
                        "amplitude"
                    },
                    format!(
                        "coordinate {} travels up to {travel:.3}, beyond the reachable {limit} {what}",
                        i + 1
                    ),
                ));
            }
        }
        let out = Self { config: *c };
        let longest = c.period_s.iter().fold(0.0_f64, |a, b| a.max(*b));
        let horizon = c.ramp_s + 2.0 * longest;
        let n = 4000;
        for k in 0..=n {
            let s = out.at(horizon * k as f64 / n as f64);
            let v = s.velocity;
            let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if speed > c.max_speed {
                return Err(InvalidParameter::new(
                    "max_speed",
                    format!(
                        "the trajectory moves at {speed:.3} m/s, above max_speed {} m/s",
                        c.max_speed
                    ),
                ));
            }
            if let Some(w) = (3..M).map(|i| v[i].abs()).find(|w| *w > c.max_angular_rate) {
                return Err(InvalidParameter::new(
                    "max_angular_rate",
                    format!(
                        "an angle turns at {w:.3} rad/s, above max_angular_rate {} rad/s",
                        c.max_angular_rate
                    ),
                ));
            }
        }
        Ok(out)
    }

    /// The configuration.
    pub fn config(&self) -> &TaskTrajectoryConfig {
        &self.config
    }

    /// The largest translational speed over one sampled horizon, m/s.
    pub fn peak_speed(&self) -> f64 {
        let c = &self.config;
        let longest = c.period_s.iter().fold(0.0_f64, |a, b| a.max(*b));
        let horizon = c.ramp_s + 2.0 * longest;
        (0..=4000)
            .map(|k| {
                let v = self.at(horizon * k as f64 / 4000.0).velocity;
                (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
            })
            .fold(0.0, f64::max)
    }

    /// Checks a sample streamed by the OBC (`trajectory_source = "obc"`)
    /// against this configuration's limits: finite, within the reachable
    /// travel, within `max_speed` and `max_angular_rate`, and, against
    /// `previous` (the last accepted sample and its age `dt` s), no jump
    /// larger than those rates allow.
    pub fn check_streamed(
        &self,
        sample: &TaskTrajectorySample,
        previous: Option<(&TaskTrajectorySample, f64)>,
    ) -> Result<(), StreamedSampleFault> {
        let c = &self.config;
        let values = sample
            .offset
            .iter()
            .chain(sample.velocity.iter())
            .chain(sample.acceleration.iter());
        if values.clone().any(|v| !v.is_finite()) {
            return Err(StreamedSampleFault::NonFinite);
        }
        for i in 0..M {
            let limit = match i {
                0 | 1 => MAX_PLANAR_TRAVEL_M,
                2 => MAX_HEIGHT_TRAVEL_M,
                3 => std::f64::consts::PI,
                _ => MAX_TILT_TRAVEL_RAD,
            };
            if sample.offset[i].abs() > limit {
                return Err(StreamedSampleFault::Unreachable);
            }
        }
        let v = &sample.velocity;
        let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let slack = 1.0 + 1e-9;
        if speed > c.max_speed * slack || (3..M).any(|i| v[i].abs() > c.max_angular_rate * slack) {
            return Err(StreamedSampleFault::TooFast);
        }
        if let Some((p, dt)) = previous {
            let step = sample.offset - p.offset;
            let dt = dt.max(0.0);
            // Twice the limit rate over the sample interval, plus rounding.
            let translation = step.fixed_rows::<3>(0).norm();
            let rotation = step.fixed_rows::<3>(3).amax();
            if translation > 2.0 * c.max_speed * dt + 1e-9
                || rotation > 2.0 * c.max_angular_rate * dt + 1e-9
            {
                return Err(StreamedSampleFault::Jump);
            }
        }
        Ok(())
    }

    /// The sample at `t` s after the switch (t < 0 counts as 0).
    pub fn at(&self, t: f64) -> TaskTrajectorySample {
        let c = &self.config;
        let stopped = c.stop_s.is_some_and(|s| t >= s);
        let t = c.stop_s.map_or(t, |s| t.min(s)).max(0.0);
        let r = ramp(t / c.ramp_s);
        let mut out = TaskTrajectorySample {
            offset: Vector6::zeros(),
            velocity: Vector6::zeros(),
            acceleration: Vector6::zeros(),
            stopped,
        };
        for i in 0..M {
            let w = TAU / c.period_s[i];
            let (s, co) = (w * t + c.phase[i]).sin_cos();
            let a = c.amplitude[i];
            out.offset[i] = c.velocity[i] * t + c.ramp[i] * r[0] + a * (c.phase[i].cos() - co);
            if !stopped {
                out.velocity[i] = c.velocity[i] + c.ramp[i] * r[1] / c.ramp_s + a * w * s;
                out.acceleration[i] = c.ramp[i] * r[2] / (c.ramp_s * c.ramp_s) + a * w * w * co;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exp_3_7_like() -> TaskTrajectoryConfig {
        TaskTrajectoryConfig {
            ramp_s: 5.0,
            ramp: [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
            amplitude: [0.4, 0.25, 0.0, 0.2, 0.0, 0.0],
            period_s: [25.0; M],
            phase: [0.0, 1.0, 0.0, 0.5, 0.0, 0.0],
            stop_s: Some(40.0),
            ..TaskTrajectoryConfig::default()
        }
    }

    #[test]
    fn streamed_samples_are_checked_against_the_limits() {
        let tr = TaskTrajectory::new(&exp_3_7_like()).unwrap();
        let a = tr.at(10.0);
        let b = tr.at(10.001);
        assert_eq!(tr.check_streamed(&b, Some((&a, 0.001))), Ok(()));
        let mut nan = b;
        nan.acceleration[4] = f64::NAN;
        assert_eq!(
            tr.check_streamed(&nan, None),
            Err(StreamedSampleFault::NonFinite)
        );
        let mut far = b;
        far.offset[2] = 0.5;
        assert_eq!(
            tr.check_streamed(&far, None),
            Err(StreamedSampleFault::Unreachable)
        );
        let mut fast = b;
        fast.velocity[0] = 0.6;
        assert_eq!(
            tr.check_streamed(&fast, None),
            Err(StreamedSampleFault::TooFast)
        );
        let mut spin = b;
        spin.velocity[3] = 1.5;
        assert_eq!(
            tr.check_streamed(&spin, None),
            Err(StreamedSampleFault::TooFast)
        );
        // 2 cm in 1 ms is 20 m/s.
        let mut jump = b;
        jump.offset[1] += 0.02;
        assert_eq!(
            tr.check_streamed(&jump, Some((&a, 0.001))),
            Err(StreamedSampleFault::Jump)
        );
        assert_eq!(tr.check_streamed(&jump, Some((&a, 0.1))), Ok(()));
    }

    #[test]
    fn derivatives_match_central_differences() {
        let tr = TaskTrajectory::new(&exp_3_7_like()).unwrap();
        let h = 1e-5;
        for k in 0..200 {
            let t = 0.01 + 0.19 * k as f64;
            if (t - 40.0).abs() < 1e-3 || (t - 5.0).abs() < 1e-3 {
                continue;
            }
            let (a, b, c) = (tr.at(t - h), tr.at(t), tr.at(t + h));
            let v = (c.offset - a.offset) / (2.0 * h);
            let acc = (c.velocity - a.velocity) / (2.0 * h);
            assert!(
                (v - b.velocity).amax() < 1e-6,
                "t {t}: {v} vs {}",
                b.velocity
            );
            assert!((acc - b.acceleration).amax() < 1e-5, "t {t}");
        }
    }

    #[test]
    fn starts_at_the_anchor_at_rest_and_stops_holding_the_last_value() {
        let tr = TaskTrajectory::new(&exp_3_7_like()).unwrap();
        let s0 = tr.at(0.0);
        assert!(s0.offset.amax() < 1e-15);
        // φ_i ≠ 0 gives a start velocity a ω sin φ; the ramp's is zero.
        assert_eq!(s0.velocity[2], 0.0);
        let end = tr.at(40.0);
        let later = tr.at(55.0);
        assert!(end.stopped && later.stopped && !tr.at(39.9).stopped);
        assert_eq!(end.offset, later.offset);
        assert_eq!(later.velocity, Vector6::zeros());
        assert!((tr.at(20.0).offset[2] - 0.1).abs() < 1e-12, "ramp reached");
        let peak = tr.peak_speed();
        assert!(peak > 0.1 && peak < 0.14, "peak {peak} m/s");
    }

    #[test]
    fn a_line_at_constant_speed_stops_where_it_got() {
        let line = TaskTrajectory::new(&TaskTrajectoryConfig {
            velocity: [-0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
            stop_s: Some(30.0),
            ..TaskTrajectoryConfig::default()
        })
        .unwrap();
        let s = line.at(10.0);
        assert!((s.offset[0] + 0.5).abs() < 1e-12 && (s.velocity[0] + 0.05).abs() < 1e-15);
        assert!((line.at(40.0).offset[0] + 1.5).abs() < 1e-12);
        assert_eq!(line.at(40.0).velocity[0], 0.0);
        let endless = TaskTrajectoryConfig {
            velocity: [-0.05, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..TaskTrajectoryConfig::default()
        };
        assert_eq!(TaskTrajectory::new(&endless).unwrap_err().key, "velocity");
        let far = TaskTrajectoryConfig {
            velocity: [0.0, 0.0, 0.02, 0.0, 0.0, 0.0],
            stop_s: Some(30.0),
            ..TaskTrajectoryConfig::default()
        };
        assert_eq!(TaskTrajectory::new(&far).unwrap_err().key, "velocity");
    }

    #[test]
    fn bad_trajectories_are_refused_with_their_key() {
        let cases: [(TaskTrajectoryConfig, &str); 5] = [
            (
                TaskTrajectoryConfig {
                    amplitude: [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0],
                    ..exp_3_7_like()
                },
                "amplitude",
            ),
            (
                TaskTrajectoryConfig {
                    ramp: [0.0, 0.0, 0.6, 0.0, 0.0, 0.0],
                    ..exp_3_7_like()
                },
                "ramp",
            ),
            (
                TaskTrajectoryConfig {
                    amplitude: [3.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    ..exp_3_7_like()
                },
                "amplitude",
            ),
            (
                TaskTrajectoryConfig {
                    period_s: [2.0; M],
                    ..exp_3_7_like()
                },
                "max_speed",
            ),
            (
                TaskTrajectoryConfig {
                    period_s: [0.0; M],
                    ..exp_3_7_like()
                },
                "period_s",
            ),
        ];
        for (c, key) in cases {
            assert_eq!(TaskTrajectory::new(&c).unwrap_err().key, key, "{c:?}");
        }
    }
}
