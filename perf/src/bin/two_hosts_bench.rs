//! The default mission on one host and on two, in realtime, compared over
//! repeated runs: the figure-of-eight of `deploy/graphs/sim.toml` and of
//! its two-host split `deploy/graphs/sim_two_hosts.toml` (the RTC and the
//! OBC in two network namespaces joined by a veth pair, `etna_netns`, each
//! with a private /dev/shm; the link is etna-link over zenoh), each scored
//! after 3 s. The one-host run happens in the RTC's namespace with the same
//! isolation, so that the link is the only difference.
//!
//! Single realtime runs differ (a loaded 2-core machine delays the OBC's
//! best-effort processes; before the pre-steering wait counted from the
//! commands' arrival and the link discovered only every 30 s once settled,
//! two-host runs spread over 0.8-4.7 mm against one host's 1.1 mm), so the
//! comparison is of medians: pairs of runs, the order alternating within
//! each pair (one, two; then two, one; …), and the budget is
//! median(two hosts) ≤ 1.2 × median(one host).
//!
//! Pairs × run length: 5 × 20 s (full), 3 × 10 s (`--quick`), 1 × 6 s
//! (`--smoke`). Without namespaces (not root, no iproute2) it says why and
//! measures nothing.

use clap::Parser;
use etna_netns::TwoHosts;
use etna_perf::bench_line::finish;
use serde_json::{json, Value};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(about = "The default mission on one host and on two: tracking RMSE over repeated runs")]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    /// Output folder of the runs (default: perf/out/two_hosts).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// The budget: two hosts track within 20 % of one (issue 15).
const RMSE_RATIO_BUDGET: f64 = 1.2;

/// The OBC's part starts this much earlier and runs this much longer than
/// the RTC's, so that its recorder records the RTC's whole run.
const OBC_LEAD: Duration = Duration::from_secs(2);
const OBC_EXTRA_S: f64 = 4.0;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("perf/ is in the workspace")
        .to_path_buf()
}

/// `deploy/graphs/<name>.toml` running the figure-of-eight scored after
/// 3 s, written into `dir`.
fn scored_after_3_s(dir: &Path, name: &str) -> Result<PathBuf, String> {
    let read =
        |p: PathBuf| std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()));
    let scenario = dir.join("figure_eight.toml");
    let text = read(workspace().join("deploy/scenarios/figure_eight.toml"))?;
    let scored = text.replace("settle_s = 20.0", "settle_s = 3.0");
    if scored == text {
        return Err("deploy/scenarios/figure_eight.toml has no `settle_s = 20.0`".into());
    }
    std::fs::write(&scenario, scored).map_err(|e| e.to_string())?;
    let original = read(workspace().join(format!("deploy/graphs/{name}.toml")))?;
    let graph = original.replace(
        "\"../scenarios/figure_eight.toml\"",
        &format!("\"{}\"", scenario.display()),
    );
    if graph == original {
        return Err(format!("{name}.toml does not run the figure-of-eight"));
    }
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, graph).map_err(|e| e.to_string())?;
    Ok(path)
}

/// A shell script on host `ns` in a process group of its own, its output
/// into `log`.
fn spawn(hosts: &TwoHosts, ns: &str, script: &str, log: &Path) -> Result<Child, String> {
    let file = std::fs::File::create(log).map_err(|e| format!("{}: {e}", log.display()))?;
    let err = file.try_clone().map_err(|e| e.to_string())?;
    let mut c = hosts.on(ns, script);
    c.stdin(Stdio::null())
        .stdout(file)
        .stderr(err)
        .process_group(0);
    c.spawn().map_err(|e| format!("{script}: {e}"))
}

/// Waits for `child` at most `timeout`; kills its group if it is not done.
fn wait_bounded(mut child: Child, timeout: Duration, what: &str, log: &Path) -> Result<(), String> {
    let end = Instant::now() + timeout;
    loop {
        match child.try_wait().map_err(|e| e.to_string())? {
            Some(s) if s.success() => return Ok(()),
            Some(s) => {
                return Err(format!(
                    "{what} ended with {s}: {}",
                    std::fs::read_to_string(log).unwrap_or_default()
                ))
            }
            None if Instant::now() > end => {
                let _ = nix::sys::signal::kill(
                    nix::unistd::Pid::from_raw(-(child.id() as i32)),
                    nix::sys::signal::Signal::SIGKILL,
                );
                let _ = child.wait();
                return Err(format!("{what} did not end within {timeout:?}"));
            }
            None => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}

/// The translational RMSE etna-deploy wrote for the run in `out`.
fn rmse(out: &Path) -> Result<f64, String> {
    let path = out.join("metrics.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    v["rmse_translation_m"]
        .as_f64()
        .ok_or_else(|| format!("{}: no rmse_translation_m", path.display()))
}

struct Runner<'a> {
    hosts: &'a TwoHosts,
    deploy: PathBuf,
    one: PathBuf,
    two: PathBuf,
    out: PathBuf,
    duration_s: f64,
}

impl Runner<'_> {
    fn run_line(&self, graph: &Path, host: Option<&str>, duration_s: f64, out: &Path) -> String {
        format!(
            "exec {} run {} {} --duration {duration_s} --no-cyclictest --progress off --out {}",
            self.deploy.display(),
            graph.display(),
            host.map(|h| format!("--host {h}")).unwrap_or_default(),
            out.display()
        )
    }

    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.duration_s + OBC_EXTRA_S + 60.0)
    }

    /// The one-host graph in the RTC's namespace; its RMSE.
    fn one_host(&self, i: usize) -> Result<f64, String> {
        let out = self.out.join(format!("one_{i}"));
        let log = self.out.join(format!("one_{i}.log"));
        let line = self.run_line(&self.one, None, self.duration_s, &out);
        let child = spawn(self.hosts, &self.hosts.rtc, &line, &log)?;
        wait_bounded(child, self.timeout(), "one-host run", &log)?;
        rmse(&out)
    }

    /// The two-host graph, the OBC's part first; the RMSE its recording
    /// gives.
    fn two_hosts(&self, i: usize) -> Result<f64, String> {
        let (obc_out, rtc_out) = (
            self.out.join(format!("two_{i}_obc")),
            self.out.join(format!("two_{i}_rtc")),
        );
        let (obc_log, rtc_log) = (
            self.out.join(format!("two_{i}_obc.log")),
            self.out.join(format!("two_{i}_rtc.log")),
        );
        let obc_line = self.run_line(
            &self.two,
            Some("obc"),
            self.duration_s + OBC_EXTRA_S,
            &obc_out,
        );
        let obc = spawn(self.hosts, &self.hosts.obc, &obc_line, &obc_log)?;
        std::thread::sleep(OBC_LEAD);
        let rtc_line = self.run_line(&self.two, Some("rtc"), self.duration_s, &rtc_out);
        let rtc = spawn(self.hosts, &self.hosts.rtc, &rtc_line, &rtc_log);
        let rtc_done = rtc.and_then(|c| wait_bounded(c, self.timeout(), "RTC part", &rtc_log));
        let obc_done = wait_bounded(obc, self.timeout(), "OBC part", &obc_log);
        rtc_done?;
        obc_done?;
        rmse(&obc_out)
    }
}

/// The median of `v` (NaN for none).
fn median(v: Vec<f64>) -> f64 {
    etna_perf::jitter_rounds::median(v).unwrap_or(f64::NAN)
}

fn run(args: &Args) -> Result<Value, String> {
    let (pairs, duration_s): (usize, f64) = args.mode.pick((5, 20.0), (3, 10.0), (1, 6.0));
    let title = "The default mission on one host and on two (realtime, tracking RMSE)";
    let hosts = match TwoHosts::new("tb") {
        Ok(h) => h,
        Err(why) => {
            return Ok(json!({
                "bench": "two_hosts",
                "title": title,
                "markdown": format!("Not measured: no two network namespaces here ({why}).\n"),
                "skipped": format!("no two network namespaces here ({why})"),
            }))
        }
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| workspace().join("perf/out/two_hosts"));
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let me = std::env::current_exe().map_err(|e| e.to_string())?;
    let runner = Runner {
        hosts: &hosts,
        deploy: me.with_file_name("etna-deploy"),
        one: scored_after_3_s(&out, "sim")?,
        two: scored_after_3_s(&out, "sim_two_hosts")?,
        out: out.clone(),
        duration_s,
    };
    let (mut one, mut two) = (Vec::with_capacity(pairs), Vec::with_capacity(pairs));
    for i in 0..pairs {
        // Alternating order: a machine that slows down over the runs
        // weighs on both sides alike.
        if i % 2 == 0 {
            one.push(runner.one_host(i)?);
            two.push(runner.two_hosts(i)?);
        } else {
            two.push(runner.two_hosts(i)?);
            one.push(runner.one_host(i)?);
        }
        eprintln!(
            "two_hosts_bench: pair {}: one host {:.4} m, two hosts {:.4} m",
            i + 1,
            one[i],
            two[i]
        );
    }
    let (m1, m2) = (median(one.clone()), median(two.clone()));
    let ratio = m2 / m1;
    let mut md =
        format!(
        "The figure-of-eight, {duration_s} s per run, scored after 3 s; {pairs} pair(s) of runs, \
         one host (`sim.toml`, in the RTC's namespace) and two hosts (`sim_two_hosts.toml`, \
         RTC and OBC namespaces over etna-link), the order alternating ({}).\n\n\
         | pair | one host RMSE [m] | two hosts RMSE [m] |\n|---|---|---|\n",
        if cfg!(debug_assertions) { "debug build" } else { "release build" }
    );
    for (i, (a, b)) in one.iter().zip(&two).enumerate() {
        md.push_str(&format!("| {} | {a:.4} | {b:.4} |\n", i + 1));
    }
    md.push_str(&format!(
        "\nMedians: one host {m1:.4} m, two hosts {m2:.4} m; two / one {ratio:.2} \
         (budget ≤ {RMSE_RATIO_BUDGET}).\n"
    ));
    drop(hosts);
    Ok(json!({
        "bench": "two_hosts",
        "title": title,
        "markdown": md,
        "one_host_rmse_m": one,
        "two_hosts_rmse_m": two,
        "budgets": [
            {"what": "two-host RMSE / one-host RMSE (medians)", "value": ratio,
             "budget": format!("≤ {RMSE_RATIO_BUDGET}"), "met": ratio <= RMSE_RATIO_BUDGET},
        ],
    }))
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    finish("two_hosts_bench", args.mode.json, run(&args))
}
