//! End to end: the default process graph (`deploy/graphs/sim.toml`) on the
//! realtime clock, run by etna-deploy's own supervisor, with its report
//! (`report.md`, `metrics.json`, PNGs) written into the output folder, plus
//! what only an observer sees: CPU share and peak RSS of every process
//! (`/proc`), and the HAL state → command latency per RTC service from the
//! recording (command stamp − the stamp of the HAL state it was computed
//! from, i.e. up to the publish, without the last hop to the HAL).
//!
//! ```text
//! e2e_bench [--json] [--smoke] [--quick] [--duration S] [--graph FILE] [--out DIR]
//!           [--place PROCESS=CPU]... [--cyclictest]
//! ```
//! `--place` overrides a process' CPU: placement experiments without editing the graph.
//! `--compare FILE` runs another graph for the same time afterwards and puts
//! its HAL → commands latency beside the default's (process layouts).

use clap::Parser;
use etna_contracts::Diag;
use etna_deploy::diag_watch::DiagWatch;
use etna_deploy::graph::{self, ClockName, Graph, LoadOptions};
use etna_deploy::progress::ProgressMode;
use etna_deploy::run_report::{recorder_losses, write_run_results};
use etna_deploy::supervisor::{self, CyclictestMode, Hooks, RunOptions};
use etna_perf::bench_line;
use etna_perf::iox_files;
use etna_perf::latency::{new_histogram, LatencySummary};
use etna_perf::proc_stats::ProcTracker;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    about = "The default graph in realtime: end-to-end latency, compute, CPU and memory per process",
    after_help = "Run length: 60 s (full), 15 s (--quick), 3 s (--smoke), per graph."
)]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    /// Run length, s (overrides --quick/--smoke).
    #[arg(long)]
    duration: Option<f64>,
    /// Graph file (default: deploy/graphs/sim.toml).
    #[arg(long)]
    graph: Option<PathBuf>,
    /// Output folder of the run (default: perf/out/e2e).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Put PROCESS on CPU (repeatable), e.g. `--place steering_position_loop=0`.
    #[arg(long, value_parser = parse_place)]
    place: Vec<(String, usize)>,
    /// Run cyclictest beside the graph, as `etna-deploy run` does (it competes with the HAL).
    #[arg(long)]
    cyclictest: bool,
    /// Also run this graph for the same time and compare its HAL → commands
    /// latency (repeatable). Default without `--graph` and `--smoke`: the RTC
    /// loops as separate processes, `deploy/graphs/sim_rtc_processes.toml`.
    #[arg(long)]
    compare: Vec<PathBuf>,
}

fn parse_place(s: &str) -> Result<(String, usize), String> {
    let (name, cpu) = s
        .split_once('=')
        .ok_or_else(|| format!("`{s}`: expected PROCESS=CPU"))?;
    let cpu = cpu
        .parse()
        .map_err(|e| format!("`{s}`: CPU `{cpu}` is not a number ({e})"))?;
    Ok((name.to_string(), cpu))
}

/// Diagnostics watch plus `/proc` sampling of the supervisor's children.
struct Observer {
    watch: DiagWatch,
    procs: ProcTracker,
    me: i32,
}

impl Hooks for Observer {
    fn on_progress(&mut self, elapsed: Duration) -> Option<String> {
        self.procs.sample_children(self.me);
        self.watch.on_progress(elapsed)
    }

    fn on_graph_stopped(&mut self) {
        self.watch.on_graph_stopped();
    }
}

const COMMAND_TOPICS: [&str; 3] = [
    "etna/hal/steering_cmd",
    "etna/hal/wheel_cmd",
    "etna/hal/arm_cmd",
];

/// Per command topic: HAL state stamp → command stamp, from the recording.
fn command_latencies(recording: &Path) -> Result<Vec<(String, LatencySummary)>, String> {
    let rec = etna_telemetry::read_recording(recording).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for topic in COMMAND_TOPICS {
        let mut h = new_histogram();
        for m in rec.messages.iter().filter(|m| m.topic == topic) {
            let Ok(v) = serde_json::from_slice::<Value>(&m.payload) else {
                continue;
            };
            let (Some(stamp), Some(input)) = (
                v["header"]["stamp_ns"].as_u64(),
                v["header"]["input_stamp_ns"].as_u64(),
            ) else {
                continue;
            };
            if input > 0 && stamp >= input {
                let _ = h.record((stamp - input).max(1));
            }
        }
        out.push((topic.to_string(), LatencySummary::of(&h)));
    }
    Ok(out)
}

fn load_graph(args: &Args, root: &Path, path: Option<&Path>) -> Result<Graph, String> {
    let path = path
        .map(Path::to_path_buf)
        .unwrap_or_else(|| root.join("deploy/graphs/sim.toml"));
    let options = LoadOptions::for_this_machine().map_err(|e| e.to_string())?;
    // Validated (and given its restart defaults) on the clock it runs on.
    let mut g = graph::load_on_clock(&path, &options, Some(ClockName::Realtime))
        .map_err(|e| e.to_string())?;
    g.duration_s = args.duration.unwrap_or(args.mode.pick(60.0, 15.0, 3.0));
    g.out_dir = args
        .out
        .clone()
        .unwrap_or_else(|| root.join("perf/out/e2e"));
    for (name, cpu) in &args.place {
        if *cpu >= options.cpu_count {
            return Err(format!(
                "--place {name}={cpu}: this machine has {} CPUs",
                options.cpu_count
            ));
        }
        let p = g
            .processes
            .iter_mut()
            .find(|p| &p.name == name)
            .ok_or_else(|| format!("--place: no process `{name}` in {}", path.display()))?;
        p.cpu = Some(*cpu);
    }
    Ok(g)
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1000.0
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    bench_line::finish("e2e_bench", args.mode.json, run(&args))
}

fn run(args: &Args) -> Result<Value, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let root = root.canonicalize().unwrap_or(root);
    let prefix = iox_files::unique_prefix("e2e");
    std::env::set_var(etna_runtime::ipc::PREFIX_ENV, &prefix);
    let graph = load_graph(args, &root, args.graph.as_deref())?;
    let scenario = etna_scenario::load_or_default(graph.scenario.as_deref(), None)
        .map_err(|e| e.to_string())?;
    let (outcome, diags, obs) = run_supervised(&graph, args.cyclictest)?;
    iox_files::remove_prefixed(&prefix);
    eprintln!("{outcome}");
    let title = format!(
        "perf e2e: graph `{}`, realtime, {} s",
        graph.name, graph.duration_s
    );
    let results = write_run_results(
        &graph.out_dir,
        &title,
        &scenario,
        diags.clone(),
        &outcome.cyclictest,
        &outcome.incidents,
    );
    if !outcome.success() {
        return Err(format!("the graph did not run to its end: {outcome}"));
    }
    let results = results?;
    if diags.is_empty() {
        return Err(match obs.watch.node_error() {
            Some(e) => format!("no diagnostics received from the graph: {e}"),
            None => "no diagnostics received from the graph".into(),
        });
    }
    let compare: Vec<PathBuf> = if !args.compare.is_empty() {
        args.compare.clone()
    } else if args.graph.is_none() && !args.mode.smoke {
        vec![root.join("deploy/graphs/sim_rtc_processes.toml")]
    } else {
        Vec::new()
    };
    let mut layouts = vec![layout_row(&graph, &diags)];
    for path in &compare {
        let mut other = load_graph(args, &root, Some(path))?;
        other.out_dir = graph.out_dir.with_file_name(format!("e2e_{}", other.name));
        let (o, d, _) = run_supervised(&other, false)?;
        iox_files::remove_prefixed(&prefix);
        if !o.success() {
            return Err(format!(
                "compared graph `{}` did not run to its end: {o}",
                other.name
            ));
        }
        layouts.push(layout_row(&other, &d));
    }
    finish(args, &graph, diags, obs, results, layouts)
}

/// HAL → commands of one graph, for the layout comparison.
fn layout_row(graph: &Graph, diags: &[Diag]) -> Value {
    let hal = diags.iter().find(|d| d.e2e_count > 0);
    let layout: Vec<String> = graph
        .processes
        .iter()
        .filter(|p| p.side == etna_deploy::graph::Side::Rtc)
        .map(|p| match &p.hosts {
            Some(h) => format!(
                "{} ({}) cpu {}",
                p.name,
                h.join(" + "),
                p.cpu.map_or("any".into(), |c| c.to_string())
            ),
            None => format!(
                "{} cpu {}",
                p.name,
                p.cpu.map_or("any".into(), |c| c.to_string())
            ),
        })
        .collect();
    json!({
        "graph": graph.name,
        "file": graph.source,
        "rtc_layout": layout.join(", "),
        "hal_e2e_us": hal.map(|h| [us(h.e2e_ns[0]), us(h.e2e_ns[1]), us(h.e2e_ns[2]), us(h.e2e_ns[3])]),
        "samples": hal.map(|h| h.e2e_count),
        "hal_cycles": hal.map(|h| h.cycles),
    })
}

/// Runs `graph` under etna-deploy's supervisor with the diagnostics watch
/// and `/proc` sampling.
fn run_supervised(
    graph: &Graph,
    cyclictest: bool,
) -> Result<(supervisor::RunOutcome, Vec<Diag>, Observer), String> {
    std::fs::create_dir_all(&graph.out_dir)
        .map_err(|e| format!("{}: {e}", graph.out_dir.display()))?;
    // The processes get the graph's command producers, as under `etna-deploy run`.
    let scenario = etna_scenario::load_or_default(graph.scenario.as_deref(), None)
        .map_err(|e| e.to_string())?;
    let producers = etna_deploy::graph::command_producers_env(graph, &scenario)?;
    let options = RunOptions {
        command_producers: Some(producers),
        cyclictest: if cyclictest {
            CyclictestMode::IfInstalled {
                priority: None,
                histogram_max_us: 1000,
            }
        } else {
            CyclictestMode::Off
        },
        progress: ProgressMode::Off,
        ..RunOptions::default()
    };
    options
        .stop
        .install_handlers()
        .map_err(|e| format!("signal handlers: {e}"))?;
    let mut obs = Observer {
        watch: DiagWatch::new(graph),
        procs: ProcTracker::default(),
        me: std::process::id() as i32,
    };
    let outcome = supervisor::run(graph, &options, &mut obs);
    obs.watch.poll();
    let diags: Vec<Diag> = obs.watch.summaries();
    obs.watch.close();
    Ok((outcome, diags, obs))
}

fn finish(
    args: &Args,
    graph: &Graph,
    diags: Vec<Diag>,
    obs: Observer,
    results: Option<etna_evaluation::ScenarioResults>,
    layouts: Vec<Value>,
) -> Result<Value, String> {
    let recording = graph.out_dir.join("recording.mcap");
    let per_topic = command_latencies(&recording).unwrap_or_default();
    let losses = recorder_losses(&recording).unwrap_or_default();
    let (total, lost): (u64, u64) = losses.values().fold((0, 0), |a, v| (a.0 + v.0, a.1 + v.1));
    let usage = obs.procs.usage();
    let usage_of = |name: &str| {
        usage
            .iter()
            .find(|u| !u.0.is_empty() && name.starts_with(u.0.as_str()))
            .cloned()
    };

    let hal = diags.iter().find(|d| d.e2e_count > 0);
    let mut md = String::new();
    let placement: Vec<String> = graph
        .processes
        .iter()
        .map(|p| {
            format!(
                "{} cpu {}{}",
                p.name,
                p.cpu.map_or("any".into(), |c| c.to_string()),
                p.priority.map_or(String::new(), |x| format!(" FIFO {x}"))
            )
        })
        .collect();
    md.push_str(&format!(
        "Graph `{}` ({}), realtime clock, {} s; cyclictest beside it: {}. Placement: {}.\n\
         etna-deploy's own report of this run: `{}`.\n\n",
        graph.name,
        graph.source.display(),
        graph.duration_s,
        if args.cyclictest {
            "yes"
        } else {
            "no (measured separately, see jitter)"
        },
        placement.join(", "),
        graph.out_dir.join("report.md").display()
    ));
    // Cycles every RTC loop ran: the ones the HAL could time.
    let rtc_nodes: Vec<&str> = graph
        .processes
        .iter()
        .filter(|p| p.side == etna_deploy::graph::Side::Rtc)
        .flat_map(|p| p.nodes())
        .collect();
    let rtc_cycles = diags
        .iter()
        .filter(|d| rtc_nodes.contains(&d.process.as_str()))
        .map(|d| d.cycles)
        .min()
        .unwrap_or(0);
    let mut budgets = Vec::new();
    if let Some(h) = hal {
        let p99 = us(h.e2e_ns[1]);
        md.push_str(&format!(
            "**HAL state → all RTC commands back at the HAL** ({} samples): p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs — budget p99 ≤ 300 µs: **{}**. \
             Measured by the HAL at its next release, from the state's stamp to the publication stamp of the last command computed from it; \
             of the {} cycles the RTC loops ran (the HAL ran {}; the rest is their start-up), {} had a command miss the next release.\n\n",
            h.e2e_count,
            us(h.e2e_ns[0]),
            p99,
            us(h.e2e_ns[2]),
            us(h.e2e_ns[3]),
            if p99 <= 300.0 { "met" } else { "MISSED" },
            rtc_cycles,
            h.cycles,
            rtc_cycles.saturating_sub(h.e2e_count)
        ));
        budgets.push(json!({"what": "HAL state → commands p99 µs", "value": p99, "budget": "≤ 300", "met": p99 <= 300.0}));
    }
    if layouts.len() > 1 {
        md.push_str("Process layouts of the RTC loops, run one after the other for the same time (HAL → all RTC commands, µs):\n\n\
                     | graph | RTC processes | samples | p50 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|\n");
        for l in &layouts {
            let e = &l["hal_e2e_us"];
            let f = |i: usize| e[i].as_f64().map_or("–".into(), |v| format!("{v:.0}"));
            md.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} |\n",
                l["graph"].as_str().unwrap_or(""),
                l["rtc_layout"].as_str().unwrap_or(""),
                l["samples"].as_u64().unwrap_or(0),
                f(0),
                f(1),
                f(2),
                f(3)
            ));
        }
        md.push('\n');
    }
    md.push_str("HAL state stamp → command stamped by each RTC service (from the recording; excludes the hop back to the HAL), µs:\n\n| command | samples | p50 | p90 | p99 | p99.9 | max |\n|---|---|---|---|---|---|---|\n");
    for (topic, s) in &per_topic {
        md.push_str(&format!(
            "| {topic} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} |\n",
            s.count,
            s.p50_ns / 1e3,
            s.p90_ns / 1e3,
            s.p99_ns / 1e3,
            s.p999_ns / 1e3,
            s.max_ns / 1e3
        ));
    }
    md.push_str("\nPer process (wake-up lateness and compute time in µs, from each process' diagnostics; CPU share of one core and peak RSS from /proc):\n\n\
                 | process | cpu | sched | cycles | overruns | lateness p50 | p99 | p99.9 | max | compute p50 | p99 | max | CPU share | peak RSS MiB |\n\
                 |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut procs = Vec::new();
    for d in &diags {
        let name = d.process.as_str().to_string();
        // A node hosted with others (rtc_loops) shares its process' CPU and memory.
        let host = graph
            .processes
            .iter()
            .find(|p| p.nodes().contains(&name.as_str()))
            .map_or(name.clone(), |p| p.name.clone());
        let u = usage_of(&host);
        let shared = if host != name {
            format!(" (all of {host})")
        } else {
            String::new()
        };
        md.push_str(&format!(
            "| {name} | {} | {} | {} | {} | {:.0} | {:.0} | {:.0} | {:.0} | {:.1} | {:.1} | {:.1} | {} | {} |\n",
            if d.cpu >= 0 { d.cpu.to_string() } else { "any".into() },
            if d.sched_policy == 1 { format!("FIFO {}", d.priority) } else { "OTHER".into() },
            d.cycles,
            d.overruns,
            us(d.lateness_ns[0]),
            us(d.lateness_ns[1]),
            us(d.lateness_ns[2]),
            us(d.lateness_ns[3]),
            us(d.compute_ns[0]),
            us(d.compute_ns[1]),
            us(d.compute_ns[3]),
            u.as_ref().map_or("–".into(), |u| format!("{:.1} %{shared}", 100.0 * u.1)),
            u.as_ref().map_or("–".into(), |u| format!("{:.1}{shared}", u.2 as f64 / 1024.0)),
        ));
        procs.push(json!({
            "process": name, "host_process": host, "cpu": d.cpu, "fifo_priority": if d.sched_policy == 1 { Some(d.priority) } else { None },
            "cycles": d.cycles, "overruns": d.overruns, "faults": d.faults,
            "lateness_us": [us(d.lateness_ns[0]), us(d.lateness_ns[1]), us(d.lateness_ns[2]), us(d.lateness_ns[3])],
            "compute_us": [us(d.compute_ns[0]), us(d.compute_ns[1]), us(d.compute_ns[2]), us(d.compute_ns[3])],
            "e2e_us": if d.e2e_count > 0 { Some([us(d.e2e_ns[0]), us(d.e2e_ns[1]), us(d.e2e_ns[2]), us(d.e2e_ns[3])]) } else { None },
            "cpu_share": u.as_ref().map(|u| u.1),
            "peak_rss_kib": u.as_ref().map(|u| u.2),
        }));
    }
    md.push_str(&format!(
        "\nRecorder: {total} messages on {} channels, {lost} lost (budget 0: {}).\n",
        losses.len(),
        if lost == 0 { "met" } else { "MISSED" }
    ));
    budgets
        .push(json!({"what": "recorder losses", "value": lost, "budget": "0", "met": lost == 0}));
    if let Some(r) = &results {
        md.push_str(&format!(
            "Tracking RMSE after {:.0} s: {:.4} m.\n",
            r.metrics.settling_time_s, r.metrics.rmse_translation_m
        ));
    }
    let histograms: Vec<Value> = hal
        .map(|h| {
            let bars: Vec<[f64; 3]> = etna_telemetry::report::diag_histogram_bars(&h.e2e_hist)
                .iter()
                .filter(|b| b.count > 0)
                .map(|b| [b.lower, b.upper, b.count as f64])
                .collect();
            vec![json!({"file": "e2e_hal_commands.png", "title": format!("HAL state → all RTC commands back ({} samples)", h.e2e_count),
                        "x_label": "latency [µs] (log)", "bars": bars, "marker_us": 300.0, "marker_label": "budget p99 ≤ 300 µs"})]
        })
        .unwrap_or_default();
    Ok(json!({
        "bench": "e2e",
        "title": "End to end: the default graph in realtime",
        "smoke": args.mode.smoke,
        "duration_s": graph.duration_s,
        "placement": placement,
        "hal_e2e_us": hal.map(|h| [us(h.e2e_ns[0]), us(h.e2e_ns[1]), us(h.e2e_ns[2]), us(h.e2e_ns[3])]),
        "hal_e2e_samples": hal.map(|h| h.e2e_count),
        "rtc_cycles": rtc_cycles,
        "per_command": per_topic.iter().map(|(t, s)| json!({"topic": t, "summary": s})).collect::<Vec<_>>(),
        "processes": procs,
        "layouts": layouts,
        "recorder": {"messages": total, "lost": lost, "channels": losses.len()},
        "budgets": budgets,
        "markdown": md,
        "histograms": histograms,
        "deploy_report": graph.out_dir.join("report.md"),
    }))
}
