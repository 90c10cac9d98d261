//! Open-loop body velocity profiles: what a teleoperator commands on a
//! calibration drive (§4.1.3), car-like (v_y = 0) or crab-like (ω = 0).
//!
//! A CSV file `t,v_x,v_y,omega` with a header line (`#` comments and blank
//! lines skipped); times relative to the first row, strictly increasing;
//! the command is linear between rows and zero after the last one.
//! Validation refuses, with `file:line: reason`: a missing or wrong header,
//! wrong column counts, unparsable or non-finite numbers, non-increasing
//! time, fewer than two rows, and speeds or yaw rates beyond the limits.

use crate::trajectory::{CsvLimits, TrajectoryError};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The header a velocity profile starts with.
pub const VELOCITY_PROFILE_HEADER: &str = "t,v_x,v_y,omega";

/// `[controller.velocity_profile]` of a scenario.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityProfileConfig {
    /// The CSV file, relative to the scenario file.
    pub path: PathBuf,
}

/// A validated velocity profile.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityProfile {
    t: Vec<f64>,
    v: Vec<[f64; 3]>,
}

impl VelocityProfile {
    /// Loads `path` with the default [`CsvLimits`] (Table 2.2 speed, 1 rad/s).
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrajectoryError {
            file: path.to_path_buf(),
            line: None,
            reason: format!("cannot read file: {e}"),
        })?;
        Self::parse(path, &text, &CsvLimits::default())
    }

    /// Parses CSV `text` (named `file` in errors).
    pub fn parse(file: &Path, text: &str, limits: &CsvLimits) -> Result<Self, TrajectoryError> {
        let err = |line: Option<usize>, reason: String| TrajectoryError {
            file: file.to_path_buf(),
            line,
            reason,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (header_line, header) = lines.next().ok_or_else(|| {
            err(
                None,
                format!("empty file: expected the header `{VELOCITY_PROFILE_HEADER}`"),
            )
        })?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        if names != VELOCITY_PROFILE_HEADER.split(',').collect::<Vec<_>>() {
            return Err(err(
                Some(header_line),
                format!(
                    "the header must be `{VELOCITY_PROFILE_HEADER}`, got `{header}` \
                     (body velocity in m/s, m/s, rad/s over t in s)"
                ),
            ));
        }
        let mut t = Vec::new();
        let mut v = Vec::new();
        let mut t0 = None;
        for (line, row) in lines {
            let cells: Vec<&str> = row.split(',').map(str::trim).collect();
            if cells.len() != 4 {
                return Err(err(
                    Some(line),
                    format!(
                        "expected 4 columns ({VELOCITY_PROFILE_HEADER}), got {}",
                        cells.len()
                    ),
                ));
            }
            let mut values = [0.0; 4];
            for (k, (cell, value)) in cells.iter().zip(values.iter_mut()).enumerate() {
                *value = cell
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        err(
                            Some(line),
                            format!("column `{}`: `{cell}` is not a finite number", names[k]),
                        )
                    })?;
            }
            let [time, vx, vy, omega] = values;
            let time = time - *t0.get_or_insert(time);
            if let Some(&last) = t.last() {
                if time <= last {
                    return Err(err(
                        Some(line),
                        format!("time must increase: t = {time} s after {last} s"),
                    ));
                }
            }
            let speed = vx.hypot(vy);
            if speed > limits.max_speed {
                return Err(err(
                    Some(line),
                    format!(
                        "speed |(v_x, v_y)| = {speed:.4} m/s exceeds {} m/s",
                        limits.max_speed
                    ),
                ));
            }
            if omega.abs() > limits.max_yaw_rate {
                return Err(err(
                    Some(line),
                    format!(
                        "yaw rate |omega| = {:.4} rad/s exceeds {} rad/s",
                        omega.abs(),
                        limits.max_yaw_rate
                    ),
                ));
            }
            t.push(time);
            v.push([vx, vy, omega]);
        }
        if t.len() < 2 {
            return Err(err(
                None,
                format!("needs at least two rows, has {}", t.len()),
            ));
        }
        Ok(Self { t, v })
    }

    /// A profile from rows (t, (v_x, v_y, ω)) built in code (generators,
    /// tests); the same rules as a file, `name` in errors.
    pub fn from_rows(name: &str, rows: &[(f64, [f64; 3])]) -> Result<Self, TrajectoryError> {
        Self::parse(Path::new(name), &Self::csv_of(rows), &CsvLimits::default())
    }

    /// The CSV text of `rows` (with the header).
    pub fn csv_of(rows: &[(f64, [f64; 3])]) -> String {
        let mut text = format!("{VELOCITY_PROFILE_HEADER}\n");
        for (t, [vx, vy, w]) in rows {
            text.push_str(&format!("{t},{vx},{vy},{w}\n"));
        }
        text
    }

    /// Duration from the first to the last row, s.
    pub fn duration(&self) -> f64 {
        self.t[self.t.len() - 1]
    }

    /// The body velocity command (v_x, v_y, ω) at time `t` since the
    /// profile started: linear between rows, the first row before it, zero
    /// after the last row.
    pub fn command(&self, t: f64) -> [f64; 3] {
        if t > self.duration() {
            return [0.0; 3];
        }
        let i = self.t.partition_point(|&ti| ti <= t);
        if i == 0 {
            return self.v[0];
        }
        if i == self.t.len() {
            return self.v[i - 1];
        }
        let s = (t - self.t[i - 1]) / (self.t[i] - self.t[i - 1]);
        let (a, b) = (self.v[i - 1], self.v[i]);
        [
            a[0] + s * (b[0] - a[0]),
            a[1] + s * (b[1] - a[1]),
            a[2] + s * (b[2] - a[2]),
        ]
    }

    /// The nominal planar path of the profile from `start` = (x, y, θ): the
    /// commands integrated at `dt` with the midpoint heading, no slip (Eq. 4.23).
    pub fn nominal_path(&self, start: [f64; 3], dt: f64) -> Vec<[f64; 3]> {
        let steps = (self.duration() / dt).ceil() as usize;
        let mut pose = start;
        let mut path = Vec::with_capacity(steps + 1);
        path.push(pose);
        for k in 0..steps {
            let [vx, vy, omega] = self.command((k as f64 + 0.5) * dt);
            let (s, c) = (pose[2] + 0.5 * omega * dt).sin_cos();
            pose = [
                pose[0] + (c * vx - s * vy) * dt,
                pose[1] + (s * vx + c * vy) * dt,
                pose[2] + omega * dt,
            ];
            path.push(pose);
        }
        path
    }

    /// Length of the nominal path, m (∫ |(v_x, v_y)| dt).
    pub fn path_length(&self) -> f64 {
        let dt = 0.01;
        let steps = (self.duration() / dt).ceil() as usize;
        (0..steps)
            .map(|k| {
                let [vx, vy, _] = self.command((k as f64 + 0.5) * dt);
                vx.hypot(vy) * dt
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<VelocityProfile, TrajectoryError> {
        VelocityProfile::parse(Path::new("p.csv"), text, &CsvLimits::default())
    }

    #[test]
    fn commands_are_linear_between_rows_and_zero_after_the_end() {
        let p = parse("# a ramp\nt,v_x,v_y,omega\n10,0,0,0\n12,0.2,0,0.1\n20,0.2,0,0.1\n").unwrap();
        assert_eq!(p.duration(), 10.0);
        assert_eq!(p.command(0.0), [0.0; 3]);
        let c = p.command(1.0);
        assert!((c[0] - 0.1).abs() < 1e-12 && (c[2] - 0.05).abs() < 1e-12);
        assert_eq!(p.command(10.0), [0.2, 0.0, 0.1]);
        assert_eq!(p.command(10.001), [0.0; 3]);
    }

    #[test]
    fn a_straight_crab_drive_goes_sideways_and_a_curve_turns_by_the_integral_of_omega() {
        let crab = parse("t,v_x,v_y,omega\n0,0,0.25,0\n8,0,0.25,0\n").unwrap();
        let end = *crab.nominal_path([1.0, 2.0, 0.0], 0.01).last().unwrap();
        assert!(
            (end[0] - 1.0).abs() < 1e-9 && (end[1] - 4.0).abs() < 1e-9,
            "{end:?}"
        );
        assert!((crab.path_length() - 2.0).abs() < 1e-9);
        // Quarter circle of radius 1 m: v = 0.2 m/s, ω = 0.2 rad/s for π/2 / 0.2 s.
        let t = std::f64::consts::FRAC_PI_2 / 0.2;
        let arc =
            VelocityProfile::from_rows("arc", &[(0.0, [0.2, 0.0, 0.2]), (t, [0.2, 0.0, 0.2])])
                .unwrap();
        let end = *arc.nominal_path([0.0; 3], 0.001).last().unwrap();
        assert!(
            (end[0] - 1.0).abs() < 1e-3 && (end[1] - 1.0).abs() < 1e-3,
            "{end:?}"
        );
    }

    #[test]
    fn bad_files_are_refused_at_their_line() {
        let cases = [
            ("t,x,y,theta\n0,0,0,0\n", 1, "header"),
            ("t,v_x,v_y,omega\n0,0,0\n1,0,0,0\n", 2, "4 columns"),
            ("t,v_x,v_y,omega\n0,0,0,0\n1,nan,0,0\n", 3, "v_x"),
            ("t,v_x,v_y,omega\n0,0,0,0\n0,0.1,0,0\n", 3, "increase"),
            ("t,v_x,v_y,omega\n0,0,0,0\n1,0.7,0,0\n", 3, "speed"),
            (
                "t,v_x,v_y,omega\n0,0,0,0\n\n# c\n1,0,0,-1.5\n",
                5,
                "yaw rate",
            ),
        ];
        for (text, line, what) in cases {
            let e = parse(text).unwrap_err();
            assert_eq!(e.line, Some(line), "{e}");
            assert!(e.to_string().starts_with(&format!("p.csv:{line}:")), "{e}");
            assert!(e.reason.contains(what), "{e}");
        }
        let e = parse("t,v_x,v_y,omega\n0,0,0,0\n").unwrap_err();
        assert!(e.reason.contains("two rows"), "{e}");
    }
}
