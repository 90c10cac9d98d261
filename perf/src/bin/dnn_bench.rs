//! DNN inference: the allocation-free forward pass of `etna_learning`
//! beside candle's (candle-nn LSTM + linear layers, CPU, f32) on the same
//! weights (one safetensors buffer) and the same inputs, and the round trip
//! lbmpc → dnn_inference → lbmpc over iceoryx2 request-response, with
//! dnn_inference's `Server` in a child process.
//!
//! ```text
//! dnn_bench [--json] [--smoke] [--quick]
//! ```
//! Budgets (issue #12): inference median ≤ 20 µs (thesis: 90 µs on the OBC)
//! and ≤ 0.5 × candle's; the round trip is part of the LB-MPC cycle (p99 ≤ 1
//! ms). Both implementations must agree to 1e-5 on every input, or the run
//! fails. The child is killed and the run's iceoryx2 files are removed on
//! every exit path.

use candle_core::{DType, Device, Tensor};
use candle_nn::{Module, VarBuilder, RNN};
use clap::Parser;
use etna_contracts::SourceId;
use etna_learning::{
    parse_weights, weights_bytes, Network, NetworkParameters, NnClient, Workspace, DENSE, FEATURES,
    HIDDEN, INPUTS, OUTPUTS, SEQUENCE,
};
use etna_perf::bench_line::print_result;
use etna_perf::bench_mode::BenchMode;
use etna_perf::iox_files;
use etna_perf::latency::{new_histogram, ratio, LatencySummary};
use serde_json::json;
use std::collections::BTreeMap;
use std::hint::black_box;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    about = "DNN inference against candle, and the dnn_inference round trip",
    after_help = "Samples: 2000 × 20 calls (full), 500 × 20 (--quick), 20 × 5 (--smoke); \
                  round trips 20 000 / 5 000 / 200."
)]
struct Args {
    #[command(flatten)]
    mode: BenchMode,
    /// Child mode: serve this weights file as dnn_inference does, until stdin closes.
    #[arg(long, hide = true)]
    serve: Option<PathBuf>,
}

/// The median budget of the forward pass, ns.
const MEDIAN_BUDGET_NS: f64 = 20_000.0;
/// The forward pass against candle's, at the median.
const CANDLE_RATIO_BUDGET: f64 = 0.5;
/// The LB-MPC cycle budget the round trip is part of, ns.
const CYCLE_BUDGET_NS: f64 = 1_000_000.0;
/// Agreement required between the two implementations.
const AGREEMENT: f64 = 1e-5;

/// Weights of a trained network's scale: PyTorch-initialised, feature and
/// target statistics of the physical quantities (cm errors, 0.3 m/s).
fn parameters() -> NetworkParameters {
    let mut p = NetworkParameters::seeded(42);
    for i in 0..FEATURES {
        p.feature_mean[i] = 0.3 * ((i as f32) * 0.37).sin();
        p.feature_std[i] = 0.02 + 0.1 * ((i as f32) * 0.91).cos().abs();
    }
    for o in 0..OUTPUTS {
        p.target_mean[o] = 0.01 * ((o as f32) * 1.3).sin();
        p.target_std[o] = 0.01 + 0.04 * ((o as f32) * 0.7).cos().abs();
    }
    p
}

/// 256 inputs Γ around the feature statistics (xorshift64*, fixed seed).
fn inputs(p: &NetworkParameters) -> Vec<[f32; INPUTS]> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        ((s.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    };
    (0..256)
        .map(|_| {
            std::array::from_fn(|i| {
                let f = i % FEATURES;
                p.feature_mean[f] + 2.0 * p.feature_std[f] * next()
            })
        })
        .collect()
}

/// The same network in candle, from the same safetensors buffer.
struct CandleNet {
    lstm: candle_nn::LSTM,
    dense1: candle_nn::Linear,
    dense2: candle_nn::Linear,
    feature_mean: Tensor,
    feature_std: Tensor,
    target_mean: Tensor,
    target_std: Tensor,
}

impl CandleNet {
    fn new(bytes: &[u8]) -> candle_core::Result<Self> {
        let vb = VarBuilder::from_slice_safetensors(bytes, DType::F32, &Device::Cpu)?;
        let s = vb.pp("standardization");
        Ok(Self {
            lstm: candle_nn::lstm(FEATURES, HIDDEN, Default::default(), vb.pp("lstm"))?,
            dense1: candle_nn::linear(HIDDEN, DENSE, vb.pp("dense1"))?,
            dense2: candle_nn::linear(DENSE, OUTPUTS, vb.pp("dense2"))?,
            feature_mean: s.get(FEATURES, "feature_mean")?,
            feature_std: s.get(FEATURES, "feature_std")?,
            target_mean: s.get(OUTPUTS, "target_mean")?,
            target_std: s.get(OUTPUTS, "target_std")?,
        })
    }

    /// From the raw Γ to the de-standardised output, as a candle server would.
    fn forward(&self, input: &[f32; INPUTS]) -> candle_core::Result<Vec<f32>> {
        let x = Tensor::from_slice(input, (1, SEQUENCE, FEATURES), &Device::Cpu)?;
        let x = x
            .broadcast_sub(&self.feature_mean)?
            .broadcast_div(&self.feature_std)?;
        let states = self.lstm.seq(&x)?;
        let h = states.last().expect("l ≥ 1 steps").h();
        let y = self.dense1.forward(h)?.relu()?;
        let z = self.dense2.forward(&y)?;
        let out = z
            .broadcast_mul(&self.target_std)?
            .broadcast_add(&self.target_mean)?;
        out.flatten_all()?.to_vec1::<f32>()
    }
}

struct Timing {
    median_ns: f64,
    p99_ns: f64,
}

fn time_calls(
    samples: usize,
    batch: usize,
    n_inputs: usize,
    mut f: impl FnMut(usize) -> f32,
) -> Timing {
    let mut per_call = Vec::with_capacity(samples);
    let mut sink = 0.0;
    let mut k = 0;
    for _ in 0..samples {
        let t0 = Instant::now();
        for _ in 0..batch {
            sink += f(black_box(k));
            k = (k + 1) % n_inputs;
        }
        per_call.push(t0.elapsed().as_nanos() as f64 / batch as f64);
    }
    black_box(sink);
    per_call.sort_by(f64::total_cmp);
    let at = |q: f64| {
        per_call[((q * (per_call.len() - 1) as f64).round() as usize).min(per_call.len() - 1)]
    };
    Timing {
        median_ns: at(0.5),
        p99_ns: at(0.99),
    }
}

/// Kills the child and removes the run's iceoryx2 files on every exit path.
struct ChildGuard {
    child: Option<Child>,
    prefix: String,
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            drop(c.stdin.take());
            let deadline = Instant::now() + Duration::from_secs(2);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        iox_files::remove_prefixed(&self.prefix);
    }
}

/// Child: dnn_inference's `Server` on `weights` until stdin closes.
fn serve_main(weights: PathBuf) -> Result<(), String> {
    let nn = etna_learning::create_nn_node("dnn_bench_server")?;
    let node = etna_runtime::ipc::create_node("dnn_bench_server")?;
    let config = etna_dnn_inference::DnnInferenceConfig {
        weights,
        poll_interval_s: 10.0,
    };
    let mut server = etna_dnn_inference::Server::new(nn, &node, &config)?;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watcher = stop.clone();
    std::thread::spawn(move || {
        let mut sink = Vec::new();
        let _ = std::io::stdin().read_to_end(&mut sink);
        watcher.store(true, std::sync::atomic::Ordering::Relaxed);
    });
    println!("ready");
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        server.serve(Duration::from_millis(50))?;
    }
    Ok(())
}

/// Round trips through a dnn_inference child: the summary and the late count.
fn round_trips(
    weights: &std::path::Path,
    inputs: &[[f32; INPUTS]],
    n: usize,
    expected: &Network,
) -> Result<(LatencySummary, u64), String> {
    let prefix = iox_files::unique_prefix("dnn");
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut cmd = Command::new(exe);
    cmd.arg("--serve")
        .arg(weights)
        .env(etna_runtime::ipc::PREFIX_ENV, &prefix)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
    let mut guard = ChildGuard {
        child: Some(
            cmd.spawn()
                .map_err(|e| format!("cannot start the server child: {e}"))?,
        ),
        prefix: prefix.clone(),
    };
    let stdout = guard
        .child
        .as_mut()
        .and_then(|c| c.stdout.take())
        .ok_or("server stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut line = String::new();
        let _ = BufReader::new(stdout).read_line(&mut line);
        let _ = tx.send(line);
    });
    match rx.recv_timeout(Duration::from_secs(30)) {
        Ok(l) if l.trim() == "ready" => {}
        Ok(l) => return Err(format!("server child did not start (said `{}`)", l.trim())),
        Err(_) => return Err("server child not ready within 30 s".into()),
    }
    let mut config = etna_runtime::ipc::ipc_config()?;
    config.global.prefix =
        <iceoryx2::prelude::FileName as iceoryx2::prelude::SemanticString<_>>::new(
            prefix.as_bytes(),
        )
        .map_err(|e| format!("prefix: {e:?}"))?;
    let node = etna_learning::create_nn_node_with("dnn_bench_client", &config)?;
    let mut client = NnClient::with_node(node, SourceId::Lbmpc)?;
    let deadline = Duration::from_millis(100);
    // Warm-up: the first requests also connect the ports.
    for k in 0..50 {
        let _ = client.request(k, 0, &inputs[0], deadline);
    }
    let warm = client.counters();
    let mut h = new_histogram();
    for k in 0..n {
        let input = &inputs[k % inputs.len()];
        if let Some(a) = client.request(k as u64, 0, input, deadline) {
            if a.output != expected.predict(input) {
                return Err(format!(
                    "round trip {k}: the server's answer differs from the network's"
                ));
            }
            let _ = h.record(a.round_trip_ns.max(1));
        }
    }
    let c = client.counters();
    drop(client);
    drop(guard);
    if h.is_empty() {
        return Err("no round trip was answered".into());
    }
    Ok((
        LatencySummary::of(&h),
        c.late - warm.late + c.absent - warm.absent,
    ))
}

fn run(args: &Args) -> Result<serde_json::Value, String> {
    let (samples, batch, candle_samples, candle_batch, n_rt) = args.mode.pick(
        (2000, 20, 400, 5, 20_000),
        (500, 20, 100, 5, 5_000),
        (20, 5, 10, 2, 200),
    );
    let p = parameters();
    let bytes = weights_bytes(&p, &BTreeMap::new()).map_err(|e| e.to_string())?;
    let (loaded, _) = parse_weights(&bytes).map_err(|e| e.to_string())?;
    let net = Network::new(&loaded).map_err(|e| e.to_string())?;
    let candle = CandleNet::new(&bytes).map_err(|e| format!("candle: {e}"))?;
    let inputs = inputs(&p);

    let mut max_diff = 0.0f64;
    for input in &inputs {
        let a = net.predict(input);
        let b = candle.forward(input).map_err(|e| format!("candle: {e}"))?;
        for (x, y) in a.iter().zip(&b) {
            max_diff = max_diff.max(f64::from((x - y).abs()));
        }
    }
    if max_diff > AGREEMENT {
        return Err(format!(
            "etna and candle differ by {max_diff:e} (> {AGREEMENT:e})"
        ));
    }

    let mut ws = Workspace::new();
    let mut out = [0.0f32; OUTPUTS];
    let etna = time_calls(samples, batch, inputs.len(), |k| {
        net.forward(&mut ws, &inputs[k], &mut out);
        out[0]
    });
    let candle_t = time_calls(candle_samples, candle_batch, inputs.len(), |k| {
        candle.forward(&inputs[k]).map(|v| v[0]).unwrap_or(f32::NAN)
    });

    let dir = std::env::temp_dir().join(format!("etna_dnn_bench_{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let weights = dir.join("weights.safetensors");
    std::fs::write(&weights, &bytes).map_err(|e| e.to_string())?;
    let rt = round_trips(&weights, &inputs, n_rt, &net);
    let _ = std::fs::remove_dir_all(&dir);
    let (rt, late) = rt?;

    let r = ratio(etna.median_ns, candle_t.median_ns);
    let budgets = vec![
        json!({"what": "DNN inference median [µs]", "value": etna.median_ns / 1e3,
               "budget": "≤ 20", "met": etna.median_ns <= MEDIAN_BUDGET_NS}),
        json!({"what": "DNN inference median / candle median", "value": r,
               "budget": "≤ 0.5", "met": r.is_some_and(|x| x <= CANDLE_RATIO_BUDGET)}),
        json!({"what": "DNN round trip p99 over iceoryx2 [µs] (part of the LB-MPC cycle)", "value": rt.p99_ns / 1e3,
               "budget": "< 1000", "met": rt.p99_ns < CYCLE_BUDGET_NS}),
    ];
    let mut md = format!(
        "LSTM 59→25 over l = 10 steps, dense 25→64 ReLU, dense 64→30, standardised (one thread, SCHED_OTHER); \
         same weights and 256 inputs for both; max |etna − candle| = {max_diff:.1e}.\n\n\
         | forward pass | median µs | p99 µs |\n|---|---|---|\n\
         | etna_learning (allocation-free, f32) | {:.2} | {:.2} |\n\
         | candle-nn 0.9 (CPU, f32) | {:.2} | {:.2} |\n\
         | ratio etna / candle | {} | |\n\n\
         Round trip lbmpc → dnn_inference (child process) → lbmpc over iceoryx2 request-response, {} requests, \
         deadline 100 ms ({late} missed): p50 {:.1} µs, p90 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs.\n",
        etna.median_ns / 1e3,
        etna.p99_ns / 1e3,
        candle_t.median_ns / 1e3,
        candle_t.p99_ns / 1e3,
        r.map_or("–".into(), |x| format!("{x:.3}")),
        n_rt,
        rt.p50_ns / 1e3,
        rt.p90_ns / 1e3,
        rt.p99_ns / 1e3,
        rt.p999_ns / 1e3,
        rt.max_ns / 1e3,
    );
    md.push_str("\nThesis: 90 µs inference on the OBC, 31 ms LB-MPC cycle.\n");
    Ok(json!({
        "bench": "dnn",
        "title": "DNN inference and the dnn_inference round trip",
        "smoke": args.mode.smoke,
        "samples": samples,
        "batch": batch,
        "max_abs_diff_vs_candle": max_diff,
        "etna": {"median_ns": etna.median_ns, "p99_ns": etna.p99_ns},
        "candle": {"median_ns": candle_t.median_ns, "p99_ns": candle_t.p99_ns},
        "ratios": [{"ratio": "etna/candle", "p50": r}],
        "round_trip": rt,
        "round_trip_missed": late,
        "budgets": budgets,
        "markdown": md,
    }))
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    if let Some(weights) = args.serve.clone() {
        return match serve_main(weights) {
            Ok(()) => std::process::ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("dnn_bench server: {e}");
                std::process::ExitCode::FAILURE
            }
        };
    }
    match run(&args) {
        Ok(v) => {
            if args.mode.json {
                print_result(&v);
            } else {
                println!("{}", v["markdown"].as_str().unwrap_or(""));
            }
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("dnn_bench: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
