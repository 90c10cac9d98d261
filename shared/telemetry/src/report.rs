//! Latency/jitter report: Markdown tables (µs) with budget checks, and PNG
//! histograms of wake-up lateness, compute time and end-to-end latency.
//!
//! Wake-up lateness is judged by what a process was granted:
//! - SCHED_FIFO woken by its own timer (the HAL) against the machine floor:
//!   p99 ≤ [`LatencyBudgets::lateness_p99_vs_cyclictest`] × cyclictest's p99
//!   (cyclictest runs at the RTC priority and sleeps on its timer too, so
//!   this is like for like);
//! - woken by the HAL's tick (the RTC loops, [`ReportInput::woken_by_tick`]):
//!   their lateness runs from the state's stamp, so it holds the HAL's own
//!   lateness, its step and publication and the event's wake-up, none of
//!   which cyclictest has. They are judged end to end instead (HAL state →
//!   every command back, [`LatencyBudgets::e2e_p99_us`]); their row shows
//!   the ratio to cyclictest for information;
//! - SCHED_OTHER (the OBC services) against its own period: p99 ≤
//!   [`LatencyBudgets::lateness_p99_fraction_of_period`] × period. The
//!   scheduler's timer slack and time sharing alone put such a process
//!   tens of µs late, far above a FIFO floor, and what matters for a 10 Hz
//!   planner or a 50 Hz controller is that it starts early enough in its
//!   period to finish within it.

use crate::plots::{plot_log_histogram, HistogramBar, Marker, PlotError};
use crate::publish_latency::LatencySummary;
use etna_contracts::samples::diag::{hist_bin_lower_ns, HIST_BINS};
use etna_contracts::Diag;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Why a report could not be written.
#[derive(Debug)]
pub struct ReportError {
    /// File concerned.
    pub path: PathBuf,
    /// What went wrong.
    pub reason: String,
}

impl std::fmt::Display for ReportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.reason)
    }
}

impl std::error::Error for ReportError {}

impl From<PlotError> for ReportError {
    fn from(e: PlotError) -> Self {
        Self {
            path: e.path,
            reason: e.reason,
        }
    }
}

/// Results of a cyclictest run on the same machine, µs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CyclictestResult {
    /// Minimum latency.
    pub min_us: f64,
    /// Mean latency.
    pub avg_us: f64,
    /// Median latency.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Maximum latency.
    pub max_us: f64,
    /// Histogram as cyclictest prints it: (latency bucket in µs, count), 1 µs buckets.
    pub histogram: Vec<(u64, u64)>,
}

/// Budgets the report checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyBudgets {
    /// HAL state stamp → command arrival, p99 upper bound, µs.
    pub e2e_p99_us: f64,
    /// SCHED_FIFO processes: wake-up lateness p99 may be at most this
    /// multiple of cyclictest's p99.
    pub lateness_p99_vs_cyclictest: f64,
    /// SCHED_OTHER processes: wake-up lateness p99 may be at most this
    /// fraction of the process' own period. At 1 a loop that is late by
    /// less than a period at p99 still steps once per period there (its
    /// realtime release skips, never bursts); more means skipped steps.
    pub lateness_p99_fraction_of_period: f64,
}

impl Default for LatencyBudgets {
    fn default() -> Self {
        Self {
            e2e_p99_us: 300.0,
            lateness_p99_vs_cyclictest: 1.5,
            lateness_p99_fraction_of_period: 1.0,
        }
    }
}

/// Everything a report is made of.
#[derive(Debug, Clone, Default)]
pub struct ReportInput {
    /// Heading of the report (scenario or run name).
    pub title: String,
    /// The last diagnostics sample of each process.
    pub processes: Vec<Diag>,
    /// cyclictest results, if it was run.
    pub cyclictest: Option<CyclictestResult>,
    /// Cycle period of each process by its diagnostics name, ns (the
    /// budget of a SCHED_OTHER process; without it its lateness is n/a).
    pub periods_ns: BTreeMap<String, u64>,
    /// Processes (by diagnostics name) woken by the HAL's tick rather than
    /// a timer of their own: the RTC loops, judged end to end.
    pub woken_by_tick: BTreeSet<String>,
    /// Publish → record latency per service of a realtime recording
    /// (`None`: not measured, e.g. lockstep, where log time is the stamp).
    pub publish_to_record: Option<BTreeMap<String, LatencySummary>>,
    /// Further results as key/value lines (tracking RMSE, recorder losses, ...).
    pub extra: Vec<(String, String)>,
}

/// Files written by [`write_report`].
#[derive(Debug, Clone, PartialEq)]
pub struct ReportFiles {
    /// `report.md`.
    pub markdown: PathBuf,
    /// Every PNG written, in the order the report lists them.
    pub histograms: Vec<PathBuf>,
}

/// Outcome of one budget check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BudgetStatus {
    /// Within budget.
    Pass,
    /// Over budget.
    Fail,
    /// Not checkable (no reference measurement, no samples).
    NotApplicable,
    /// Judged by another budget of the report (the end-to-end one).
    JudgedElsewhere,
}

impl BudgetStatus {
    fn check(value: f64, limit: Option<f64>) -> Self {
        match limit {
            Some(limit) if value <= limit => Self::Pass,
            Some(_) => Self::Fail,
            None => Self::NotApplicable,
        }
    }

    fn label(self) -> &'static str {
        match self {
            Self::Pass => "PASS",
            Self::Fail => "FAIL",
            Self::NotApplicable => "n/a",
            Self::JudgedElsewhere => "—",
        }
    }
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1000.0)
}

fn signed_us(ns: i64) -> String {
    format!("{:.1}", ns as f64 / 1000.0)
}

/// The publish → record latency table in Markdown, µs, one row per service.
pub fn publish_to_record_table(latencies: &BTreeMap<String, LatencySummary>) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "| service | messages | min | p50 | p99 | max |");
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    for (service, l) in latencies {
        let _ = writeln!(
            md,
            "| {service} | {} | {} | {} | {} | {} |",
            l.count,
            signed_us(l.min_ns),
            signed_us(l.p50_ns),
            signed_us(l.p99_ns),
            signed_us(l.max_ns),
        );
    }
    md
}

/// Process name usable in a file name.
fn file_stem(process: &str) -> String {
    let stem: String = process
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() {
        "unnamed".into()
    } else {
        stem
    }
}

fn sched_label(policy: u32) -> String {
    match policy {
        0 => "SCHED_OTHER".into(),
        1 => "SCHED_FIFO".into(),
        p => format!("policy {p}"),
    }
}

/// Granted SCHED_FIFO.
fn is_fifo(diag: &Diag) -> bool {
    diag.sched_policy == 1
}

/// The lateness budget of one process: its p99 limit in µs and how it was
/// derived, or why there is none.
#[derive(Debug, Clone, PartialEq)]
pub enum LatenessBudget {
    /// p99 ≤ `limit_us`.
    Limit {
        /// The p99 limit, µs.
        limit_us: f64,
        /// How it follows from the budgets, e.g. "1.5 × cyclictest p99 22.0".
        basis: String,
    },
    /// Not checkable, with the reason shown in the report.
    NotApplicable(&'static str),
    /// Woken by the HAL's tick: judged end to end; the ratio of its p99 to
    /// cyclictest's, if cyclictest ran, for information.
    EndToEnd {
        /// p99 / cyclictest's p99.
        ratio_to_cyclictest: Option<f64>,
    },
}

impl LatenessBudget {
    fn limit_us(&self) -> Option<f64> {
        match self {
            Self::Limit { limit_us, .. } => Some(*limit_us),
            Self::NotApplicable(_) | Self::EndToEnd { .. } => None,
        }
    }

    fn text(&self) -> String {
        match self {
            Self::Limit { limit_us, basis } => format!("≤ {limit_us:.1} ({basis})"),
            Self::NotApplicable(why) => (*why).into(),
            Self::EndToEnd {
                ratio_to_cyclictest,
            } => match ratio_to_cyclictest {
                Some(r) => {
                    format!("woken by the HAL's tick ({r:.2} × cyclictest p99): see end to end")
                }
                None => "woken by the HAL's tick: see end to end".into(),
            },
        }
    }
}

/// The lateness budget of `diag`: SCHED_FIFO against cyclictest, SCHED_OTHER
/// against its own period, a process woken by the HAL's tick end to end
/// (see the module docs).
pub fn lateness_budget(
    diag: &Diag,
    input: &ReportInput,
    budgets: &LatencyBudgets,
) -> LatenessBudget {
    if input.woken_by_tick.contains(diag.process.as_str()) {
        return LatenessBudget::EndToEnd {
            ratio_to_cyclictest: input
                .cyclictest
                .as_ref()
                .map(|c| diag.lateness_ns[1] as f64 / 1000.0 / c.p99_us.max(1.0)),
        };
    }
    if is_fifo(diag) {
        return match &input.cyclictest {
            Some(c) => LatenessBudget::Limit {
                limit_us: c.p99_us * budgets.lateness_p99_vs_cyclictest,
                basis: format!(
                    "{} × cyclictest p99 {:.1}",
                    budgets.lateness_p99_vs_cyclictest, c.p99_us
                ),
            },
            None => LatenessBudget::NotApplicable("no cyclictest"),
        };
    }
    match input.periods_ns.get(diag.process.as_str()) {
        Some(&period_ns) if period_ns > 0 => {
            let period_us = period_ns as f64 / 1000.0;
            LatenessBudget::Limit {
                limit_us: period_us * budgets.lateness_p99_fraction_of_period,
                basis: format!(
                    "{} × period {period_us:.1}, SCHED_OTHER",
                    budgets.lateness_p99_fraction_of_period
                ),
            }
        }
        _ => LatenessBudget::NotApplicable("SCHED_OTHER, period unknown"),
    }
}

/// Status of the lateness budget of one process (n/a without cycles).
pub fn lateness_status(diag: &Diag, input: &ReportInput, budgets: &LatencyBudgets) -> BudgetStatus {
    if diag.cycles == 0 {
        return BudgetStatus::NotApplicable;
    }
    match lateness_budget(diag, input, budgets) {
        LatenessBudget::EndToEnd { .. } => BudgetStatus::JudgedElsewhere,
        budget => BudgetStatus::check(diag.lateness_ns[1] as f64 / 1000.0, budget.limit_us()),
    }
}

/// Status of the end-to-end budget of one process (n/a without samples).
pub fn e2e_status(diag: &Diag, budgets: &LatencyBudgets) -> BudgetStatus {
    if diag.e2e_count == 0 {
        return BudgetStatus::NotApplicable;
    }
    BudgetStatus::check(diag.e2e_ns[1] as f64 / 1000.0, Some(budgets.e2e_p99_us))
}

/// PNG file names of the report, in listing order: (file name, what it shows).
fn histogram_files(input: &ReportInput) -> Vec<(String, String)> {
    let mut files = Vec::new();
    for d in &input.processes {
        let name = d.process.as_str();
        let stem = file_stem(name);
        files.push((
            format!("lateness_{stem}.png"),
            format!("wake-up lateness, {name}"),
        ));
        files.push((
            format!("compute_{stem}.png"),
            format!("compute time, {name}"),
        ));
    }
    let mut first_e2e = true;
    for d in input.processes.iter().filter(|d| d.e2e_count > 0) {
        let name = d.process.as_str();
        let file = if first_e2e {
            "e2e_hal.png".to_string()
        } else {
            format!("e2e_{}.png", file_stem(name))
        };
        first_e2e = false;
        files.push((file, format!("HAL state → command latency, {name}")));
    }
    if input
        .cyclictest
        .as_ref()
        .is_some_and(|c| !c.histogram.is_empty())
    {
        files.push(("cyclictest.png".into(), "cyclictest latency".into()));
    }
    files
}

/// The Markdown text of the report.
pub fn render_markdown(input: &ReportInput, budgets: &LatencyBudgets) -> String {
    let mut md = String::new();
    let title = if input.title.is_empty() {
        "Latency and jitter report"
    } else {
        input.title.as_str()
    };
    let _ = writeln!(md, "# {title}\n");
    let mut failures = 0usize;

    let _ = writeln!(md, "## Processes\n");
    let _ = writeln!(
        md,
        "| process | cycles | overruns | faults | foreign samples | policy | priority | cpu | mlocked |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---|---:|---:|---|");
    for d in &input.processes {
        let cpu = if d.cpu < 0 {
            "none".to_string()
        } else {
            d.cpu.to_string()
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            d.process.as_str(),
            d.cycles,
            d.overruns,
            d.faults,
            d.foreign_samples,
            sched_label(d.sched_policy),
            d.priority,
            cpu,
            if d.mlocked == 1 { "yes" } else { "no" },
        );
    }

    for d in input.processes.iter().filter(|d| d.test_hook_drops > 0) {
        let _ = writeln!(
            md,
            "\n**Test hook:** {} dropped {} of its published samples (`ETNA_TEST_DROP`); \
             these figures are of a run with injected losses.",
            d.process.as_str(),
            d.test_hook_drops
        );
    }

    let _ = writeln!(md, "\n## Wake-up lateness [µs]\n");
    let _ = writeln!(
        md,
        "| process | p50 | p99 | p99.9 | max | budget p99 | status |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---|---|");
    for d in &input.processes {
        let status = lateness_status(d, input, budgets);
        failures += usize::from(status == BudgetStatus::Fail);
        let budget_text = lateness_budget(d, input, budgets).text();
        let l = d.lateness_ns;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            d.process.as_str(),
            us(l[0]),
            us(l[1]),
            us(l[2]),
            us(l[3]),
            budget_text,
            status.label(),
        );
    }

    let _ = writeln!(md, "\n## Compute time [µs]\n");
    let _ = writeln!(md, "| process | p50 | p99 | p99.9 | max | overruns |");
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    for d in &input.processes {
        let c = d.compute_ns;
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} |",
            d.process.as_str(),
            us(c[0]),
            us(c[1]),
            us(c[2]),
            us(c[3]),
            d.overruns,
        );
    }

    let e2e: Vec<&Diag> = input.processes.iter().filter(|d| d.e2e_count > 0).collect();
    if !e2e.is_empty() {
        let _ = writeln!(md, "\n## HAL state → commands, end to end [µs]\n");
        let _ = writeln!(
            md,
            "| process | samples | p50 | p99 | p99.9 | max | budget p99 | status |"
        );
        let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|---|---|");
        for d in e2e {
            let status = e2e_status(d, budgets);
            failures += usize::from(status == BudgetStatus::Fail);
            let e = d.e2e_ns;
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | ≤ {:.1} | {} |",
                d.process.as_str(),
                d.e2e_count,
                us(e[0]),
                us(e[1]),
                us(e[2]),
                us(e[3]),
                budgets.e2e_p99_us,
                status.label(),
            );
        }
    }

    if let Some(c) = &input.cyclictest {
        let _ = writeln!(md, "\n## cyclictest [µs]\n");
        let _ = writeln!(md, "| min | avg | p50 | p99 | p99.9 | max |");
        let _ = writeln!(md, "|---:|---:|---:|---:|---:|---:|");
        let _ = writeln!(
            md,
            "| {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
            c.min_us, c.avg_us, c.p50_us, c.p99_us, c.p999_us, c.max_us
        );
    }

    if let Some(latencies) = &input.publish_to_record {
        let _ = writeln!(md, "\n## Publish → record latency [µs]\n");
        let _ = writeln!(
            md,
            "Per bus service: MCAP log time (the recorder took the sample off the bus) − \
             publish time (the publisher's stamp), both CLOCK_MONOTONIC; it includes the \
             recorder's own wake-up, and across hosts the link (clocks synchronised).\n"
        );
        md.push_str(&publish_to_record_table(latencies));
    }

    if !input.extra.is_empty() {
        let _ = writeln!(md, "\n## Results\n");
        let _ = writeln!(md, "| quantity | value |");
        let _ = writeln!(md, "|---|---|");
        for (key, value) in &input.extra {
            let _ = writeln!(md, "| {key} | {value} |");
        }
    }

    let _ = writeln!(md, "\n## Budgets\n");
    let _ = writeln!(
        md,
        "{}: {failures} budget(s) exceeded.",
        if failures == 0 { "PASS" } else { "FAIL" }
    );

    let _ = writeln!(md, "\n## Histograms\n");
    for (file, what) in histogram_files(input) {
        let _ = writeln!(md, "![{what}]({file})\n");
    }
    md
}

/// Bars of a `Diag` histogram in µs; bin 0 (below the first edge) and the
/// overflow bin are drawn one bin-width beyond the finite range.
pub fn diag_histogram_bars(bins: &[u64; HIST_BINS]) -> Vec<HistogramBar> {
    // The finite bins are geometric: bin 0 gets the edge one ratio below bin 1's.
    let ratio = hist_bin_lower_ns(2) / hist_bin_lower_ns(1);
    (0..HIST_BINS)
        .map(|i| {
            let lower = if i == 0 {
                hist_bin_lower_ns(1) / ratio
            } else {
                hist_bin_lower_ns(i)
            };
            HistogramBar {
                lower: lower / 1000.0,
                upper: hist_bin_lower_ns(i + 1) / 1000.0,
                count: bins[i],
            }
        })
        .collect()
}

fn cyclictest_bars(histogram: &[(u64, u64)]) -> Vec<HistogramBar> {
    histogram
        .iter()
        .map(|&(bucket_us, count)| HistogramBar {
            // Bucket 0 (< 1 µs) is drawn as [0.5, 1) on the log axis.
            lower: if bucket_us == 0 {
                0.5
            } else {
                bucket_us as f64
            },
            upper: bucket_us as f64 + 1.0,
            count,
        })
        .collect()
}

/// Writes `report.md` and the histogram PNGs into `dir` (created if missing).
pub fn write_report(
    dir: impl AsRef<Path>,
    input: &ReportInput,
    budgets: &LatencyBudgets,
) -> Result<ReportFiles, ReportError> {
    let dir = dir.as_ref();
    std::fs::create_dir_all(dir).map_err(|e| ReportError {
        path: dir.to_path_buf(),
        reason: format!("cannot create directory: {e}"),
    })?;
    let mut histograms = Vec::new();
    let mut files = histogram_files(input).into_iter();
    for d in &input.processes {
        let name = d.process.as_str();
        let lateness_label = match lateness_budget(d, input, budgets) {
            LatenessBudget::Limit { basis, .. } => format!("budget p99 ≤ {basis}"),
            LatenessBudget::NotApplicable(_) | LatenessBudget::EndToEnd { .. } => String::new(),
        };
        let lateness_marker = lateness_budget(d, input, budgets)
            .limit_us()
            .map(|x| Marker {
                x,
                label: &lateness_label,
            });
        for (bins, what, x_label, marker) in [
            (
                &d.lateness_hist,
                "Wake-up lateness",
                "lateness [µs] (log)",
                lateness_marker,
            ),
            (
                &d.compute_hist,
                "Compute time",
                "compute time [µs] (log)",
                None,
            ),
        ] {
            let (file, _) = files.next().expect("one file per process histogram");
            let path = dir.join(file);
            let title = format!("{what}: {name} ({} cycles)", d.cycles);
            plot_log_histogram(&path, &diag_histogram_bars(bins), &title, x_label, marker)?;
            histograms.push(path);
        }
    }
    let e2e_label = format!("budget p99 ≤ {:.0} µs", budgets.e2e_p99_us);
    for d in input.processes.iter().filter(|d| d.e2e_count > 0) {
        let (file, _) = files.next().expect("one file per e2e histogram");
        let path = dir.join(file);
        let title = format!(
            "HAL state → command: {} ({} samples)",
            d.process.as_str(),
            d.e2e_count
        );
        plot_log_histogram(
            &path,
            &diag_histogram_bars(&d.e2e_hist),
            &title,
            "end-to-end latency [µs] (log)",
            Some(Marker {
                x: budgets.e2e_p99_us,
                label: &e2e_label,
            }),
        )?;
        histograms.push(path);
    }
    if let Some((file, _)) = files.next() {
        let c = input
            .cyclictest
            .as_ref()
            .expect("cyclictest.png is listed only with a cyclictest histogram");
        let path = dir.join(file);
        plot_log_histogram(
            &path,
            &cyclictest_bars(&c.histogram),
            "cyclictest latency",
            "latency [µs] (log)",
            None,
        )?;
        histograms.push(path);
    }
    let markdown = dir.join("report.md");
    std::fs::write(&markdown, render_markdown(input, budgets)).map_err(|e| ReportError {
        path: markdown.clone(),
        reason: format!("cannot write: {e}"),
    })?;
    Ok(ReportFiles {
        markdown,
        histograms,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::samples::diag::hist_bin;
    use etna_contracts::FixedName;

    /// A diagnostics sample whose histograms hold `samples_ns`.
    fn diag(name: &str, lateness: [u64; 4], compute: [u64; 4], e2e: Option<[u64; 4]>) -> Diag {
        let mut d = Diag {
            process: FixedName::new(name),
            cycles: 60_000,
            overruns: 2,
            faults: 1,
            foreign_samples: 7,
            sched_policy: 1,
            priority: 80,
            cpu: 1,
            mlocked: 1,
            lateness_ns: lateness,
            compute_ns: compute,
            ..Diag::default()
        };
        for (i, ns) in [3_000.0, 8_000.0, 12_000.0, 45_000.0, 250_000.0]
            .iter()
            .enumerate()
        {
            d.lateness_hist[hist_bin(*ns)] += 10u64.pow(4 - i as u32);
            d.compute_hist[hist_bin(ns * 2.0)] += 10u64.pow(4 - i as u32);
        }
        if let Some(e2e) = e2e {
            d.e2e_ns = e2e;
            d.e2e_count = 59_990;
            d.e2e_hist[hist_bin(150_000.0)] = 59_000;
            d.e2e_hist[hist_bin(400_000.0)] = 990;
        }
        d
    }

    fn input() -> ReportInput {
        ReportInput {
            title: "lockstep figure-eight".into(),
            processes: vec![
                diag(
                    "hal_sim",
                    [4_000, 30_000, 60_000, 120_000],
                    [12_000, 45_500, 80_000, 95_000],
                    Some([150_000, 280_400, 390_000, 410_000]),
                ),
                diag(
                    "lbmpc",
                    [5_000, 40_000, 70_000, 90_000],
                    [900_000, 2_500_000, 3_000_000, 3_100_000],
                    None,
                ),
            ],
            cyclictest: Some(CyclictestResult {
                min_us: 1.0,
                avg_us: 4.2,
                p50_us: 4.0,
                p99_us: 22.0,
                p999_us: 40.0,
                max_us: 75.0,
                histogram: vec![(0, 3), (1, 50), (4, 9_000), (22, 90), (75, 1)],
            }),
            periods_ns: BTreeMap::new(),
            woken_by_tick: BTreeSet::new(),
            publish_to_record: None,
            extra: vec![
                ("tracking RMSE (translation)".into(), "0.031 m".into()),
                ("recorder losses etna/hal/state".into(), "0".into()),
            ],
        }
    }

    #[test]
    fn markdown_tables_are_in_microseconds_with_budget_checks() {
        let md = render_markdown(&input(), &LatencyBudgets::default());
        assert!(md.starts_with("# lockstep figure-eight\n"));
        assert!(
            md.contains("| hal_sim | 60000 | 2 | 1 | 7 | SCHED_FIFO | 80 | 1 | yes |"),
            "{md}"
        );
        // Lateness limit 1.5 × 22 µs = 33 µs: 30 µs passes, 40 µs fails.
        assert!(
            md.contains("| hal_sim | 4.0 | 30.0 | 60.0 | 120.0 | ≤ 33.0 (1.5 × cyclictest p99 22.0) | PASS |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| lbmpc | 5.0 | 40.0 | 70.0 | 90.0 | ≤ 33.0 (1.5 × cyclictest p99 22.0) | FAIL |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| lbmpc | 900.0 | 2500.0 | 3000.0 | 3100.0 | 2 |"),
            "{md}"
        );
        // Only the HAL has end-to-end samples; 280.4 µs ≤ 300 µs.
        assert!(
            md.contains("| hal_sim | 59990 | 150.0 | 280.4 | 390.0 | 410.0 | ≤ 300.0 | PASS |"),
            "{md}"
        );
        assert!(!md.contains("| lbmpc | 0 |"), "{md}");
        assert!(
            md.contains("| 1.0 | 4.2 | 4.0 | 22.0 | 40.0 | 75.0 |"),
            "{md}"
        );
        assert!(
            md.contains("| tracking RMSE (translation) | 0.031 m |"),
            "{md}"
        );
        assert!(md.contains("FAIL: 1 budget(s) exceeded."), "{md}");
        for png in [
            "lateness_hal_sim.png",
            "compute_lbmpc.png",
            "e2e_hal.png",
            "cyclictest.png",
        ] {
            assert!(md.contains(&format!("]({png})")), "{png} not linked");
        }
    }

    #[test]
    fn e2e_budget_fails_above_300_us_and_lateness_is_na_without_cyclictest() {
        let mut input = input();
        input.processes[0].e2e_ns[1] = 305_000;
        input.cyclictest = None;
        let budgets = LatencyBudgets::default();
        assert_eq!(
            e2e_status(&input.processes[0], &budgets),
            BudgetStatus::Fail
        );
        assert_eq!(
            e2e_status(&input.processes[1], &budgets),
            BudgetStatus::NotApplicable
        );
        assert_eq!(
            lateness_status(&input.processes[1], &input, &budgets),
            BudgetStatus::NotApplicable
        );
        let md = render_markdown(&input, &budgets);
        assert!(
            md.contains("| 305.0 | 390.0 | 410.0 | ≤ 300.0 | FAIL |"),
            "{md}"
        );
        assert!(md.contains("| no cyclictest | n/a |"), "{md}");
        assert!(!md.contains("cyclictest.png"));
    }

    /// An OBC process at SCHED_OTHER with lateness p99 `p99_ns`.
    fn obc(name: &str, p99_ns: u64) -> Diag {
        Diag {
            sched_policy: 0,
            priority: 0,
            ..diag(name, [60_000, p99_ns, p99_ns, p99_ns], [5_000; 4], None)
        }
    }

    #[test]
    fn sched_other_processes_are_held_to_a_fraction_of_their_own_period() {
        let mut input = input();
        input.processes.truncate(1); // hal_sim, FIFO: 30 µs ≤ 1.5 × 22 µs
                                     // lbmpc at 50 Hz: 2.5 ms ≤ 20 ms; planner at 10 Hz: 130 ms > 100 ms;
                                     // ekf at 1 kHz: 180 µs ≤ 1 ms; the recorder has no period.
        input.processes.extend([
            obc("lbmpc", 2_500_000),
            obc("planner", 130_000_000),
            obc("ekf", 180_000),
            obc("recorder", 900_000),
        ]);
        input.periods_ns = [
            ("lbmpc", 20_000_000),
            ("planner", 100_000_000),
            ("ekf", 1_000_000),
        ]
        .into_iter()
        .map(|(n, p)| (n.to_string(), p))
        .collect();
        let b = LatencyBudgets::default();
        let status: Vec<BudgetStatus> = input
            .processes
            .iter()
            .map(|d| lateness_status(d, &input, &b))
            .collect();
        use BudgetStatus::*;
        assert_eq!(status, [Pass, Pass, Fail, Pass, NotApplicable]);
        assert_eq!(
            lateness_budget(&input.processes[1], &input, &b),
            LatenessBudget::Limit {
                limit_us: 20_000.0,
                basis: "1 × period 20000.0, SCHED_OTHER".into()
            }
        );
        let md = render_markdown(&input, &b);
        assert!(
            md.contains("| lbmpc | 60.0 | 2500.0 | 2500.0 | 2500.0 | ≤ 20000.0 (1 × period 20000.0, SCHED_OTHER) | PASS |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| recorder | 60.0 | 900.0 | 900.0 | 900.0 | SCHED_OTHER, period unknown | n/a |"
            ),
            "{md}"
        );
        assert!(md.contains("FAIL: 1 budget(s) exceeded."), "{md}");
        // The FIFO floor does not apply to them: without cyclictest only the
        // FIFO process becomes n/a.
        input.cyclictest = None;
        input.processes[2] = obc("planner", 20_000_000);
        assert_eq!(
            lateness_status(&input.processes[0], &input, &b),
            NotApplicable
        );
        let md = render_markdown(&input, &b);
        assert!(md.contains("PASS: 0 budget(s) exceeded."), "{md}");
    }

    #[test]
    fn loops_woken_by_the_hal_tick_are_judged_end_to_end_not_against_cyclictest() {
        let mut input = input();
        input.processes.truncate(1); // hal_sim, its timer: 30 µs ≤ 1.5 × 22 µs
        let mut steering = diag(
            "steering_position_loop",
            [40_000, 57_200, 98_000, 415_000],
            [1_400, 3_000, 4_200, 32_000],
            None,
        );
        steering.priority = 70;
        input.processes.push(steering);
        let b = LatencyBudgets::default();
        // As a timer-woken FIFO process its 57.2 µs would fail the 33 µs.
        assert_eq!(
            lateness_status(&input.processes[1], &input, &b),
            BudgetStatus::Fail
        );
        input.woken_by_tick = ["steering_position_loop".to_string()].into();
        assert_eq!(
            lateness_status(&input.processes[1], &input, &b),
            BudgetStatus::JudgedElsewhere
        );
        // 57.2 / 22.0 = 2.60.
        assert_eq!(
            lateness_budget(&input.processes[1], &input, &b).text(),
            "woken by the HAL's tick (2.60 × cyclictest p99): see end to end"
        );
        // The HAL's own timer still meets the floor's budget.
        assert_eq!(
            lateness_status(&input.processes[0], &input, &b),
            BudgetStatus::Pass
        );
        let md = render_markdown(&input, &b);
        assert!(
            md.contains("| steering_position_loop | 40.0 | 57.2 | 98.0 | 415.0 | woken by the HAL's tick (2.60 × cyclictest p99): see end to end | — |"),
            "{md}"
        );
        assert!(md.contains("PASS: 0 budget(s) exceeded."), "{md}");
        // Its end-to-end budget is the HAL's, still counted.
        input.processes[0].e2e_ns[1] = 305_000;
        assert!(
            render_markdown(&input, &b).contains("FAIL: 1 budget(s) exceeded."),
            "{md}"
        );
    }

    #[test]
    fn publish_to_record_latency_is_a_table_in_microseconds_only_when_measured() {
        let mut input = input();
        let md = render_markdown(&input, &LatencyBudgets::default());
        assert!(!md.contains("Publish → record"), "{md}");
        input.publish_to_record = Some(BTreeMap::from([(
            "etna/hal/platform_state".to_string(),
            LatencySummary {
                count: 9_990,
                min_ns: -1_500,
                p50_ns: 612_340,
                p99_ns: 1_830_000,
                max_ns: 4_210_000,
            },
        )]));
        let md = render_markdown(&input, &LatencyBudgets::default());
        assert!(md.contains("## Publish → record latency [µs]"), "{md}");
        assert!(
            md.contains("| etna/hal/platform_state | 9990 | -1.5 | 612.3 | 1830.0 | 4210.0 |"),
            "{md}"
        );
    }

    #[test]
    fn a_process_without_cycles_has_no_lateness_budget() {
        let mut d = obc("recorder", 0);
        d.cycles = 0;
        let mut input = input();
        input.periods_ns.insert("recorder".into(), 1_000_000);
        assert_eq!(
            lateness_status(&d, &input, &LatencyBudgets::default()),
            BudgetStatus::NotApplicable
        );
    }

    #[test]
    fn histogram_bars_follow_the_diag_bins() {
        let mut bins = [0u64; HIST_BINS];
        bins[0] = 1;
        bins[HIST_BINS - 1] = 2;
        let bars = diag_histogram_bars(&bins);
        assert_eq!(bars.len(), HIST_BINS);
        assert_eq!((bars[0].count, bars[HIST_BINS - 1].count), (1, 2));
        assert_eq!(bars[1].lower, 1.0); // HIST_MIN_NS = 1 µs
        for (i, w) in bars.windows(2).enumerate() {
            assert_eq!(w[0].upper, w[1].lower);
            assert!(w[0].lower < w[0].upper);
            // The geometric middle of bar i (in ns) falls into Diag bin i.
            if i > 0 {
                let mid_ns = (w[0].lower * w[0].upper).sqrt() * 1000.0;
                assert_eq!(hist_bin(mid_ns), i);
            }
        }
    }

    #[test]
    fn write_report_produces_markdown_and_pngs() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("report");
        let files = write_report(&out, &input(), &LatencyBudgets::default()).unwrap();
        let md = std::fs::read_to_string(&files.markdown).unwrap();
        assert_eq!(md, render_markdown(&input(), &LatencyBudgets::default()));
        let names: Vec<String> = files
            .histograms
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "lateness_hal_sim.png",
                "compute_hal_sim.png",
                "lateness_lbmpc.png",
                "compute_lbmpc.png",
                "e2e_hal.png",
                "cyclictest.png"
            ]
        );
        for png in &files.histograms {
            let bytes = std::fs::read(png).unwrap();
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", png.display());
            assert!(
                bytes.len() > 10_000,
                "{} is {} bytes",
                png.display(),
                bytes.len()
            );
        }
        if let Ok(keep) = std::env::var("ETNA_KEEP_REPORT") {
            for p in files.histograms.iter().chain([&files.markdown]) {
                std::fs::copy(p, std::path::Path::new(&keep).join(p.file_name().unwrap())).unwrap();
            }
        }
    }

    #[test]
    fn file_stems_are_safe() {
        assert_eq!(file_stem("hal sim/1"), "hal_sim_1");
        assert_eq!(file_stem(""), "unnamed");
    }
}
