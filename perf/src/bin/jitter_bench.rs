//! Cyclic jitter: etna's 1 kHz executor (the runtime's realtime HAL shell
//! `etna_runtime::run_hal`, absolute `clock_nanosleep` releases, its
//! `LoopStats` wake-up lateness, event notification and diagnostics each
//! cycle) driving an empty node, against `cyclictest` with the same
//! SCHED_FIFO priority, CPU, interval and duration run right before and
//! right after it.
//!
//! ```text
//! jitter_bench [--json] [--smoke] [--quick] [--duration S] [--cpu N] [--priority P]
//! ```
//! The executor's numbers come from its own final diagnostics sample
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
#[command(about = "1 kHz wake-up lateness: etna's executor beside cyclictest")]
struct Args {
    /// Print the result as one JSON line (for perf_report).
    #[arg(long)]
    json: bool,
    /// 1 s each: checks that numbers come out.
    #[arg(long)]
    smoke: bool,
    /// 10 s each instead of 60 s.
    #[arg(long)]
    quick: bool,
    /// Seconds of each run (overrides --quick/--smoke).
    #[arg(long)]
    duration: Option<u64>,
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

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let duration_s = args.duration.unwrap_or(if args.smoke {
        1
    } else if args.quick {
        10
    } else {
        60
    });
    let prefix = iox_files::unique_prefix("jitter");
    std::env::set_var(ipc::PREFIX_ENV, &prefix);

    let before = run_cyclictest(&args, duration_s);
    let etna = run_executor(&args, duration_s);
    let after = run_cyclictest(&args, duration_s);
    iox_files::remove_prefixed(&prefix);

    let diag = match etna {
        Ok(d) => d,
        Err(e) => {
            eprintln!("jitter_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let us = |ns: u64| ns as f64 / 1000.0;
    let e = [
        us(diag.lateness_ns[0]),
        us(diag.lateness_ns[1]),
        us(diag.lateness_ns[2]),
        us(diag.lateness_ns[3]),
    ];
    let sched = if diag.sched_policy == 1 {
        format!("SCHED_FIFO {}", diag.priority)
    } else {
        "SCHED_OTHER (SCHED_FIFO refused)".to_string()
    };
    let mut md = format!(
        "1 kHz loop, {duration_s} s each, CPU {}, {sched}, memory {}. Wake-up lateness (actual wake − planned release) in µs; \
         cyclictest `-m -t 1 -a {} -p {} -i 1000 -D {duration_s}` right before and right after.\n\n\
         | loop | samples | p50 | p99 | p99.9 | max |\n|---|---|---|---|---|---|\n",
        args.cpu,
        if diag.mlocked == 1 { "locked" } else { "not locked" },
        args.cpu,
        args.priority
    );
    md.push_str(&format!(
        "| etna executor (run_hal, idle node) | {} | {:.0} | {:.0} | {:.0} | {:.0} |\n",
        diag.cycles, e[0], e[1], e[2], e[3]
    ));
    let mut floor_rows = Vec::new();
    for (name, r) in [("cyclictest before", &before), ("cyclictest after", &after)] {
        match r {
            Ok(r) => {
                md.push_str(&format!(
                    "| {name} | {} | {} | {} | {} | {} |\n",
                    r.samples, r.p50_us, r.p99_us, r.p99_9_us, r.max_us
                ));
                floor_rows.push(r.clone());
            }
            Err(err) => md.push_str(&format!("| {name} | – | – | – | – | – ({err}) |\n")),
        }
    }
    let mut ratios = json!(null);
    let mut budgets = Vec::new();
    if !floor_rows.is_empty() {
        let mean = |f: fn(&CyclictestResult) -> u64| {
            floor_rows.iter().map(|r| f(r) as f64).sum::<f64>() / floor_rows.len() as f64
        };
        let floor = [mean(|r| r.p50_us), mean(|r| r.p99_us), mean(|r| r.p99_9_us)];
        // cyclictest counts whole µs: a floor of 0 µs would make any ratio infinite.
        let r: Vec<Option<f64>> = (0..3).map(|i| ratio(e[i], floor[i].max(1.0))).collect();
        let f = |x: Option<f64>| x.map_or("–".into(), |x| format!("{x:.2}"));
        md.push_str(&format!(
            "\nRatio etna / cyclictest (mean of before and after; floor values below 1 µs taken as 1 µs): \
             p50 {}, p99 {}, p99.9 {} (budget p99 ≤ 1.5: {}).\n",
            f(r[0]),
            f(r[1]),
            f(r[2]),
            match r[1] {
                Some(x) if x <= 1.5 => "met",
                Some(_) => "MISSED",
                None => "–",
            }
        ));
        if let Some(x) = r[1] {
            budgets.push(json!({"what": "RTC loop lateness p99 etna/cyclictest", "value": x, "budget": "≤ 1.5", "met": x <= 1.5}));
        }
        ratios = json!({"p50": r[0], "p99": r[1], "p999": r[2]});
    }
    let mut series = vec![
        json!({"name": "etna executor", "points": [[nines(0.5), e[0].max(0.5)], [nines(0.99), e[1].max(0.5)], [nines(0.999), e[2].max(0.5)], [4.0, e[3].max(0.5)]]}),
    ];
    if let Ok(r) = &before {
        series.push(ct_curve("cyclictest before", r));
    }
    if let Ok(r) = &after {
        series.push(ct_curve("cyclictest after", r));
    }
    let bars: Vec<[f64; 3]> = etna_telemetry::report::diag_histogram_bars(&diag.lateness_hist)
        .iter()
        .filter(|b| b.count > 0)
        .map(|b| [b.lower, b.upper, b.count as f64])
        .collect();
    let v = json!({
        "bench": "jitter",
        "title": "Cyclic jitter at 1 kHz: etna executor vs cyclictest",
        "smoke": args.smoke,
        "duration_s": duration_s,
        "cpu": args.cpu,
        "priority": args.priority,
        "sched": sched,
        "etna": {"cycles": diag.cycles, "overruns": diag.overruns, "p50_us": e[0], "p99_us": e[1], "p999_us": e[2], "max_us": e[3]},
        "cyclictest_before": ct_json(&before),
        "cyclictest_after": ct_json(&after),
        "ratio_etna_over_cyclictest": ratios,
        "budgets": budgets,
        "markdown": md,
        "percentile_plots": [{"file": "jitter.png", "title": format!("Wake-up lateness at 1 kHz, {duration_s} s each"), "y_label": "lateness [µs] (log)", "series": series}],
        "histograms": [{"file": "jitter_etna_hist.png", "title": format!("etna executor wake-up lateness ({} cycles)", diag.cycles), "x_label": "lateness [µs] (log)", "bars": bars}],
    });
    if args.json {
        print_result(&v);
    } else {
        println!("{md}");
    }
    std::process::ExitCode::SUCCESS
}
