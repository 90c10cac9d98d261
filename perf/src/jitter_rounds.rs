//! The jitter benchmarks' method (jitter_bench: etna's executor with an
//! idle node; ethercat_bench: the HAL over the EtherCAT adapter on a veth
//! pair): a 1 kHz loop under the realtime HAL shell `run_hal`, measured by
//! its own final diagnostics, alternating in R rounds with cyclictest at
//! the same SCHED_FIFO priority, CPU and interval, cyclictest right before
//! and right after every round. This VM's host drifts by several times over
//! a minute, so each round is divided by the mean of its two neighbours and
//! the budget reads the median round.

use crate::latency::ratio;
use crate::percentile_plot::nines;
use etna_contracts::services::diag_service;
use etna_contracts::Diag;
use etna_deploy::cyclictest::{self, CyclictestResult, CyclictestSettings};
use etna_runtime::{ipc, run_hal, ClockMode, CommonArgs, Exit, HalOptions, Node};
use serde_json::{json, Value};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The command-line options of a jitter benchmark's rounds.
#[derive(clap::Args, Debug)]
pub struct RoundArgs {
    /// Seconds of the loop in all (as many of cyclictest, plus one round);
    /// overrides --quick/--smoke.
    #[arg(long)]
    pub duration: Option<u64>,
    /// Rounds the duration is split into (default 6; --quick 2; --smoke 1).
    #[arg(long)]
    pub rounds: Option<u64>,
    /// CPU of the measuring thread (the graph's RTC CPU).
    #[arg(long, default_value_t = 1)]
    pub cpu: usize,
    /// SCHED_FIFO priority (the graph's HAL priority).
    #[arg(long, default_value_t = 80)]
    pub priority: u8,
}

impl RoundArgs {
    /// Where the loop runs, the rounds and the seconds of each: 60 s in 6
    /// rounds (full), 10 s in 2 (quick), 1 s in 1 (smoke).
    pub fn plan(&self, mode: &crate::bench_mode::BenchMode) -> (Loop, u64, u64) {
        let total_s = self.duration.unwrap_or(mode.pick(60, 10, 1));
        let rounds = self
            .rounds
            .unwrap_or(mode.pick(6, 2, 1))
            .clamp(1, total_s.max(1));
        let at = Loop {
            cpu: self.cpu,
            priority: self.priority,
        };
        (at, rounds, (total_s / rounds).max(1))
    }
}

/// Where the loop and cyclictest run.
#[derive(Debug, Clone, Copy)]
pub struct Loop {
    /// CPU of the measuring thread (the graph's RTC CPU).
    pub cpu: usize,
    /// SCHED_FIFO priority (the graph's HAL priority).
    pub priority: u8,
}

/// The runs of [`alternate`].
pub struct Rounds {
    /// cyclictest before the first round and after each.
    pub floors: Vec<Result<CyclictestResult, String>>,
    /// The loop's final diagnostics per round.
    pub runs: Vec<Diag>,
    /// Seconds per round.
    pub round_s: u64,
}

/// What one cyclictest run gave, or why none.
pub fn run_cyclictest(args: &Loop, duration_s: u64) -> Result<CyclictestResult, String> {
    let binary = cyclictest::find_on_path()
        .ok_or("cyclictest not installed (apt-get install rt-tests): skipped")?;
    let settings = CyclictestSettings {
        priority: args.priority,
        interval_us: 1000,
        duration_s,
        histogram_max_us: 20_000,
    };
    let log = std::env::temp_dir().join(format!("etna_perf_cyclictest_{}.log", std::process::id()));
    let out_file = std::fs::File::create(&log).map_err(|e| format!("{}: {e}", log.display()))?;
    let mut child = Command::new(binary)
        .args(["-m", "-q", "-t", "1", "-a"])
        .arg(args.cpu.to_string())
        .arg("-p")
        .arg(args.priority.to_string())
        .arg("-i")
        .arg("1000")
        .arg("-D")
        .arg(duration_s.to_string())
        .arg("-h")
        .arg(settings.histogram_max_us.to_string())
        // To a file, not a pipe: the histogram is 20 000 lines, more than a
        // pipe buffer, and cyclictest would block writing it.
        .stdin(Stdio::null())
        .stdout(Stdio::from(
            out_file.try_clone().map_err(|e| e.to_string())?,
        ))
        .stderr(Stdio::from(out_file))
        .spawn()
        .map_err(|e| format!("cannot start cyclictest: {e}"))?;
    let deadline = Instant::now() + Duration::from_secs(duration_s + 10);
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(50)),
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return Err("cyclictest did not finish in time".into());
            }
        }
    }
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    cyclictest::parse(&text, settings).map_err(|e| {
        let last = text
            .lines()
            .rev()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("(no output)");
        format!("cyclictest gave no result ({e}): {last}")
    })
}

/// Runs the HAL shell `run_hal` over the node `make` builds (in its
/// thread: a node need not be `Send`) for `duration_s` on the loop's CPU and
/// priority, and returns its final diagnostics (`etna/diag/<diag_name>`).
pub fn run_round<N: Node + 'static>(
    args: &Loop,
    diag_name: &str,
    duration_s: u64,
    make: impl FnOnce(u64) -> Result<N, String> + Send + 'static,
) -> Result<Diag, String> {
    let node = ipc::create_node("perf_jitter_watch")?;
    let sub = ipc::subscriber::<Diag>(&node, &diag_service(diag_name))?;
    let common = CommonArgs {
        clock: ClockMode::Realtime,
        scenario: None,
        cpu: Some(args.cpu),
        priority: Some(args.priority),
        no_mlock: false,
        stall_timeout_s: 30.0,
    };
    let ticks = duration_s * 1000;
    let opts = HalOptions {
        ticks,
        participants: 0,
        startup_timeout_s: 1.0,
    };
    let worker = std::thread::spawn(move || match make(ticks) {
        Ok(mut n) => run_hal(&mut n, &common, &opts),
        Err(e) => Exit::Failed(e),
    });
    let mut last: Option<Diag> = None;
    let deadline = Instant::now() + Duration::from_secs(duration_s + 20);
    while !worker.is_finished() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(100));
        while let Ok(Some(s)) = sub.receive() {
            last = Some(*s.payload());
        }
    }
    if !worker.is_finished() {
        return Err("the loop did not finish in time".into());
    }
    let exit = worker
        .join()
        .map_err(|_| "the loop's thread panicked".to_string())?;
    while let Ok(Some(s)) = sub.receive() {
        last = Some(*s.payload());
    }
    if let Exit::Failed(e) = exit {
        return Err(format!("the loop failed: {e}"));
    }
    last.ok_or_else(|| "the loop published no diagnostics".to_string())
}

/// cyclictest before and after each of `rounds` rounds of `round_s` s of
/// the loop (`round` runs one): ct[0], loop[0], ct[1], …, loop[R−1], ct[R].
pub fn alternate(
    args: &Loop,
    rounds: u64,
    round_s: u64,
    mut round: impl FnMut(u64) -> Result<Diag, String>,
) -> Result<Rounds, String> {
    let mut floors = vec![run_cyclictest(args, round_s)];
    let mut runs = Vec::new();
    for _ in 0..rounds {
        runs.push(round(round_s)?);
        floors.push(run_cyclictest(args, round_s));
    }
    Ok(Rounds {
        floors,
        runs,
        round_s,
    })
}

pub fn ct_json(r: &Result<CyclictestResult, String>) -> Value {
    match r {
        Ok(r) => {
            json!({"p50_us": r.p50_us, "p99_us": r.p99_us, "p999_us": r.p99_9_us, "max_us": r.max_us,
                         "min_us": r.min_us, "avg_us": r.avg_us, "samples": r.samples, "overflows": r.overflows})
        }
        Err(e) => json!({"error": e}),
    }
}

pub fn ct_curve(name: &str, r: &CyclictestResult) -> Value {
    let total: u64 = r.histogram.iter().sum::<u64>() + r.overflows;
    let mut points = Vec::new();
    let mut acc = 0u64;
    let qs = [0.0, 0.5, 0.9, 0.99, 0.999, 0.9999];
    let mut k = 0;
    for (us, n) in r.histogram.iter().enumerate() {
        acc += n;
        while k < qs.len() && total > 0 && acc as f64 >= qs[k] * total as f64 && acc > 0 {
            points.push([nines(qs[k]), (us as f64).max(0.5)]);
            k += 1;
        }
    }
    points.push([
        nines((total.saturating_sub(1)) as f64 / total.max(1) as f64),
        r.max_us as f64,
    ]);
    json!({"name": name, "points": points})
}

/// Percentiles of one loop run, µs: p50, p99, p99.9, max.
pub fn ct_percentiles(r: &CyclictestResult) -> [f64; 4] {
    [r.p50_us, r.p99_us, r.p99_9_us, r.max_us].map(|v| v as f64)
}

pub fn diag_percentiles(d: &Diag) -> [f64; 4] {
    let us = |ns: u64| ns as f64 / 1000.0;
    [
        us(d.lateness_ns[0]),
        us(d.lateness_ns[1]),
        us(d.lateness_ns[2]),
        us(d.lateness_ns[3]),
    ]
}

/// The median of `v` (the mean of the middle two for an even count), `None` for none.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// What a jitter report calls its loop.
pub struct Spec<'a> {
    /// Benchmark name (`jitter`, `ethercat`): the JSON's `bench`, the plots' file names.
    pub bench: &'a str,
    /// The report section's title.
    pub title: &'a str,
    /// The loop's rows: "etna executor", "hal_ethercat".
    pub row: &'a str,
    /// The budget line's text.
    pub budget: &'a str,
    /// A smoke run.
    pub smoke: bool,
}

/// The report of `r` (the JSON object `perf_report` reads, with its
/// markdown): per round the loop's lateness against the mean of its two
/// cyclictest neighbours, and the median of those ratios as the budget.
pub fn report(args: &Loop, spec: &Spec, r: &Rounds) -> Value {
    let (floors, runs, chunk_s) = (&r.floors, &r.runs, r.round_s);
    let rounds = runs.len() as u64;
    let first = &runs[0];
    let sched = if first.sched_policy == 1 {
        format!("SCHED_FIFO {}", first.priority)
    } else {
        "SCHED_OTHER (SCHED_FIFO refused)".to_string()
    };
    let mut md = format!(
        "1 kHz loop, CPU {}, {sched}, memory {}; {rounds} rounds of {chunk_s} s, cyclictest \
         `-m -t 1 -a {} -p {} -i 1000 -D {chunk_s}` right before and right after each executor round. \
         Wake-up lateness (actual wake − planned release) in µs; ratio = executor / mean of its two cyclictest neighbours \
         (floor values below 1 µs taken as 1 µs).\n\n\
         | run | samples | p50 | p99 | p99.9 | max | ratio p50 | ratio p99 | ratio p99.9 |\n|---|---|---|---|---|---|---|---|---|\n",
        args.cpu,
        if first.mlocked == 1 { "locked" } else { "not locked" },
        args.cpu,
        args.priority
    );
    let fmt = |x: Option<f64>| x.map_or("–".into(), |x| format!("{x:.2}"));
    let ct_row = |md: &mut String, k: usize, r: &Result<CyclictestResult, String>| match r {
        Ok(r) => md.push_str(&format!(
            "| cyclictest {k} | {} | {} | {} | {} | {} | | | |\n",
            r.samples, r.p50_us, r.p99_us, r.p99_9_us, r.max_us
        )),
        Err(err) => md.push_str(&format!(
            "| cyclictest {k} | – | – | – | – | – ({err}) | | | |\n"
        )),
    };
    let mut round_ratios: Vec<[Option<f64>; 3]> = Vec::new();
    ct_row(&mut md, 0, &floors[0]);
    for (k, d) in runs.iter().enumerate() {
        let e = diag_percentiles(d);
        let neighbours: Vec<[f64; 4]> = [&floors[k], &floors[k + 1]]
            .iter()
            .filter_map(|r| r.as_ref().ok().map(ct_percentiles))
            .collect();
        let r: [Option<f64>; 3] = std::array::from_fn(|i| {
            if neighbours.is_empty() {
                return None;
            }
            let floor = neighbours.iter().map(|n| n[i]).sum::<f64>() / neighbours.len() as f64;
            ratio(e[i], floor.max(1.0))
        });
        md.push_str(&format!(
            "| **{} {}** | {} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {} | {} |\n",
            spec.row,
            k + 1,
            d.cycles,
            e[0],
            e[1],
            e[2],
            e[3],
            fmt(r[0]),
            fmt(r[1]),
            fmt(r[2])
        ));
        round_ratios.push(r);
        ct_row(&mut md, k + 1, &floors[k + 1]);
    }
    let med: [Option<f64>; 3] =
        std::array::from_fn(|i| median(round_ratios.iter().filter_map(|r| r[i]).collect()));
    let mut budgets = Vec::new();
    md.push_str(&format!(
        "\nRatio etna / cyclictest, median of the {rounds} rounds: p50 {}, p99 {}, p99.9 {} (budget p99 ≤ 1.5: {}).\n",
        fmt(med[0]),
        fmt(med[1]),
        fmt(med[2]),
        match med[1] {
            Some(x) if x <= 1.5 => "met",
            Some(_) => "MISSED",
            None => "– (no cyclictest)",
        }
    ));
    if let Some(x) = med[1] {
        budgets.push(json!({"what": spec.budget, "value": x, "budget": "≤ 1.5", "met": x <= 1.5}));
    }
    // The round whose p99 ratio is the median one, with its neighbours.
    let shown = round_ratios
        .iter()
        .enumerate()
        .filter_map(|(k, r)| r[1].map(|x| (k, x)))
        .min_by(|a, b| {
            let m = med[1].unwrap_or(0.0);
            (a.1 - m).abs().total_cmp(&(b.1 - m).abs())
        })
        .map_or(0, |(k, _)| k);
    let e = diag_percentiles(&runs[shown]);
    let mut series = vec![
        json!({"name": format!("{} {}", spec.row, shown + 1), "points": [[nines(0.5), e[0].max(0.5)], [nines(0.99), e[1].max(0.5)], [nines(0.999), e[2].max(0.5)], [4.0, e[3].max(0.5)]]}),
    ];
    for k in [shown, shown + 1] {
        if let Ok(r) = &floors[k] {
            series.push(ct_curve(&format!("cyclictest {k}"), r));
        }
    }
    let mut hist = runs[0].lateness_hist;
    for d in &runs[1..] {
        for (h, v) in hist.iter_mut().zip(d.lateness_hist.iter()) {
            *h += v;
        }
    }
    let bars: Vec<[f64; 3]> = etna_telemetry::report::diag_histogram_bars(&hist)
        .iter()
        .filter(|b| b.count > 0)
        .map(|b| [b.lower, b.upper, b.count as f64])
        .collect();
    let cycles: u64 = runs.iter().map(|d| d.cycles).sum();
    let per_round: Vec<Value> = runs
        .iter()
        .zip(&round_ratios)
        .map(|(d, r)| {
            let e = diag_percentiles(d);
            json!({"cycles": d.cycles, "overruns": d.overruns, "p50_us": e[0], "p99_us": e[1], "p999_us": e[2], "max_us": e[3],
                   "ratio": {"p50": r[0], "p99": r[1], "p999": r[2]}})
        })
        .collect();
    let v = json!({
        "bench": spec.bench,
        "title": spec.title,
        "smoke": spec.smoke,
        "duration_s": rounds * chunk_s,
        "rounds": rounds,
        "round_s": chunk_s,
        "cpu": args.cpu,
        "priority": args.priority,
        "sched": sched,
        "etna_rounds": per_round,
        "cyclictest": r.floors.iter().map(ct_json).collect::<Vec<_>>(),
        "ratio_etna_over_cyclictest": {"p50": med[0], "p99": med[1], "p999": med[2]},
        "budgets": budgets,
        "markdown": md,
        "percentile_plots": [{"file": format!("{}.png", spec.bench), "title": format!("Wake-up lateness at 1 kHz: {} round {} of {rounds} and its cyclictest neighbours, {chunk_s} s each", spec.row, shown + 1), "y_label": "lateness [µs] (log)", "series": series}],
        "histograms": [{"file": format!("{}_etna_hist.png", spec.bench), "title": format!("{} wake-up lateness, all rounds ({cycles} cycles)", spec.row), "x_label": "lateness [µs] (log)", "bars": bars}],
    });
    v
}
