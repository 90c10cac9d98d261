//! The soak run (issue 16, item 7): a graph (default `deploy/graphs/sim.toml`)
//! in realtime for N minutes, with cyclictest beside it, and what a long run
//! shows that a short one hides:
//!
//! - lost samples (the recorder's sequence-gap count) and samples it could
//!   not write;
//! - the resident memory of every process, sampled once a second from
//!   `/proc`, and its growth after the first minute (budget ≤ 1 %);
//! - the RTC side's wake-up lateness p99 against cyclictest's in the same
//!   run (budget ≤ 1.5 × for the timer-woken HAL; the loops it wakes are
//!   judged end to end, HAL state → commands p99 ≤ 300 µs), and the overruns;
//! - faults and incidents (deaths, restarts).
//!
//! ```text
//! soak --minutes N [--graph FILE] [--out DIR]
//! ```
//! Writes `soak.md` and `soak.json` into the output folder (default
//! `perf/out/soak`) and exits 1 when a budget is missed. Not part of CI:
//! `perf/soak --minutes 10` builds the release binaries and runs it.

use clap::Parser;
use etna_contracts::Diag;
use etna_deploy::diag_watch::DiagWatch;
use etna_deploy::graph::{self, ClockName, Graph, LoadOptions, Side};
use etna_deploy::progress::ProgressMode;
use etna_deploy::supervisor::{self, CyclictestMode, Hooks, Incident, RunOptions};
use etna_perf::iox_files;
use etna_perf::proc_stats::{children_of, rss_kib};
use etna_runtime::NamedCounters;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// RSS growth allowed after the first minute, per process.
const RSS_GROWTH_BUDGET: f64 = 0.01;
/// RTC lateness p99 allowed, as a multiple of cyclictest's p99.
const LATENESS_BUDGET: f64 = 1.5;
/// HAL state → commands p99, µs (architecture brief).
const E2E_BUDGET_US: f64 = 300.0;
/// Memory is judged from this time on (start-up and warm-up before it).
const WARM_UP: Duration = Duration::from_secs(60);

#[derive(Parser, Debug)]
#[command(
    about = "Soak: a graph in realtime for N minutes; losses, memory growth, lateness against cyclictest, faults"
)]
struct Args {
    /// Run length, minutes (> 0).
    #[arg(long)]
    minutes: f64,
    /// Graph file (default: deploy/graphs/sim.toml).
    #[arg(long)]
    graph: Option<PathBuf>,
    /// Output folder (default: perf/out/soak).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Resident memory of one process run, KiB, sampled over time.
#[derive(Debug, Default, Clone)]
struct MemorySeries {
    name: String,
    /// (seconds since the start, RSS KiB).
    samples: Vec<(f64, u64)>,
}

impl MemorySeries {
    /// RSS at the first sample at or after `from_s`, and at the last sample.
    fn growth_after(&self, from_s: f64) -> Option<(u64, u64)> {
        let first = self.samples.iter().find(|(t, _)| *t >= from_s)?;
        let last = self.samples.last()?;
        (last.0 > first.0).then_some((first.1, last.1))
    }
}

/// Diagnostics watch plus RSS sampling of etna-deploy's children.
struct SoakObserver {
    watch: DiagWatch,
    me: i32,
    started: Instant,
    last_sample: Option<Instant>,
    /// Per pid.
    memory: BTreeMap<i32, MemorySeries>,
}

impl Hooks for SoakObserver {
    fn on_progress(&mut self, elapsed: Duration) -> Option<String> {
        if self
            .last_sample
            .is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
        {
            self.last_sample = Some(Instant::now());
            let t = self.started.elapsed().as_secs_f64();
            for child in children_of(self.me) {
                if let Some(rss) = rss_kib(child.pid) {
                    let series = self.memory.entry(child.pid).or_default();
                    series.name.clone_from(&child.comm);
                    series.samples.push((t, rss));
                }
            }
        }
        self.watch.on_progress(elapsed)
    }

    fn on_transition(&mut self, incident: &Incident) {
        self.watch.on_transition(incident);
    }

    fn on_graph_stopped(&mut self) {
        self.watch.on_graph_stopped();
    }
}

fn counter(d: &Diag, name: &str) -> u64 {
    NamedCounters::of_diag(d)
        .find(|(n, _)| *n == name)
        .map_or(0, |(_, v)| v)
}

fn load_graph(args: &Args, root: &Path) -> Result<Graph, String> {
    if !(args.minutes.is_finite() && args.minutes > 0.0) {
        return Err(format!("--minutes must be > 0, got {}", args.minutes));
    }
    let path = args
        .graph
        .clone()
        .unwrap_or_else(|| root.join("deploy/graphs/sim.toml"));
    let options = LoadOptions::for_this_machine().map_err(|e| e.to_string())?;
    // Validated (and given its restart defaults) on the clock it runs on.
    let mut g = graph::load_on_clock(&path, &options, Some(ClockName::Realtime))
        .map_err(|e| e.to_string())?;
    g.duration_s = args.minutes * 60.0;
    g.out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| root.join("perf/out/soak"));
    Ok(g)
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::FAILURE,
        Err(e) => {
            eprintln!("soak: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Runs the soak; `Ok(false)` when a budget was missed.
fn run(args: &Args) -> Result<bool, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let root = root.canonicalize().unwrap_or(root);
    let graph = load_graph(args, &root)?;
    let prefix = iox_files::unique_prefix("soak");
    std::env::set_var(etna_runtime::ipc::PREFIX_ENV, &prefix);
    std::fs::create_dir_all(&graph.out_dir)
        .map_err(|e| format!("{}: {e}", graph.out_dir.display()))?;
    // The processes get the graph's command producers, as under `etna-deploy run`.
    let scenario = etna_scenario::load_or_default(graph.scenario.as_deref(), None)
        .map_err(|e| e.to_string())?;
    let producers = etna_deploy::graph::command_producers_env(&graph, &scenario)?;
    let options = RunOptions {
        command_producers: Some(producers),
        cyclictest: CyclictestMode::IfInstalled {
            priority: None,
            histogram_max_us: 10_000,
        },
        progress: ProgressMode::Lines,
        ..RunOptions::default()
    };
    options
        .stop
        .install_handlers()
        .map_err(|e| format!("signal handlers: {e}"))?;
    let mut obs = SoakObserver {
        watch: DiagWatch::new(&graph),
        me: std::process::id() as i32,
        started: Instant::now(),
        last_sample: None,
        memory: BTreeMap::new(),
    };
    eprintln!(
        "soak: graph `{}` in realtime for {} min into {}",
        graph.name,
        args.minutes,
        graph.out_dir.display()
    );
    let outcome = supervisor::run(&graph, &options, &mut obs);
    obs.watch.poll();
    let diags = obs.watch.summaries();
    obs.watch.close();
    iox_files::remove_prefixed(&prefix);
    eprintln!("{outcome}");

    let (value, markdown, passed) = evaluate(&graph, args, &outcome, &diags, &obs);
    let md_path = graph.out_dir.join("soak.md");
    std::fs::write(&md_path, &markdown).map_err(|e| format!("{}: {e}", md_path.display()))?;
    let json_path = graph.out_dir.join("soak.json");
    std::fs::write(
        &json_path,
        serde_json::to_string_pretty(&value).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("{}: {e}", json_path.display()))?;
    println!("{markdown}");
    println!("soak: {} and {}", md_path.display(), json_path.display());
    Ok(passed && outcome.success())
}

fn evaluate(
    graph: &Graph,
    args: &Args,
    outcome: &supervisor::RunOutcome,
    diags: &[Diag],
    obs: &SoakObserver,
) -> (Value, String, bool) {
    let mut md = format!(
        "# Soak: graph `{}`, realtime, {} min\n\nRun: {}; {} incidents (deaths, restarts).\n\n",
        graph.name,
        args.minutes,
        outcome.end,
        outcome.incidents.len()
    );
    for i in &outcome.incidents {
        md.push_str(&format!("- {i}\n"));
    }

    // Losses, from the recorder's own accounting (re-reading a recording of
    // many minutes would need gigabytes).
    let recorder = diags.iter().find(|d| d.process.as_str() == "recorder");
    let (messages, lost, unwritten) = recorder.map_or((0, 0, 0), |d| {
        (
            counter(d, "messages"),
            counter(d, "lost"),
            counter(d, "unwritten"),
        )
    });
    let losses_ok = recorder.is_some() && lost == 0 && unwritten == 0;
    md.push_str(&format!(
        "\n## Samples\n\n| recorded | lost (sequence gaps) | not written | budget | status |\n|---:|---:|---:|---|---|\n\
         | {messages} | {lost} | {unwritten} | 0 lost | {} |\n",
        if losses_ok { "PASS" } else { "FAIL" }
    ));

    // Memory: per process run alive from the warm-up to the end.
    let from = WARM_UP.as_secs_f64().min(graph.duration_s * 0.5);
    md.push_str(&format!(
        "\n## Resident memory (after {from:.0} s)\n\n| process | pid | RSS at {from:.0} s [KiB] | RSS at the end [KiB] | growth | budget | status |\n|---|---:|---:|---:|---:|---|---|\n"
    ));
    let mut memory_ok = true;
    let mut memory = Vec::new();
    for (pid, series) in &obs.memory {
        let Some((start, end)) = series.growth_after(from) else {
            continue;
        };
        let growth = (end as f64 - start as f64) / start.max(1) as f64;
        let ok = growth <= RSS_GROWTH_BUDGET;
        memory_ok &= ok;
        md.push_str(&format!(
            "| {} | {pid} | {start} | {end} | {:+.2} % | ≤ {:.0} % | {} |\n",
            series.name,
            growth * 100.0,
            RSS_GROWTH_BUDGET * 100.0,
            if ok { "PASS" } else { "FAIL" }
        ));
        memory.push(
            json!({"process": series.name, "pid": pid, "rss_start_kib": start,
            "rss_end_kib": end, "growth": growth, "samples": series.samples.len()}),
        );
    }

    // Lateness of the RTC side against cyclictest. Only the HAL wakes on
    // its own timer, as cyclictest does: its lateness is the comparable
    // figure. The RTC loops wake on the HAL's tick event; their "lateness"
    // is the time from the HAL state's stamp to their wake-up (the HAL's
    // publish and the loops before them in the same process included), and
    // the chain is judged end to end: HAL state → every command back.
    let nodes_of = |side: Side| -> Vec<&str> {
        graph
            .processes
            .iter()
            .filter(|p| p.side == side)
            .flat_map(|p| p.nodes())
            .collect()
    };
    let (hal_nodes, rtc_nodes) = (nodes_of(Side::Hal), nodes_of(Side::Rtc));
    let floor = outcome.cyclictest.result().map(|r| r.p99_us as f64);
    md.push_str(&format!(
        "\n## RTC wake-up lateness against cyclictest\n\ncyclictest p99 in the same run: {}\n\n\
         | process | woken by | cycles | overruns | faults | lateness p99 [µs] | ratio to cyclictest | budget | status |\n\
         |---|---|---:|---:|---:|---:|---:|---|---|\n",
        floor.map_or_else(|| outcome.cyclictest.summary_line(), |f| format!("{f:.0} µs"))
    ));
    let mut lateness_ok = floor.is_some();
    let mut rtc = Vec::new();
    for d in diags.iter() {
        let name = d.process.as_str();
        let timer = hal_nodes.contains(&name);
        if !timer && !rtc_nodes.contains(&name) {
            continue;
        }
        let p99 = d.lateness_ns[1] as f64 / 1000.0;
        let ratio = floor.map(|f| p99 / f.max(1.0));
        let (budget, status) = if timer {
            let ok = ratio.is_some_and(|r| r <= LATENESS_BUDGET);
            lateness_ok &= ok;
            (format!("≤ {LATENESS_BUDGET} ×"), pass(ok))
        } else {
            ("(end to end below)".to_string(), "—")
        };
        md.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {p99:.1} | {} | {budget} | {status} |\n",
            if timer { "its timer" } else { "the HAL's tick" },
            d.cycles,
            d.overruns,
            d.faults,
            ratio.map_or("n/a".into(), |r| format!("{r:.2}")),
        ));
        rtc.push(
            json!({"process": name, "timer": timer, "cycles": d.cycles, "overruns": d.overruns,
            "faults": d.faults, "lateness_p99_us": p99, "ratio_to_cyclictest": ratio}),
        );
    }
    let e2e = diags.iter().find(|d| d.e2e_count > 0).map(|d| {
        (
            d.e2e_ns[1] as f64 / 1000.0,
            d.e2e_ns[3] as f64 / 1000.0,
            d.e2e_count,
        )
    });
    let e2e_ok = e2e.is_some_and(|(p99, _, _)| p99 <= E2E_BUDGET_US);
    lateness_ok &= e2e_ok;
    md.push_str(&match e2e {
        Some((p99, max, n)) => format!(
            "\nHAL state → every RTC command back, end to end: p99 {p99:.1} µs, max {max:.1} µs over {n} ticks \
             (budget p99 ≤ {E2E_BUDGET_US} µs): {}.\n",
            pass(e2e_ok)
        ),
        None => "\nHAL state → commands: no measurement (no HAL diagnostics).\n".into(),
    });
    let faults: u64 = diags.iter().map(|d| d.faults).sum();
    md.push_str(&format!(
        "\nFaults counted by all processes: {faults}. Budgets: losses {}, memory {}, lateness {}.\n",
        pass(losses_ok),
        pass(memory_ok),
        pass(lateness_ok)
    ));
    let value = json!({
        "graph": graph.name,
        "minutes": args.minutes,
        "completed": outcome.success(),
        "incidents": outcome.incidents.iter().map(|i| i.to_string()).collect::<Vec<_>>(),
        "recorded": messages, "lost": lost, "unwritten": unwritten,
        "memory": memory,
        "cyclictest_p99_us": floor,
        "hal_to_commands_p99_us": e2e.map(|e| e.0),
        "rtc": rtc,
        "faults": faults,
        "passed": {"losses": losses_ok, "memory": memory_ok, "lateness": lateness_ok},
    });
    (value, md, losses_ok && memory_ok && lateness_ok)
}

fn pass(ok: bool) -> &'static str {
    if ok {
        "PASS"
    } else {
        "FAIL"
    }
}
