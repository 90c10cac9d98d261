//! Cyclic jitter: etna's 1 kHz executor (the runtime's realtime HAL shell
//! `etna_runtime::run_hal`, absolute `clock_nanosleep` releases, its
//! `LoopStats` wake-up lateness, event notification and diagnostics each
//! cycle) driving an empty node, against `cyclictest` with the same
//! SCHED_FIFO priority, CPU, interval and total duration.
//!
//! ```text
//! jitter_bench [--json] [--smoke] [--quick] [--duration S] [--rounds R] [--cpu N] [--priority P]
//! ```
//! The two alternate in R rounds, cyclictest right before and right after
//! every executor round (R + 1 cyclictest runs of duration / R): this VM's
//! host drifts by several times over a minute, and one 60 s run of each
//! compared a different machine to another. Each round's executor is
//! divided by the mean of its two neighbours; the budget reads the median
//! round. The executor's numbers come from its own final diagnostics sample
//! (`etna/diag/perf_executor`), exactly what a graph process reports.

use clap::Parser;
use etna_contracts::services::diag_service;
use etna_contracts::{Diag, SourceId};
use etna_deploy::cyclictest::{self, CyclictestResult, CyclictestSettings};
use etna_perf::bench_line::print_result;
use etna_perf::iox_files;
use etna_perf::latency::ratio;
use etna_perf::percentile_plot::nines;
use etna_runtime::bus::{Bus, Outbox, TopicSet};
use etna_runtime::{
    ipc, run_hal, ClockMode, CommonArgs, Exit, HalOptions, Node, Side, StepContext,
};
use serde_json::{json, Value};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    about = "1 kHz wake-up lateness: etna's executor beside cyclictest",
    after_help = "Executor time in all: 60 s in 6 rounds (full), 10 s in 2 (--quick), 1 s in 1 (--smoke)."
)]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    /// Seconds of executor in all (as many of cyclictest, plus one round);
    /// overrides --quick/--smoke.
    #[arg(long)]
    duration: Option<u64>,
    /// Rounds the duration is split into (default 6; --quick 2; --smoke 1).
    #[arg(long)]
    rounds: Option<u64>,
    /// CPU of the measuring thread (the graph's RTC CPU).
    #[arg(long, default_value_t = 1)]
    cpu: usize,
    /// SCHED_FIFO priority (the graph's HAL priority).
    #[arg(long, default_value_t = 80)]
    priority: u8,
}

/// A node that does nothing: the executor's own overhead and wake-up only.
struct IdleNode {
    ticks: u64,
}

impl Node for IdleNode {
    fn name(&self) -> &'static str {
        "perf_executor"
    }
    fn source(&self) -> SourceId {
        SourceId::Hal
    }
    fn side(&self) -> Side {
        Side::Hal
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::EMPTY
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::EMPTY
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn step(&mut self, _ctx: &StepContext, _bus: &Bus, _out: &mut Outbox) {
        self.ticks += 1;
    }
}

/// What one cyclictest run gave, or why none.
fn run_cyclictest(args: &Args, duration_s: u64) -> Result<CyclictestResult, String> {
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

/// Runs the executor for `duration_s` in a thread and returns its final diagnostics.
fn run_executor(args: &Args, duration_s: u64) -> Result<Diag, String> {
    let node = ipc::create_node("perf_jitter_watch")?;
    let sub = ipc::subscriber::<Diag>(&node, &diag_service("perf_executor"))?;
    let common = CommonArgs {
        clock: ClockMode::Realtime,
        scenario: None,
        cpu: Some(args.cpu),
        priority: Some(args.priority),
        no_mlock: false,
        stall_timeout_s: 30.0,
    };
    let opts = HalOptions {
        ticks: duration_s * 1000,
        participants: 0,
        startup_timeout_s: 1.0,
    };
    let worker = std::thread::spawn(move || {
        let mut idle = IdleNode { ticks: 0 };
        run_hal(&mut idle, &common, &opts)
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
        return Err("executor did not finish in time".into());
    }
    let exit = worker
        .join()
        .map_err(|_| "executor thread panicked".to_string())?;
    while let Ok(Some(s)) = sub.receive() {
        last = Some(*s.payload());
    }
    if let Exit::Failed(e) = exit {
        return Err(format!("executor failed: {e}"));
    }
    last.ok_or_else(|| "executor published no diagnostics".to_string())
}

fn ct_json(r: &Result<CyclictestResult, String>) -> Value {
    match r {
        Ok(r) => {
            json!({"p50_us": r.p50_us, "p99_us": r.p99_us, "p999_us": r.p99_9_us, "max_us": r.max_us,
                         "min_us": r.min_us, "avg_us": r.avg_us, "samples": r.samples, "overflows": r.overflows})
        }
        Err(e) => json!({"error": e}),
    }
}

fn ct_curve(name: &str, r: &CyclictestResult) -> Value {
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
fn ct_percentiles(r: &CyclictestResult) -> [f64; 4] {
    [r.p50_us, r.p99_us, r.p99_9_us, r.max_us].map(|v| v as f64)
}

fn diag_percentiles(d: &Diag) -> [f64; 4] {
    let us = |ns: u64| ns as f64 / 1000.0;
    [
        us(d.lateness_ns[0]),
        us(d.lateness_ns[1]),
        us(d.lateness_ns[2]),
        us(d.lateness_ns[3]),
    ]
}

fn median(mut v: Vec<f64>) -> Option<f64> {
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

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let total_s = args.duration.unwrap_or(args.mode.pick(60, 10, 1));
    let rounds = args
        .rounds
        .unwrap_or(args.mode.pick(6, 2, 1))
        .clamp(1, total_s.max(1));
    let chunk_s = (total_s / rounds).max(1);
    let prefix = iox_files::unique_prefix("jitter");
    std::env::set_var(ipc::PREFIX_ENV, &prefix);

    // ct[0], etna[0], ct[1], etna[1], …, etna[R-1], ct[R].
    let mut floors = vec![run_cyclictest(&args, chunk_s)];
    let mut runs = Vec::new();
    for _ in 0..rounds {
        match run_executor(&args, chunk_s) {
            Ok(d) => runs.push(d),
            Err(e) => {
                iox_files::remove_prefixed(&prefix);
                eprintln!("jitter_bench: {e}");
                return std::process::ExitCode::FAILURE;
            }
        }
        floors.push(run_cyclictest(&args, chunk_s));
    }
    iox_files::remove_prefixed(&prefix);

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
            "| **etna executor {}** (run_hal, idle node) | {} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {} | {} |\n",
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
        budgets.push(json!({"what": "RTC loop lateness p99 etna/cyclictest", "value": x, "budget": "≤ 1.5", "met": x <= 1.5}));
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
        json!({"name": format!("etna executor {}", shown + 1), "points": [[nines(0.5), e[0].max(0.5)], [nines(0.99), e[1].max(0.5)], [nines(0.999), e[2].max(0.5)], [4.0, e[3].max(0.5)]]}),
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
        "bench": "jitter",
        "title": "Cyclic jitter at 1 kHz: etna executor vs cyclictest",
        "smoke": args.mode.smoke,
        "duration_s": total_s,
        "rounds": rounds,
        "round_s": chunk_s,
        "cpu": args.cpu,
        "priority": args.priority,
        "sched": sched,
        "etna_rounds": per_round,
        "cyclictest": floors.iter().map(ct_json).collect::<Vec<_>>(),
        "ratio_etna_over_cyclictest": {"p50": med[0], "p99": med[1], "p999": med[2]},
        "budgets": budgets,
        "markdown": md,
        "percentile_plots": [{"file": "jitter.png", "title": format!("Wake-up lateness at 1 kHz: executor round {} of {rounds} and its cyclictest neighbours, {chunk_s} s each", shown + 1), "y_label": "lateness [µs] (log)", "series": series}],
        "histograms": [{"file": "jitter_etna_hist.png", "title": format!("etna executor wake-up lateness, all rounds ({cycles} cycles)"), "x_label": "lateness [µs] (log)", "bars": bars}],
    });
    if args.mode.json {
        print_result(&v);
    } else {
        println!("{md}");
    }
    std::process::ExitCode::SUCCESS
}
