//! `endpoints.csv`: the measured start and end poses of the drives (what a
//! total station or fiducial markers give in the field, §4.1.2), with
//! their measurement noise and the weight of each drive in (4.17).
//!
//! ```text
//! drive,recording,t_start,t_end,start_x,start_y,start_theta,end_x,end_y,end_theta,position_std,heading_std,weight
//! b_uphill,b_uphill/recording.mcap,0.0,41.2,20.0,30.0,0.785,27.1,37.0,0.79,0.02,0.0087,1.0
//! ```
//!
//! Times are recording time (HAL tick × 1 ms) of the two measurements, poses
//! m and rad in the fixed frame, the recording path relative to the CSV's
//! directory. `#` lines are comments. Bad rows are refused at file:line.

use std::path::{Path, PathBuf};

/// The header of an endpoints file.
pub const ENDPOINTS_HEADER: &str = "drive,recording,t_start,t_end,start_x,start_y,start_theta,end_x,end_y,end_theta,position_std,heading_std,weight";

/// One measured drive.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasuredDrive {
    /// Name.
    pub name: String,
    /// Recording path as written (relative to the CSV's directory).
    pub recording: PathBuf,
    /// Recording time of the start measurement, s.
    pub t_start: f64,
    /// Recording time of the end measurement, s.
    pub t_end: f64,
    /// Measured start pose (x, y, θ).
    pub start: [f64; 3],
    /// Measured end pose (x, y, θ).
    pub end: [f64; 3],
    /// 1σ of a measured coordinate, m.
    pub position_std: f64,
    /// 1σ of a measured heading, rad.
    pub heading_std: f64,
    /// Weight in (4.17).
    pub weight: f64,
    /// Line in the CSV.
    pub line: usize,
}

/// An endpoints file that could not be read or is not admissible.
#[derive(Debug, Clone, PartialEq)]
pub struct EndpointsError {
    /// The file.
    pub file: PathBuf,
    /// 1-based line, if the problem has one.
    pub line: Option<usize>,
    /// What is wrong.
    pub reason: String,
}

impl std::fmt::Display for EndpointsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: {}", self.file.display(), self.reason),
            None => write!(f, "{}: {}", self.file.display(), self.reason),
        }
    }
}

impl std::error::Error for EndpointsError {}

/// Reads `path`.
pub fn read_endpoints(path: &Path) -> Result<Vec<MeasuredDrive>, EndpointsError> {
    let text = std::fs::read_to_string(path).map_err(|e| EndpointsError {
        file: path.to_path_buf(),
        line: None,
        reason: format!("cannot read: {e}"),
    })?;
    parse_endpoints(path, &text)
}

/// Parses endpoints `text` (named `file` in errors).
pub fn parse_endpoints(file: &Path, text: &str) -> Result<Vec<MeasuredDrive>, EndpointsError> {
    let err = |line: Option<usize>, reason: String| EndpointsError {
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
            format!("empty file: expected the header `{ENDPOINTS_HEADER}`"),
        )
    })?;
    let names: Vec<&str> = ENDPOINTS_HEADER.split(',').collect();
    if header.split(',').map(str::trim).collect::<Vec<_>>() != names {
        return Err(err(
            Some(header_line),
            format!("the header must be `{ENDPOINTS_HEADER}`"),
        ));
    }
    let mut drives: Vec<MeasuredDrive> = Vec::new();
    for (line, row) in lines {
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(err(
                Some(line),
                format!("expected {} columns, got {}", names.len(), cells.len()),
            ));
        }
        let mut v = [0.0; 11];
        for (k, value) in v.iter_mut().enumerate() {
            let cell = cells[k + 2];
            *value = cell
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    err(
                        Some(line),
                        format!("column `{}`: `{cell}` is not a finite number", names[k + 2]),
                    )
                })?;
        }
        let name = cells[0].to_string();
        if name.is_empty() {
            return Err(err(Some(line), "empty drive name".into()));
        }
        if drives.iter().any(|d| d.name == name) {
            return Err(err(Some(line), format!("drive `{name}` appears twice")));
        }
        let [t_start, t_end, sx, sy, st, ex, ey, et, position_std, heading_std, weight] = v;
        if t_end <= t_start {
            return Err(err(
                Some(line),
                format!("t_end = {t_end} s must be after t_start = {t_start} s"),
            ));
        }
        if !(position_std > 0.0 && heading_std > 0.0 && weight > 0.0) {
            return Err(err(
                Some(line),
                "position_std, heading_std and weight must be > 0 (the weighting of Eq. 4.17)"
                    .into(),
            ));
        }
        drives.push(MeasuredDrive {
            name,
            recording: PathBuf::from(cells[1]),
            t_start,
            t_end,
            start: [sx, sy, st],
            end: [ex, ey, et],
            position_std,
            heading_std,
            weight,
            line,
        });
    }
    if drives.is_empty() {
        return Err(err(None, "no drive rows after the header".into()));
    }
    Ok(drives)
}

/// The CSV text of `drives`.
pub fn format_endpoints(drives: &[MeasuredDrive]) -> String {
    let mut text = format!("{ENDPOINTS_HEADER}\n");
    for d in drives {
        text.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            d.name,
            d.recording.display(),
            d.t_start,
            d.t_end,
            d.start[0],
            d.start[1],
            d.start[2],
            d.end[0],
            d.end[1],
            d.end[2],
            d.position_std,
            d.heading_std,
            d.weight
        ));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive(name: &str) -> MeasuredDrive {
        MeasuredDrive {
            name: name.into(),
            recording: PathBuf::from(format!("{name}/recording.mcap")),
            t_start: 0.0,
            t_end: 12.5,
            start: [1.0, 2.0, 0.5],
            end: [4.0, -2.0, -3.1],
            position_std: 0.02,
            heading_std: 0.0087,
            weight: 0.5,
            line: 0,
        }
    }

    #[test]
    fn endpoints_round_trip_with_their_lines() {
        let text = format_endpoints(&[drive("a"), drive("b")]);
        let back = parse_endpoints(Path::new("e.csv"), &format!("# measured\n{text}")).unwrap();
        assert_eq!(back.len(), 2);
        assert_eq!(back[1].line, 4);
        assert_eq!(
            MeasuredDrive {
                line: 0,
                ..back[0].clone()
            },
            drive("a")
        );
    }

    #[test]
    fn a_nan_endpoint_and_a_duplicate_are_refused_at_their_line() {
        let text = format_endpoints(&[drive("a"), drive("b")])
            .replace("4,-2,-3.1,0.02", "NaN,-2,-3.1,0.02");
        let e = parse_endpoints(Path::new("e.csv"), &text).unwrap_err();
        assert_eq!(e.line, Some(2), "{e}");
        assert!(e.to_string().starts_with("e.csv:2: column `end_x`"), "{e}");
        let text = format_endpoints(&[drive("a"), drive("a")]);
        let e = parse_endpoints(Path::new("e.csv"), &text).unwrap_err();
        assert_eq!(e.line, Some(3), "{e}");
    }
}
