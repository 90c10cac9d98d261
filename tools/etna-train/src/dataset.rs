//! Training windows from recorded drives: runs of consecutive MPC cycles,
//! one window (Γ_k, E_{1..N}) per cycle k with l cycles before and N after,
//! split into interleaved training and validation blocks and standardised
//! with the statistics of the training part.

use crate::recording::{read_lbmpc_records, LbmpcRecord, RecordingError};
use crate::standardization::Standardization;
use etna_learning::{for_each_training_sample, CycleRecord, HORIZON, INPUTS, OUTPUTS, SEQUENCE};
use std::path::{Path, PathBuf};

/// Consecutive cycles of the shortest run that gives a training window:
/// l feature steps up to cycle k and N cycles after it.
pub const WINDOW_CYCLES: usize = SEQUENCE + HORIZON;

/// Windows whose cycle indices differ by at most this share a cycle (window
/// k reads cycles k − l … k + N).
const WINDOW_REACH: usize = SEQUENCE + HORIZON;

/// A gap between two cycles longer than this many median cycle periods
/// starts a new run (a pause of the recording, a restart).
const GAP_PERIODS: f64 = 1.5;

/// Validation blocks hold at most this many consecutive windows.
const MAX_BLOCK_WINDOWS: usize = 100;

/// How the windows are split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitOptions {
    /// Share of the windows held out for validation (early stopping), in (0, 0.9].
    pub validation_fraction: f64,
}

impl Default for SplitOptions {
    fn default() -> Self {
        Self {
            validation_fraction: 0.2,
        }
    }
}

/// What one recording contributed.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingSummary {
    /// Recording file.
    pub path: PathBuf,
    /// `etna/obc/lbmpc` messages.
    pub cycles: usize,
    /// Cycles without an MPC prediction (NLC mode or infeasible QP), not used.
    pub cycles_without_prediction: usize,
    /// Runs of consecutive cycles with predictions.
    pub runs: usize,
    /// Length of the longest run, cycles.
    pub longest_run: usize,
    /// Training windows (before the split).
    pub windows: usize,
}

/// Why no training set could be built.
#[derive(Debug, Clone, PartialEq)]
pub struct DatasetError {
    /// Recording concerned, if one.
    pub path: Option<PathBuf>,
    /// What is wrong.
    pub reason: String,
}

impl std::fmt::Display for DatasetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.path {
            Some(p) => write!(f, "{}: {}", p.display(), self.reason),
            None => write!(f, "{}", self.reason),
        }
    }
}

impl std::error::Error for DatasetError {}

impl From<RecordingError> for DatasetError {
    fn from(e: RecordingError) -> Self {
        Self {
            path: Some(e.path),
            reason: e.reason,
        }
    }
}

/// Standardised training and validation windows.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// Statistics of the training windows.
    pub standardization: Standardization,
    /// Standardised Γ of the training windows, n × l × n_γ.
    pub train_features: Vec<f32>,
    /// Standardised E of the training windows, n × 3N.
    pub train_targets: Vec<f32>,
    /// Standardised Γ of the validation windows.
    pub validation_features: Vec<f32>,
    /// Standardised E of the validation windows.
    pub validation_targets: Vec<f32>,
    /// Training windows dropped because they share cycles with a validation window.
    pub dropped_windows: usize,
    /// Per recording, in the order given.
    pub recordings: Vec<RecordingSummary>,
}

/// One window before the split: where it is and its raw values.
struct Window {
    run: usize,
    k: usize,
}

impl Dataset {
    /// Reads the recordings and builds the split, standardised windows.
    pub fn from_recordings(paths: &[PathBuf], split: SplitOptions) -> Result<Self, DatasetError> {
        let mut drives = Vec::with_capacity(paths.len());
        for path in paths {
            drives.push((path.clone(), read_lbmpc_records(path)?));
        }
        Self::from_cycles(&drives, split)
    }

    /// As [`Dataset::from_recordings`], from cycles already read.
    pub fn from_cycles(
        drives: &[(PathBuf, Vec<LbmpcRecord>)],
        split: SplitOptions,
    ) -> Result<Self, DatasetError> {
        let f = split.validation_fraction;
        if !(f > 0.0 && f <= 0.9) {
            return Err(DatasetError {
                path: None,
                reason: format!(
                    "validation fraction {f} outside (0, 0.9]: early stopping needs a validation split"
                ),
            });
        }
        let mut runs: Vec<Vec<CycleRecord>> = Vec::new();
        let mut summaries = Vec::with_capacity(drives.len());
        for (path, cycles) in drives {
            let (summary, drive_runs) = cut_runs(path, cycles)?;
            summaries.push(summary);
            runs.extend(
                drive_runs
                    .into_iter()
                    .map(|r| r.iter().map(|c| c.cycle).collect::<Vec<_>>()),
            );
        }
        let mut windows = Vec::new();
        let mut all_features = Vec::new();
        let mut all_targets = Vec::new();
        for (run, cycles) in runs.iter().enumerate() {
            for_each_training_sample(cycles, |k, gamma, target| {
                windows.push(Window { run, k });
                all_features.extend_from_slice(gamma);
                all_targets.extend(target.iter().map(|&e| e as f32));
            });
        }
        let is_validation = validation_blocks(&windows, f);
        let keep_for_training = training_mask(&windows, &is_validation);
        let dropped = is_validation
            .iter()
            .zip(&keep_for_training)
            .filter(|(v, t)| !**v && !**t)
            .count();
        let n_val = is_validation.iter().filter(|v| **v).count();
        let n_train = keep_for_training.iter().filter(|t| **t).count();
        if n_train == 0 || n_val == 0 {
            return Err(DatasetError {
                path: None,
                reason: format!(
                    "{} windows give {n_train} training and {n_val} validation windows \
                     (windows sharing cycles with a validation window are dropped): record longer drives",
                    windows.len()
                ),
            });
        }
        let mut train_features = Vec::with_capacity(n_train * INPUTS);
        let mut train_targets = Vec::with_capacity(n_train * OUTPUTS);
        let mut validation_features = Vec::with_capacity(n_val * INPUTS);
        let mut validation_targets = Vec::with_capacity(n_val * OUTPUTS);
        for i in 0..windows.len() {
            let (features, targets) = if is_validation[i] {
                (&mut validation_features, &mut validation_targets)
            } else if keep_for_training[i] {
                (&mut train_features, &mut train_targets)
            } else {
                continue;
            };
            features.extend_from_slice(&all_features[i * INPUTS..(i + 1) * INPUTS]);
            targets.extend_from_slice(&all_targets[i * OUTPUTS..(i + 1) * OUTPUTS]);
        }
        let standardization = Standardization::fit(&train_features, &train_targets);
        standardization.apply_features(&mut train_features);
        standardization.apply_features(&mut validation_features);
        standardization.apply_targets(&mut train_targets);
        standardization.apply_targets(&mut validation_targets);
        Ok(Self {
            standardization,
            train_features,
            train_targets,
            validation_features,
            validation_targets,
            dropped_windows: dropped,
            recordings: summaries,
        })
    }

    /// Number of training windows.
    pub fn train_len(&self) -> usize {
        self.train_targets.len() / OUTPUTS
    }

    /// Number of validation windows.
    pub fn validation_len(&self) -> usize {
        self.validation_targets.len() / OUTPUTS
    }
}

/// The first NaN or infinite value of `cycles`: "record i (t = … s):
/// `field`[j] is NaN".
fn first_non_finite(cycles: &[LbmpcRecord]) -> Option<String> {
    cycles.iter().enumerate().find_map(|(index, r)| {
        let c = &r.cycle;
        let fields: [(&str, &[f64]); 5] = [
            ("error", &c.error),
            ("predicted", &c.predicted),
            ("u_nlc", &c.u_nlc),
            ("v_des", &c.v_des),
            ("telemetry", &c.telemetry),
        ];
        let (field, i, v) = fields.iter().find_map(|(name, values)| {
            let i = values.iter().position(|v| !v.is_finite())?;
            Some((*name, i, values[i]))
        })?;
        Some(format!(
            "NaN row: record {index} (t = {:.3} s): `{field}`[{i}] is {v}",
            r.t
        ))
    })
}

/// Splits a drive into runs of consecutive cycles that have an MPC
/// prediction, without time gaps; refuses a drive with a NaN or infinite
/// value and a drive without one full window.
fn cut_runs<'a>(
    path: &Path,
    cycles: &'a [LbmpcRecord],
) -> Result<(RecordingSummary, Vec<&'a [LbmpcRecord]>), DatasetError> {
    if let Some(reason) = first_non_finite(cycles) {
        return Err(DatasetError {
            path: Some(path.to_path_buf()),
            reason,
        });
    }
    let mut periods: Vec<f64> = cycles.windows(2).map(|p| p[1].t - p[0].t).collect();
    periods.sort_by(f64::total_cmp);
    let median = periods.get(periods.len() / 2).copied().unwrap_or(0.0);
    let mut all_runs = Vec::new();
    let mut start = None;
    for (i, c) in cycles.iter().enumerate() {
        let continues = i > 0 && {
            let dt = c.t - cycles[i - 1].t;
            dt > 0.0 && dt <= GAP_PERIODS * median
        };
        if let Some(s) = start {
            if !(continues && c.has_mpc_prediction()) {
                all_runs.push(&cycles[s..i]);
                start = None;
            }
        }
        if start.is_none() && c.has_mpc_prediction() {
            start = Some(i);
        }
    }
    if let Some(s) = start {
        all_runs.push(&cycles[s..]);
    }
    let longest_run = all_runs.iter().map(|r| r.len()).max().unwrap_or(0);
    let without = cycles.iter().filter(|c| !c.has_mpc_prediction()).count();
    let runs: Vec<&[LbmpcRecord]> = all_runs
        .into_iter()
        .filter(|r| r.len() >= WINDOW_CYCLES)
        .collect();
    if runs.is_empty() {
        return Err(DatasetError {
            path: Some(path.to_path_buf()),
            reason: format!(
                "too short for l = {SEQUENCE}: it has {} cycles ({without} without an MPC prediction), \
                 its longest run of consecutive MPC cycles has {longest_run}, and a training window needs \
                 {WINDOW_CYCLES} (l = {SEQUENCE} feature steps and N = {HORIZON} cycles after them)",
                cycles.len()
            ),
        });
    }
    let windows = runs.iter().map(|r| r.len() + 1 - WINDOW_CYCLES).sum();
    Ok((
        RecordingSummary {
            path: path.to_path_buf(),
            cycles: cycles.len(),
            cycles_without_prediction: without,
            runs: runs.len(),
            longest_run,
            windows,
        },
        runs,
    ))
}

/// Marks whole blocks of consecutive windows for validation, spread evenly
/// over all drives (block j when ⌊(j+1)f⌋ > ⌊jf⌋), so that every part of the
/// trajectories is represented; at least the last block.
fn validation_blocks(windows: &[Window], fraction: f64) -> Vec<bool> {
    let block_len = (windows.len() / 10).clamp(1, MAX_BLOCK_WINDOWS);
    let mut marks = vec![false; windows.len()];
    let mut block = 0usize;
    let mut in_block = 0usize;
    let mut any = false;
    for (i, w) in windows.iter().enumerate() {
        if i > 0 && (in_block == block_len || w.run != windows[i - 1].run) {
            block += 1;
            in_block = 0;
        }
        let j = block as f64;
        marks[i] = ((j + 1.0) * fraction).floor() > (j * fraction).floor();
        any |= marks[i];
        in_block += 1;
    }
    if !any {
        let last_block_start = windows.len().saturating_sub(in_block);
        marks[last_block_start..].iter_mut().for_each(|m| *m = true);
    }
    marks
}

/// Training windows that share no cycle with a validation window.
fn training_mask(windows: &[Window], is_validation: &[bool]) -> Vec<bool> {
    let reach = WINDOW_REACH;
    let n = windows.len();
    let mut keep: Vec<bool> = is_validation.iter().map(|v| !v).collect();
    let mut last_val: Option<(usize, usize)> = None;
    for i in 0..n {
        if is_validation[i] {
            last_val = Some((windows[i].run, windows[i].k));
        } else if let Some((run, k)) = last_val {
            if run == windows[i].run && windows[i].k - k <= reach {
                keep[i] = false;
            }
        }
    }
    let mut next_val: Option<(usize, usize)> = None;
    for i in (0..n).rev() {
        if is_validation[i] {
            next_val = Some((windows[i].run, windows[i].k));
        } else if let Some((run, k)) = next_val {
            if run == windows[i].run && k - windows[i].k <= reach {
                keep[i] = false;
            }
        }
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive(n: usize, period: f64) -> Vec<LbmpcRecord> {
        (0..n)
            .map(|k| LbmpcRecord {
                t: k as f64 * period,
                mode: 1,
                flags: 0,
                cycle: CycleRecord {
                    error: [k as f64 * 0.01, (k % 7) as f64 * 0.02, 0.0],
                    predicted: [0.0; 30],
                    u_nlc: [0.3, 0.0],
                    v_des: [0.3; 20],
                    telemetry: [0.0, 0.0, 0.0, (k % 5) as f64],
                },
            })
            .collect()
    }

    #[test]
    fn windows_never_share_cycles_across_the_split() {
        let d = Dataset::from_cycles(
            &[(PathBuf::from("a.mcap"), drive(400, 0.1))],
            SplitOptions::default(),
        )
        .unwrap();
        let windows = 400 + 1 - WINDOW_CYCLES;
        assert_eq!(windows, 381);
        assert_eq!(d.recordings[0].windows, windows);
        assert_eq!(
            d.train_len() + d.validation_len() + d.dropped_windows,
            windows
        );
        // 381 windows, blocks of 38 (the 11th has 1), blocks 4 and 9 for
        // validation: 76.
        assert_eq!(d.validation_len(), 76);
        // Block 4 drops 20 on each side, block 9 20 before it and the last
        // window after it.
        assert_eq!(d.dropped_windows, 61);
    }

    #[test]
    fn gaps_and_nlc_cycles_cut_runs_and_a_short_drive_is_refused() {
        let mut cycles = drive(60, 0.1);
        cycles[30].mode = 0;
        for c in &mut cycles[40..] {
            c.t += 5.0;
        }
        let (summary, runs) = cut_runs(Path::new("b.mcap"), &cycles).unwrap();
        assert_eq!(summary.cycles_without_prediction, 1);
        assert_eq!(summary.longest_run, 30);
        assert_eq!(
            runs.len(),
            2,
            "the run of 9 cycles is too short, 30 and 20 are not"
        );
        assert_eq!(summary.runs, 2);
        assert_eq!(summary.windows, (30 + 1 - WINDOW_CYCLES) + 1);

        let err = cut_runs(Path::new("short.mcap"), &drive(15, 0.1)).unwrap_err();
        assert_eq!(err.path.as_deref(), Some(Path::new("short.mcap")));
        let msg = err.to_string();
        assert!(msg.starts_with("short.mcap: too short for l = 10"), "{msg}");
        assert!(msg.contains("it has 15 cycles"), "{msg}");
        assert!(msg.contains("needs 20"), "{msg}");
    }

    #[test]
    fn a_training_set_with_a_nan_row_is_refused_with_the_file_record_and_field() {
        let mut cycles = drive(100, 0.1);
        cycles[42].cycle.predicted[7] = f64::NAN;
        let err = Dataset::from_cycles(
            &[
                (PathBuf::from("good.mcap"), drive(100, 0.1)),
                (PathBuf::from("nan.mcap"), cycles),
            ],
            SplitOptions::default(),
        )
        .unwrap_err();
        assert_eq!(err.path.as_deref(), Some(Path::new("nan.mcap")));
        assert_eq!(
            err.to_string(),
            "nan.mcap: NaN row: record 42 (t = 4.200 s): `predicted`[7] is NaN"
        );
        let mut cycles = drive(100, 0.1);
        cycles[3].cycle.telemetry[0] = f64::INFINITY;
        let err = Dataset::from_cycles(
            &[(PathBuf::from("inf.mcap"), cycles)],
            SplitOptions::default(),
        )
        .unwrap_err();
        assert!(
            err.to_string().starts_with("inf.mcap: NaN row: record 3"),
            "{err}"
        );
        assert!(err.to_string().ends_with("`telemetry`[0] is inf"), "{err}");
    }
}
