//! Trajectories from CSV files: `t,x,y,theta[,v][,omega]` with a header line.
//!
//! Validation refuses, with `file:line: reason`: a missing or unknown
//! header, wrong column counts, unparsable or non-finite numbers,
//! non-increasing time, fewer than two points, and any segment whose implied
//! speed |Δp|/Δt or yaw rate |Δθ|/Δt (or a given v, ω) exceeds the limits.
//! Missing v, ω are derived with Catmull–Rom tangents (centred differences
//! on the non-uniform grid, one-sided at the ends); positions and θ between
//! points are cubic Hermite with these tangents, v and ω linear.
//! Times are shifted so that the first row is t = 0. Consecutive θ values
//! are unwrapped along the shorter arc (the yaw rate limit makes that
//! unambiguous for Δt < π / max_yaw_rate).

use super::{PlatformTrajectory, Reference};
use crate::parameter::wrap_angle;
use serde::Deserialize;
use std::fmt;
use std::path::{Path, PathBuf};

/// A trajectory file that could not be read or is not admissible.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, if the problem has one.
    pub line: Option<usize>,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: {}", self.file.display(), self.reason),
            None => write!(f, "{}: {}", self.file.display(), self.reason),
        }
    }
}

impl std::error::Error for TrajectoryError {}

/// Admissible motion of a CSV trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CsvLimits {
    /// Largest speed, m/s. Default 0.628 = 360 °/s × 0.1 m wheel radius (Table 2.2).
    pub max_speed: f64,
    /// Largest yaw rate, rad/s. Default 1.0 (low-level limit, Exp. 4.2).
    pub max_yaw_rate: f64,
}

impl Default for CsvLimits {
    fn default() -> Self {
        Self {
            max_speed: 0.628,
            max_yaw_rate: 1.0,
        }
    }
}

/// A validated trajectory from a CSV file.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvTrajectory {
    t: Vec<f64>,
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    v: Vec<f64>,
    omega: Vec<f64>,
    dx: Vec<f64>,
    dy: Vec<f64>,
}

#[derive(Clone, Copy, PartialEq)]
enum Column {
    T,
    X,
    Y,
    Theta,
    V,
    Omega,
}

/// Catmull–Rom tangents of `f` over the grid `t`.
fn tangents(t: &[f64], f: &[f64]) -> Vec<f64> {
    let n = t.len();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (f[b] - f[a]) / (t[b] - t[a])
        })
        .collect()
}

/// Cubic Hermite basis at s ∈ [0, 1] for values p0, p1 and tangents m0, m1 over h.
fn hermite(p0: f64, p1: f64, m0: f64, m1: f64, h: f64, s: f64) -> (f64, f64) {
    let s2 = s * s;
    let s3 = s2 * s;
    let value = (2.0 * s3 - 3.0 * s2 + 1.0) * p0
        + (s3 - 2.0 * s2 + s) * h * m0
        + (-2.0 * s3 + 3.0 * s2) * p1
        + (s3 - s2) * h * m1;
    let slope = ((6.0 * s2 - 6.0 * s) * p0
        + (3.0 * s2 - 4.0 * s + 1.0) * h * m0
        + (-6.0 * s2 + 6.0 * s) * p1
        + (3.0 * s2 - 2.0 * s) * h * m1)
        / h;
    (value, slope)
}

impl CsvTrajectory {
    /// Loads `path` with the default [`CsvLimits`].
    pub fn load(path: &Path) -> Result<Self, TrajectoryError> {
        Self::load_with_limits(path, &CsvLimits::default())
    }

    /// Loads `path` with the given limits.
    pub fn load_with_limits(path: &Path, limits: &CsvLimits) -> Result<Self, TrajectoryError> {
        let text = std::fs::read_to_string(path).map_err(|e| TrajectoryError {
            file: path.to_path_buf(),
            line: None,
            reason: format!("cannot read file: {e}"),
        })?;
        Self::parse(path, &text, limits)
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
                "empty file: expected a header `t,x,y,theta[,v][,omega]`".into(),
            )
        })?;
        let mut columns = Vec::new();
        for name in header.split(',').map(str::trim) {
            let c = match name {
                "t" => Column::T,
                "x" => Column::X,
                "y" => Column::Y,
                "theta" => Column::Theta,
                "v" => Column::V,
                "omega" => Column::Omega,
                other if other.parse::<f64>().is_ok() => {
                    return Err(err(
                        Some(header_line),
                        "missing header line: the first line must name the columns `t,x,y,theta[,v][,omega]`"
                            .into(),
                    ))
                }
                other => {
                    return Err(err(
                        Some(header_line),
                        format!("unknown column `{other}` (allowed: t, x, y, theta, v, omega)"),
                    ))
                }
            };
            if columns.contains(&c) {
                return Err(err(
                    Some(header_line),
                    format!("column `{name}` appears twice"),
                ));
            }
            columns.push(c);
        }
        for (c, name) in [
            (Column::T, "t"),
            (Column::X, "x"),
            (Column::Y, "y"),
            (Column::Theta, "theta"),
        ] {
            if !columns.contains(&c) {
                return Err(err(
                    Some(header_line),
                    format!("required column `{name}` is missing"),
                ));
            }
        }
        let has_v = columns.contains(&Column::V);
        let has_omega = columns.contains(&Column::Omega);

        let mut traj = Self {
            t: Vec::new(),
            x: Vec::new(),
            y: Vec::new(),
            theta: Vec::new(),
            v: Vec::new(),
            omega: Vec::new(),
            dx: Vec::new(),
            dy: Vec::new(),
        };
        let mut line_of = Vec::new();
        for (line, l) in lines {
            let fields: Vec<&str> = l.split(',').map(str::trim).collect();
            if fields.len() != columns.len() {
                return Err(err(
                    Some(line),
                    format!("expected {} values, found {}", columns.len(), fields.len()),
                ));
            }
            let mut row = [0.0; 6];
            for (field, &c) in fields.iter().zip(&columns) {
                let v: f64 = field
                    .parse()
                    .map_err(|_| err(Some(line), format!("`{field}` is not a number")))?;
                if !v.is_finite() {
                    return Err(err(Some(line), format!("non-finite value `{field}`")));
                }
                row[c as usize] = v;
            }
            if let Some(&prev) = traj.t.last() {
                if row[0] <= prev {
                    return Err(err(
                        Some(line),
                        format!("time {} does not increase (previous row: {prev})", row[0]),
                    ));
                }
            }
            let theta = match traj.theta.last() {
                Some(&prev) => prev + wrap_angle(row[3] - prev),
                None => row[3],
            };
            for (value, key, lim) in [
                (row[4], "v", limits.max_speed),
                (row[5], "omega", limits.max_yaw_rate),
            ] {
                if value.abs() > lim {
                    return Err(err(
                        Some(line),
                        format!("|{key}| = {} exceeds the limit {lim}", value.abs()),
                    ));
                }
            }
            traj.t.push(row[0]);
            traj.x.push(row[1]);
            traj.y.push(row[2]);
            traj.theta.push(theta);
            traj.v.push(row[4]);
            traj.omega.push(row[5]);
            line_of.push(line);
        }
        let n = traj.t.len();
        if n < 2 {
            return Err(err(
                None,
                format!("a trajectory needs at least 2 points, found {n}"),
            ));
        }
        for i in 1..n {
            let dt = traj.t[i] - traj.t[i - 1];
            let speed = (traj.x[i] - traj.x[i - 1]).hypot(traj.y[i] - traj.y[i - 1]) / dt;
            if speed > limits.max_speed {
                return Err(err(
                    Some(line_of[i]),
                    format!(
                        "segment from line {} implies a speed of {speed:.4} m/s > limit {} m/s",
                        line_of[i - 1],
                        limits.max_speed
                    ),
                ));
            }
            let yaw_rate = (traj.theta[i] - traj.theta[i - 1]).abs() / dt;
            if yaw_rate > limits.max_yaw_rate {
                return Err(err(
                    Some(line_of[i]),
                    format!(
                        "segment from line {} implies a yaw rate of {yaw_rate:.4} rad/s > limit {} rad/s",
                        line_of[i - 1],
                        limits.max_yaw_rate
                    ),
                ));
            }
        }
        let t0 = traj.t[0];
        traj.t.iter_mut().for_each(|t| *t -= t0);
        traj.dx = tangents(&traj.t, &traj.x);
        traj.dy = tangents(&traj.t, &traj.y);
        if !has_v {
            for i in 0..n {
                let (s, c) = traj.theta[i].sin_cos();
                traj.v[i] = traj.dx[i] * c + traj.dy[i] * s;
            }
        }
        if !has_omega {
            traj.omega = tangents(&traj.t, &traj.theta);
        }
        Ok(traj)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Never true for a loaded trajectory (at least 2 points).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
}

impl PlatformTrajectory for CsvTrajectory {
    fn sample(&self, t: f64) -> Reference {
        let n = self.t.len();
        let end = self.t[n - 1];
        let tc = if t.is_finite() {
            t.clamp(0.0, end)
        } else {
            0.0
        };
        let i = match self.t.binary_search_by(|x| x.total_cmp(&tc)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let h = self.t[i + 1] - self.t[i];
        let s = (tc - self.t[i]) / h;
        let (x, _) = hermite(self.x[i], self.x[i + 1], self.dx[i], self.dx[i + 1], h, s);
        let (y, _) = hermite(self.y[i], self.y[i + 1], self.dy[i], self.dy[i + 1], h, s);
        let (theta, _) = hermite(
            self.theta[i],
            self.theta[i + 1],
            self.omega[i],
            self.omega[i + 1],
            h,
            s,
        );
        let r = Reference {
            t,
            x,
            y,
            theta,
            v: self.v[i] + s * (self.v[i + 1] - self.v[i]),
            omega: self.omega[i] + s * (self.omega[i + 1] - self.omega[i]),
        };
        if t < 0.0 || t > end {
            r.at_rest(t)
        } else {
            r
        }
    }

    fn duration(&self) -> f64 {
        self.t[self.t.len() - 1]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn parse(text: &str) -> Result<CsvTrajectory, TrajectoryError> {
        CsvTrajectory::parse(Path::new("traj.csv"), text, &CsvLimits::default())
    }

    fn write_temp(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.csv");
        std::fs::File::create(&path)
            .unwrap()
            .write_all(text.as_bytes())
            .unwrap();
        (dir, path)
    }

    #[test]
    fn derived_velocities_of_a_straight_line_are_exact() {
        let t = parse("t,x,y,theta\n1,0,0,0\n2,0.2,0,0\n3,0.4,0,0\n").unwrap();
        assert_eq!(t.duration(), 2.0);
        let r = t.sample(0.5);
        assert!((r.x - 0.1).abs() < 1e-12 && (r.v - 0.2).abs() < 1e-12 && r.omega == 0.0);
    }

    #[test]
    fn derived_velocities_follow_a_sampled_circle() {
        // Points of a circle of radius 1 at ω = 0.2 rad/s, every 0.5 s.
        let mut text = String::from("t,x,y,theta\n");
        for k in 0..40 {
            let t = 0.5 * k as f64;
            let a = 0.2 * t;
            text.push_str(&format!("{t},{},{},{}\n", a.sin(), 1.0 - a.cos(), a));
        }
        let traj = parse(&text).unwrap();
        let r = traj.sample(7.25);
        let a: f64 = 0.2 * 7.25;
        assert!(
            (r.x - a.sin()).abs() < 1e-4 && (r.y - (1.0 - a.cos())).abs() < 1e-4,
            "{r:?}"
        );
        assert!(
            (r.v - 0.2).abs() < 1e-3 && (r.omega - 0.2).abs() < 1e-9,
            "{r:?}"
        );
    }

    #[test]
    fn given_velocities_are_used_and_theta_is_unwrapped() {
        let t =
            parse("# comment\nt,x,y,theta,v,omega\n0,0,0,3.1,0.1,0.5\n0.5,-0.05,0,-3.1,0.1,0.5\n")
                .unwrap();
        let r = t.sample(0.25);
        assert_eq!(r.v, 0.1);
        assert!(r.theta > 3.1 && r.theta < 3.1 + 0.1, "{r:?}");
    }

    fn refused(text: &str) -> String {
        let (_dir, path) = write_temp(text);
        let e = CsvTrajectory::load(&path).unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with(&path.display().to_string()), "{s}");
        s
    }

    #[test]
    fn invalid_files_are_refused_with_file_line_and_reason() {
        assert!(refused("0,0,0,0\n1,0.1,0,0\n").contains(":1: missing header"));
        assert!(refused("t,x,y,heading\n").contains(":1: unknown column `heading`"));
        assert!(refused("t,x,y\n0,0,0\n").contains("`theta` is missing"));
        assert!(refused("t,x,y,theta\n0,0,0,0\n1,NaN,0,0\n").contains(":3: non-finite"));
        assert!(refused("t,x,y,theta\n0,0,0,0\n1,inf,0,0\n").contains(":3: non-finite"));
        assert!(refused("t,x,y,theta\n0,0,0,0\n1,0.1,0,0\n1,0.2,0,0\n")
            .contains(":4: time 1 does not increase"));
        assert!(refused("t,x,y,theta\n0,0,0,0\n").contains("at least 2 points, found 1"));
        assert!(refused("t,x,y,theta\n0,0,0,0\n1,0.7,0,0\n")
            .contains(":3: segment from line 2 implies a speed"));
        assert!(refused("t,x,y,theta\n0,0,0,0\n1,0,0,1.5\n")
            .contains(":3: segment from line 2 implies a yaw rate"));
        assert!(refused("t,x,y,theta,v\n0,0,0,0,0.9\n").contains(":2: |v| = 0.9 exceeds"));
        assert!(refused("t,x,y,theta\n0,0,0\n").contains(":2: expected 4 values, found 3"));
        assert!(refused("t,x,y,theta\n0,0,zero,0\n").contains(":2: `zero` is not a number"));
        let missing = CsvTrajectory::load(Path::new("/nonexistent/t.csv")).unwrap_err();
        assert!(missing.to_string().contains("cannot read file"));
    }

    #[test]
    fn limits_are_configurable() {
        let text = "t,x,y,theta\n0,0,0,0\n1,0.7,0,0\n";
        let wide = CsvLimits {
            max_speed: 1.0,
            ..CsvLimits::default()
        };
        assert!(CsvTrajectory::parse(Path::new("t.csv"), text, &wide).is_ok());
    }
}
