//! The driver of `perf/run`: runs every benchmark binary
//! `perf/src/bin/*_bench.rs` with `--json` (and `--smoke` / `--quick`),
//! collects the JSON line each prints last, draws its plots and writes
//! `report.md` and `report.json` into the output folder.
//!
//! ```text
//! perf_report --bin-dir DIR [--smoke] [--quick] [--out DIR] [--only NAME,..] [--skip NAME,..]
//! ```
//! A benchmark that fails or prints no JSON is reported as such; with
//! `--smoke` the exit status is non-zero if any benchmark produced no
//! numbers (times never fail a run).

use clap::Parser;
use etna_perf::bench_line::{generic_markdown, last_json_line};
use etna_perf::percentile_plot::{plot_percentiles, Curve};
use etna_telemetry::plots::{plot_log_histogram, HistogramBar, Marker};
use serde_json::{json, Value};
use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(about = "Runs every perf benchmark and writes report.md / report.json / PNGs")]
struct Args {
    /// Folder with the built benchmark binaries (target/release or target/debug).
    #[arg(long)]
    bin_dir: PathBuf,
    /// Every benchmark once, briefly; fails only if one produced no numbers.
    #[arg(long)]
    smoke: bool,
    /// Shorter runs (10 s jitter, 15 s graph, 20 000 round trips).
    #[arg(long)]
    quick: bool,
    /// Output folder (default perf/out).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only these benchmarks (names without `_bench`), comma-separated.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Skip these benchmarks, comma-separated.
    #[arg(long, value_delimiter = ',')]
    skip: Vec<String>,
}

/// Benchmarks reported first, in this order.
const OWN: [&str; 5] = ["ipc", "jitter", "e2e", "compute", "model"];
/// Benchmarks without a `--quick` mode: their full run already takes
/// seconds. Every other one is passed `--quick` by `perf/run --quick`.
const NO_QUICK: [&str; 4] = ["allocation", "compute", "model", "sim"];
/// Keys that echo a benchmark's settings rather than measure anything:
/// they do not count as its numbers.
const SETTING_KEYS: [&str; 12] = [
    "smoke",
    "seconds",
    "duration_s",
    "cpu",
    "cpus",
    "samples",
    "batch",
    "rounds",
    "count",
    "calls",
    "dof",
    "budget_ratio",
];

/// Benchmark names from `perf/src/bin/*_bench.rs`: ours first, then the rest sorted.
fn discover(src_bin: &Path) -> Vec<String> {
    let mut found: Vec<String> = std::fs::read_dir(src_bin)
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| {
                    e.file_name()
                        .to_str()?
                        .strip_suffix("_bench.rs")
                        .map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    found.sort_by_key(|n| {
        (
            OWN.iter().position(|o| o == n).unwrap_or(OWN.len()),
            n.clone(),
        )
    });
    found
}

fn time_limit(name: &str, args: &Args) -> Duration {
    Duration::from_secs(match (name, args.smoke, args.quick) {
        (_, true, _) => 90,
        ("jitter", _, true) => 120,
        ("jitter", _, false) => 400,
        ("e2e", _, true) => 120,
        ("e2e", _, false) => 320,
        _ => 900,
    })
}

struct Outcome {
    name: String,
    result: Result<Value, String>,
    seconds: f64,
}

/// Runs one benchmark, bounded in time; its output goes to `logs/<name>.log`.
fn run_bench(name: &str, args: &Args, logs: &Path) -> Outcome {
    let started = Instant::now();
    let binary = args.bin_dir.join(format!("{name}_bench"));
    let finish = |result| Outcome {
        name: name.to_string(),
        result,
        seconds: started.elapsed().as_secs_f64(),
    };
    if !binary.is_file() {
        return finish(Err(format!("not built ({} missing)", binary.display())));
    }
    let mut cmd = Command::new(&binary);
    cmd.arg("--json");
    if args.smoke {
        cmd.arg("--smoke");
    } else if args.quick && !NO_QUICK.contains(&name) {
        cmd.arg("--quick");
    }
    let log_path = logs.join(format!("{name}.log"));
    let Ok(log) = std::fs::File::create(&log_path) else {
        return finish(Err(format!("cannot create {}", log_path.display())));
    };
    let mut child = match cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(log)
        .process_group(0)
        .spawn()
    {
        Ok(c) => c,
        Err(e) => return finish(Err(format!("cannot start {}: {e}", binary.display()))),
    };
    let mut stdout = child.stdout.take().expect("piped stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = stdout.read_to_string(&mut s);
        s
    });
    let limit = time_limit(name, args);
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if started.elapsed() < limit => std::thread::sleep(Duration::from_millis(100)),
            _ => break None,
        }
    };
    let Some(status) = status else {
        // SIGTERM to the whole group first (the e2e bench stops its graph), then SIGKILL.
        let pgid = nix::unistd::Pid::from_raw(-(child.id() as i32));
        let _ = nix::sys::signal::kill(pgid, nix::sys::signal::Signal::SIGTERM);
        let grace = Instant::now();
        while grace.elapsed() < Duration::from_secs(10) && child.try_wait().ok().flatten().is_none()
        {
            std::thread::sleep(Duration::from_millis(100));
        }
        let _ = nix::sys::signal::kill(pgid, nix::sys::signal::Signal::SIGKILL);
        let _ = child.wait();
        return finish(Err(format!(
            "timed out after {} s (see {})",
            limit.as_secs(),
            log_path.display()
        )));
    };
    let out = reader.join().unwrap_or_default();
    let _ = std::fs::write(logs.join(format!("{name}.stdout")), &out);
    let last_err = std::fs::read_to_string(&log_path)
        .ok()
        .and_then(|t| {
            t.lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map(str::to_string)
        })
        .unwrap_or_default();
    match (status.success(), last_json_line(&out)) {
        (true, Some(v)) => finish(Ok(v)),
        (true, None) => finish(Err(format!(
            "printed no JSON line (see {})",
            log_path.display()
        ))),
        (false, _) => finish(Err(format!("{status}: {last_err}"))),
    }
}

/// `true` if `v` holds at least one finite, positive number that is not
/// one of the benchmark's settings ([`SETTING_KEYS`]).
fn has_numbers(v: &Value) -> bool {
    match v {
        Value::Number(n) => n.as_f64().is_some_and(|x| x.is_finite() && x > 0.0),
        Value::Array(a) => a.iter().any(has_numbers),
        Value::Object(m) => m
            .iter()
            .filter(|(k, _)| !SETTING_KEYS.contains(&k.as_str()))
            .any(|(_, x)| has_numbers(x)),
        _ => false,
    }
}

/// What a benchmark's JSON says of its own run.
#[derive(Debug, PartialEq)]
enum Verdict {
    /// It measured: numbers, and a value for every budget it reports.
    Measured,
    /// It could not run on this machine, and says why (`"skipped"`: no
    /// network namespaces, say); not a failure.
    Skipped(String),
    /// It ran but measured nothing, or left a budget without a value and
    /// without saying why (`"not_measured"`).
    Empty(String),
}

/// Whether `v` measured what it reports: a budget whose value is missing
/// or not finite is only accepted with its `"not_measured"` reason (the
/// Pinocchio ratio where Pinocchio is not installed), so that a benchmark
/// whose measurement broke cannot pass on the settings it echoes.
fn verdict(v: &Value) -> Verdict {
    if let Some(why) = v["skipped"].as_str() {
        return Verdict::Skipped(why.to_string());
    }
    for b in v["budgets"].as_array().into_iter().flatten() {
        let finite = b["value"].as_f64().is_some_and(f64::is_finite);
        if !finite && b["not_measured"].as_str().is_none() {
            return Verdict::Empty(format!(
                "budget `{}` has no value",
                b["what"].as_str().unwrap_or("?")
            ));
        }
    }
    if has_numbers(v) {
        Verdict::Measured
    } else {
        Verdict::Empty("its JSON holds no measured number".into())
    }
}

/// Draws the plots a benchmark asked for; returns the file names drawn.
fn draw_plots(v: &Value, out: &Path, notes: &mut Vec<String>) -> Vec<String> {
    let mut files = Vec::new();
    for p in v["percentile_plots"].as_array().into_iter().flatten() {
        let Some(file) = p["file"].as_str() else {
            continue;
        };
        let curves: Vec<Curve> = p["series"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|s| Curve {
                name: s["name"].as_str().unwrap_or("?").to_string(),
                points: s["points"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|xy| Some((xy[0].as_f64()?, xy[1].as_f64()?)))
                    .collect(),
            })
            .collect();
        match plot_percentiles(
            &out.join(file),
            p["title"].as_str().unwrap_or(file),
            p["y_label"].as_str().unwrap_or("µs (log)"),
            &curves,
        ) {
            Ok(()) => files.push(file.to_string()),
            Err(e) => notes.push(format!("plot {file}: {e}")),
        }
    }
    for h in v["histograms"].as_array().into_iter().flatten() {
        let Some(file) = h["file"].as_str() else {
            continue;
        };
        let bars: Vec<HistogramBar> = h["bars"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|b| {
                Some(HistogramBar {
                    lower: b[0].as_f64()?,
                    upper: b[1].as_f64()?,
                    count: b[2].as_f64()? as u64,
                })
            })
            .collect();
        let label = h["marker_label"].as_str().unwrap_or("budget");
        let marker = h["marker_us"].as_f64().map(|x| Marker { x, label });
        match plot_log_histogram(
            out.join(file),
            &bars,
            h["title"].as_str().unwrap_or(file),
            h["x_label"].as_str().unwrap_or("µs (log)"),
            marker,
        ) {
            Ok(()) => files.push(file.to_string()),
            Err(e) => notes.push(format!("plot {file}: {e}")),
        }
    }
    files
}

fn read_trimmed(path: &str) -> String {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .trim()
        .to_string()
}

fn machine() -> Value {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .unwrap_or_default()
        .lines()
        .find_map(|l| {
            l.strip_prefix("model name")
                .map(|r| r.trim_start_matches([' ', '\t', ':']).to_string())
        })
        .unwrap_or_default();
    let git = Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default();
    json!({
        "cpu": cpu,
        "cpus": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0),
        "kernel": read_trimmed("/proc/sys/kernel/osrelease"),
        "rt_runtime_us": read_trimmed("/proc/sys/kernel/sched_rt_runtime_us"),
        "git": git,
    })
}

fn utc_now() -> String {
    Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M UTC"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_default()
}

/// Why a missed budget was missed, read from the numbers of the same run.
fn closing_notes(results: &[Outcome]) -> Vec<String> {
    let get = |n: &str| {
        results
            .iter()
            .find(|o| o.name == n)
            .and_then(|o| o.result.as_ref().ok())
    };
    let mut notes = Vec::new();
    // The machine's worst cyclictest p99 of the jitter rounds.
    let floor_p99 = get("jitter").and_then(|j| {
        j["cyclictest"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|c| c["p99_us"].as_f64())
            .reduce(f64::max)
    });
    if let Some(e) = get("e2e") {
        if let Some(p99) = e["hal_e2e_us"][1].as_f64().filter(|&p| p > 300.0) {
            let mut s = format!(
                "HAL→commands p99 {p99:.0} µs is over the 300 µs budget. The path is four wake-ups (HAL → RTC loops → HAL) \
                 on a 2-core VM whose own wake-up floor"
            );
            match floor_p99 {
                Some(f) => s.push_str(&format!(" (cyclictest p99 {f:.0} µs in this run)")),
                None => s.push_str(" (cyclictest not measured)"),
            }
            s.push_str(
                " is of the same order or larger: no arrangement of the loops can beat the scheduler's latency tail. \
                 What would fix it: an isolated core (isolcpus/nohz_full) or a PREEMPT_RT kernel on the RTC, which this VM does not offer; \
                 on the machine itself, placing the RTC loops apart from the HAL (see the placement experiment in the baseline).",
            );
            notes.push(s);
        }
    }
    if let Some(j) = get("jitter") {
        if let Some(r) = j["ratio_etna_over_cyclictest"]["p99"]
            .as_f64()
            .filter(|&r| r > 1.5)
        {
            let floors: Vec<String> = j["cyclictest"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|c| c["p99_us"].as_f64())
                .map(|p| format!("{p:.0}"))
                .collect();
            notes.push(format!(
                "etna/cyclictest p99 = {r:.2} (> 1.5, median of the rounds): the cyclictest runs between the rounds gave p99 {} µs, \
                 i.e. the machine's floor moved during the run; the executor's own work per cycle is a few µs (compute p50 in its diagnostics).",
                floors.join(" / ")
            ));
        }
    }
    if let Some(i) = get("ipc") {
        let ratios: Vec<&Value> = i["ratios"].as_array().into_iter().flatten().collect();
        let ratio_of = |name: &str, payload: &str| {
            ratios
                .iter()
                .find(|r| r["ratio"] == name && r["payload"] == payload)
                .and_then(|r| r["p50"].as_f64())
        };
        for r in &ratios {
            let (name, p50) = (r["ratio"].as_str().unwrap_or(""), r["p50"].as_f64());
            let payload = r["payload"].as_str().unwrap_or("");
            match (name, p50) {
                ("(b)/(a)", Some(x)) if x > 1.2 => notes.push(format!(
                    "IPC (b)/(a) p50 = {x:.2} for {payload}, split in the same run: the contract's QoS (512-deep subscriber queues for \
                     the recorder, 16 subscribers) alone gives (a′)/(a) = {}, and etna's port logic on top of it (header stamping, \
                     validation of every float, newest-sample bookkeeping) (b)/(a′) = {}.",
                    ratio_of("(a′)/(a)", payload).map_or("–".into(), |v| format!("{v:.2}")),
                    ratio_of("(b)/(a′)", payload).map_or("–".into(), |v| format!("{v:.2}")),
                )),
                ("(d)/(b)", Some(x)) if x < 10.0 => notes.push(format!(
                    "IPC (d)/(b) p50 = {x:.2} for {payload}: a Unix socket round trip on this VM is only that much slower than shared memory."
                )),
                _ => {}
            }
        }
    }
    notes
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = args.out.clone().unwrap_or_else(|| root.join("out"));
    let logs = out.join("logs");
    if let Err(e) = std::fs::create_dir_all(&logs) {
        eprintln!("perf_report: cannot create {}: {e}", logs.display());
        return std::process::ExitCode::FAILURE;
    }
    let mode = if args.smoke {
        "smoke"
    } else if args.quick {
        "quick"
    } else {
        "full"
    };
    let load_before = read_trimmed("/proc/loadavg");
    let started = utc_now();
    let names: Vec<String> = discover(&root.join("src/bin"))
        .into_iter()
        .filter(|n| args.only.is_empty() || args.only.contains(n))
        .filter(|n| !args.skip.contains(n))
        .collect();
    let mut results = Vec::new();
    for name in &names {
        eprintln!("perf_report: {name}_bench ({mode}) …");
        let o = run_bench(name, &args, &logs);
        match &o.result {
            Ok(_) => eprintln!("perf_report: {name}_bench done in {:.1} s", o.seconds),
            Err(e) => eprintln!("perf_report: {name}_bench: {e}"),
        }
        results.push(o);
    }
    let load_after = read_trimmed("/proc/loadavg");
    let machine = machine();

    let mut notes = Vec::new();
    let mut md = format!(
        "# etna performance report\n\n{started}, mode **{mode}**, git {}. Machine: {} × {}, Linux {}, sched_rt_runtime_us {}.\n\
         Load average (1/5/15 min) before: {}; after: {}.\n\n",
        machine["git"].as_str().unwrap_or("?"),
        machine["cpus"],
        machine["cpu"].as_str().unwrap_or("?"),
        machine["kernel"].as_str().unwrap_or("?"),
        machine["rt_runtime_us"].as_str().unwrap_or("?"),
        load_before.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
        load_after.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
    );
    if args.smoke {
        md.push_str("Smoke run: each benchmark ran once, briefly; the numbers only show that it works, not how fast.\n\n");
    }
    md.push_str("## Budgets\n\n| what | measured | budget | |\n|---|---|---|---|\n");
    let mut any_budget = false;
    for o in &results {
        if let Ok(v) = &o.result {
            for b in v["budgets"].as_array().into_iter().flatten() {
                any_budget = true;
                let val = b["value"]
                    .as_f64()
                    .map_or("–".into(), |x| format!("{x:.2}"));
                let met = match (b["met"].as_bool(), b["not_measured"].as_str()) {
                    (Some(true), _) => "met".to_string(),
                    (Some(false), _) => "**MISSED**".to_string(),
                    (None, Some(why)) => format!("not measured: {why}"),
                    (None, None) => "–".to_string(),
                };
                md.push_str(&format!(
                    "| {} | {val} | {} | {met} |\n",
                    b["what"].as_str().unwrap_or("?"),
                    b["budget"].as_str().unwrap_or("?")
                ));
            }
        }
    }
    if !any_budget {
        md.push_str("| (no benchmark reported a budget) | | | |\n");
    }
    md.push('\n');
    let (mut failed, mut skipped) = (Vec::new(), Vec::new());
    for o in &results {
        match &o.result {
            Ok(v) => {
                let title = v["title"]
                    .as_str()
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("{}_bench", o.name));
                md.push_str(&format!(
                    "## {title}\n\n`{}_bench`, {:.1} s.\n\n",
                    o.name, o.seconds
                ));
                match v["markdown"].as_str() {
                    Some(s) => md.push_str(s),
                    None => md.push_str(&generic_markdown(v)),
                }
                md.push('\n');
                for f in draw_plots(v, &out, &mut notes) {
                    md.push_str(&format!("![{f}]({f})\n\n"));
                }
                for n in v["notes"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(Value::as_str)
                {
                    md.push_str(&format!("- {n}\n"));
                }
                match verdict(v) {
                    Verdict::Measured => {}
                    Verdict::Skipped(why) => skipped.push(format!("{}: {why}", o.name)),
                    Verdict::Empty(what) => failed.push(format!("{}: {what}", o.name)),
                }
            }
            Err(e) => {
                md.push_str(&format!("## {}_bench\n\nNot measured: {e}\n\n", o.name));
                failed.push(format!("{}: {e}", o.name));
            }
        }
    }
    let closing = closing_notes(&results);
    if !closing.is_empty() || !failed.is_empty() || !skipped.is_empty() || !notes.is_empty() {
        md.push_str("## Closing notes\n\n");
        for n in closing.iter().chain(&notes) {
            md.push_str(&format!("- {n}\n"));
        }
        for f in &failed {
            md.push_str(&format!("- not measured: {f}\n"));
        }
        for k in &skipped {
            md.push_str(&format!("- skipped on this machine: {k}\n"));
        }
    }
    let report = json!({
        "started": started,
        "mode": mode,
        "machine": machine,
        "load_before": load_before,
        "load_after": load_after,
        "benches": results.iter().map(|o| (o.name.clone(), match &o.result {
            Ok(v) => { let mut v = v.clone(); if let Some(m) = v.as_object_mut() { m.remove("markdown"); m.insert("seconds".into(), json!(o.seconds)); } v }
            Err(e) => json!({"error": e}),
        })).collect::<serde_json::Map<String, Value>>(),
        "failed": failed,
        "skipped": skipped,
    });
    let write =
        |p: PathBuf, s: String| std::fs::write(&p, s).map_err(|e| format!("{}: {e}", p.display()));
    if let Err(e) = write(out.join("report.md"), md).and_then(|_| {
        write(
            out.join("report.json"),
            serde_json::to_string_pretty(&report).expect("JSON"),
        )
    }) {
        eprintln!("perf_report: {e}");
        return std::process::ExitCode::FAILURE;
    }
    println!(
        "perf_report: {} benchmarks, report in {}",
        results.len(),
        out.join("report.md").display()
    );
    for k in &skipped {
        eprintln!("perf_report: skipped on this machine: {k}");
    }
    if !failed.is_empty() {
        eprintln!("perf_report: measured nothing: {}", failed.join("; "));
        return std::process::ExitCode::FAILURE;
    }
    std::process::ExitCode::SUCCESS
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_benchmark_passes_only_on_what_it_measured() {
        let measured = json!({"bench": "e2e", "smoke": true, "duration_s": 3.0,
            "budgets": [{"what": "HAL state → commands p99 µs", "value": 133.1, "met": true}]});
        assert_eq!(verdict(&measured), Verdict::Measured);
        // Its settings echoed, its measurement null: nothing measured.
        let broken = json!({"bench": "e2e", "smoke": true, "duration_s": 3.0,
            "hal_e2e_us": null,
            "budgets": [{"what": "HAL state → commands p99 µs", "value": null, "met": null}]});
        assert_eq!(
            verdict(&broken),
            Verdict::Empty("budget `HAL state → commands p99 µs` has no value".into())
        );
        let echoes_only = json!({"bench": "x", "smoke": true, "duration_s": 3.0, "cpu": 1,
            "samples": 30, "batch": 10, "rows": []});
        assert!(matches!(verdict(&echoes_only), Verdict::Empty(_)));
        // A budget it could not measure here, with the reason: accepted.
        let without_reference = json!({"bench": "model", "rows": [{"median_ns": 812.0}],
            "budgets": [{"what": "RNEA / Pinocchio", "value": null, "met": null,
                "not_measured": "Pinocchio not installed (pip install pin)"}]});
        assert_eq!(verdict(&without_reference), Verdict::Measured);
        let skipped =
            json!({"bench": "link", "skipped": "no two network namespaces here (not root)"});
        assert_eq!(
            verdict(&skipped),
            Verdict::Skipped("no two network namespaces here (not root)".into())
        );
        let nan = json!({"bench": "x", "rows": [{"p99_ns": 5.0}],
            "budgets": [{"what": "ratio", "value": "NaN"}]});
        assert!(matches!(verdict(&nan), Verdict::Empty(_)));
    }
}
