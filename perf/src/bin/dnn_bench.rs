//! DNN inference: the allocation-free forward pass of `etna_learning`
//! beside candle's (candle-nn LSTM + linear layers, CPU, f32) on the same
//! weights (one safetensors buffer) and the same inputs, the round trip
//! lbmpc → dnn_inference → lbmpc over iceoryx2 request-response, with
//! dnn_inference's `Server` in a child process, and the whole LB-MPC cycle
//! of lbmpc's `MpcLoop` in closed loop (γ_k into Γ_k, Eq. 4.58–4.59 →
//! request → answer → QP (4.53)–(4.57) with the offsets) through that child,
//! beside the same cycle with the network in process (the baseline).
//!
//! ```text
//! dnn_bench [--json] [--smoke] [--quick]
//! ```
//! Budgets (issue #12): inference median ≤ 20 µs (thesis: 90 µs on the OBC)
//! and ≤ 0.5 × candle's; the LB-MPC cycle including the round trip p99 ≤ 1
//! ms (thesis: 31 ms). Both implementations must agree to 1e-5 on every input, or the run
//! fails. The child is killed and the run's iceoryx2 files are removed on
//! every exit path.

use candle_core::{DType, Device, Tensor};
use candle_nn::{Module, VarBuilder, RNN};
use clap::Parser;
use etna_contracts::{LbmpcStatus, SourceId};
use etna_control::tracking_controller::{ControllerKind, ControllerSection};
use etna_lbmpc::mpc_loop::{CycleInput, MpcLoop};
use etna_lbmpc::residual::{LocalResidual, ResidualSource, ServiceResidual};
use etna_learning::{
    parse_weights, weights_bytes, Network, NetworkParameters, NnClient, Workspace, DENSE, FEATURES,
    HIDDEN, INPUTS, OUTPUTS, SEQUENCE,
};
use etna_perf::bench_line::finish;
use etna_perf::bench_mode::BenchMode;
use etna_perf::iox_files;
use etna_perf::latency::{new_histogram, ratio, LatencySummary};
use etna_runtime::clock::monotonic_ns;
use etna_runtime::{ClockMode, StepContext};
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
                  round trips 20 000 / 5 000 / 200; LB-MPC cycles 5000 / 1000 / 100."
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
/// The thesis' LB-MPC cycle on the OBC (§4.2.2), ns.
const THESIS_CYCLE_NS: f64 = 31e6;
/// lbmpc's DNN deadline in the cycle benchmark (`[controller.lbmpc] nn_deadline_ms` default).
const CYCLE_NN_DEADLINE: Duration = Duration::from_millis(5);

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
    let at = |q: f64| etna_perf::call_times::percentile(&per_call, q);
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

/// What the dnn_inference child was measured for.
struct ChildRuns {
    round_trip: LatencySummary,
    round_trip_missed: u64,
    cycle: LatencySummary,
    cycle_missed: u64,
}

/// An MPC loop of kind `lbmpc_closed` (§4.2.2 settings: N = 10, Q = I,
/// R = 10 I, 50 Hz NLC, 10 Hz MPC) with the DNN term from `residual`.
fn lbmpc_loop(residual: Box<dyn ResidualSource>) -> Result<MpcLoop, String> {
    let c = ControllerSection {
        kind: ControllerKind::LbmpcClosed,
        ..ControllerSection::default()
    };
    MpcLoop::new(&c, residual)?.ok_or_else(|| "lbmpc_closed runs no MPC loop".to_string())
}

/// Cycle inputs of a closed loop's scale (cm errors, 0.3 m/s), deterministic.
fn cycle_inputs(n: usize) -> Vec<CycleInput> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.1;
            CycleInput {
                error: [
                    0.02 * (0.7 * t).sin(),
                    0.03 * (0.5 * t).cos(),
                    0.05 * (0.3 * t).sin(),
                ],
                u_nlc: [0.3 + 0.02 * (0.9 * t).sin(), 0.2 * (0.2 * t).sin()],
                reference: std::array::from_fn(|i| [0.3, 0.2 * (0.2 * (t + 0.1 * i as f64)).sin()]),
                telemetry: [0.1 * (0.1 * t).sin(), 0.05 * (0.1 * t).cos(), 0.0, 0.0],
            }
        })
        .collect()
}

/// Times `loop_.cycle` on `inputs` (real-time clock: the deadline applies);
/// the first l − 1 cycles (Γ_k not yet full: no request) are not recorded.
fn time_cycles(loop_: &mut MpcLoop, inputs: &[CycleInput]) -> Vec<LbmpcStatus> {
    let mut statuses = Vec::with_capacity(inputs.len());
    for (k, input) in inputs.iter().enumerate() {
        let ctx = StepContext {
            tick: 100 * k as u64,
            now_ns: monotonic_ns(),
            clock: ClockMode::Realtime,
        };
        let t0 = Instant::now();
        let mut s = loop_.cycle(&ctx, black_box(input));
        // solve_time_us is the QP alone; the whole cycle goes beside it.
        s.solve_time_us = t0.elapsed().as_secs_f64() * 1e6;
        loop_.advance();
        statuses.push(s);
    }
    statuses
}

/// The cycle times of `statuses` after the warm-up, as a summary.
fn cycle_summary(statuses: &[LbmpcStatus]) -> LatencySummary {
    let mut h = new_histogram();
    for s in statuses.iter().skip(SEQUENCE - 1) {
        let _ = h.record(((s.solve_time_us * 1e3) as u64).max(1));
    }
    LatencySummary::of(&h)
}

/// Round trips and LB-MPC cycles through a dnn_inference child; the cycles'
/// answers must equal those of `local` (the in-process baseline's statuses).
fn round_trips(
    weights: &std::path::Path,
    inputs: &[[f32; INPUTS]],
    n: usize,
    expected: &Network,
    cycles: &[CycleInput],
    local: &[LbmpcStatus],
) -> Result<ChildRuns, String> {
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
    if h.is_empty() {
        return Err("no round trip was answered".into());
    }
    let round_trip_missed = c.late - warm.late + c.absent - warm.absent;

    // The whole cycle through the same child: the client moves into lbmpc's source.
    let mut lbmpc = lbmpc_loop(Box::new(ServiceResidual::with_client(
        client,
        CYCLE_NN_DEADLINE,
    )))?;
    let remote = time_cycles(&mut lbmpc, cycles);
    let cycle_missed = lbmpc.counters().nn_late;
    drop(lbmpc);
    drop(guard);
    if cycle_missed == 0 {
        for (k, (r, l)) in remote.iter().zip(local).enumerate() {
            if (r.nn_offset, r.u_mpc) != (l.nn_offset, l.u_mpc) {
                return Err(format!(
                    "LB-MPC cycle {k}: the cycle through dnn_inference differs from the in-process one"
                ));
            }
        }
    }
    Ok(ChildRuns {
        round_trip: LatencySummary::of(&h),
        round_trip_missed,
        cycle: cycle_summary(&remote),
        cycle_missed,
    })
}

fn run(args: &Args) -> Result<serde_json::Value, String> {
    let (samples, batch, candle_samples, candle_batch, n_rt, n_cycles) = args.mode.pick(
        (2000, 20, 400, 5, 20_000, 5000),
        (500, 20, 100, 5, 5_000, 1000),
        (20, 5, 10, 2, 200, 100),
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
    // The baseline: the same cycles with the network in process (LocalResidual).
    let cycles = cycle_inputs(n_cycles);
    let mut local_loop = lbmpc_loop(Box::new(LocalResidual::new(net.clone())))?;
    let local = time_cycles(&mut local_loop, &cycles);
    let local_cycle = cycle_summary(&local);
    let child = round_trips(&weights, &inputs, n_rt, &net, &cycles, &local);
    let _ = std::fs::remove_dir_all(&dir);
    let child = child?;
    let (rt, late) = (child.round_trip, child.round_trip_missed);
    let cycle = child.cycle;
    let cycle_ratio = ratio(cycle.p99_ns, local_cycle.p99_ns);
    let thesis_ratio = ratio(cycle.p99_ns, THESIS_CYCLE_NS);

    let r = ratio(etna.median_ns, candle_t.median_ns);
    let budgets = vec![
        json!({"what": "DNN inference median [µs]", "value": etna.median_ns / 1e3,
               "budget": "≤ 20", "met": etna.median_ns <= MEDIAN_BUDGET_NS}),
        json!({"what": "DNN inference median / candle median", "value": r,
               "budget": "≤ 0.5", "met": r.is_some_and(|x| x <= CANDLE_RATIO_BUDGET)}),
        json!({"what": "LB-MPC cycle p99 incl. the DNN round trip over iceoryx2 [µs]", "value": cycle.p99_ns / 1e3,
               "budget": "≤ 1000", "met": cycle.p99_ns <= CYCLE_BUDGET_NS && child.cycle_missed == 0}),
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
    md.push_str(&format!(
        "\nLB-MPC cycle of lbmpc's MpcLoop (lbmpc_closed, N = 10; γ_k into Γ_k → request → answer → QP with the \
         offsets), {n_cycles} cycles of which the first {} fill Γ_k and are not counted, deadline 5 ms ({} missed):\n\n\
         | LB-MPC cycle | p50 µs | p99 µs | p99.9 µs | max µs |\n|---|---|---|---|---|\n\
         | DNN in dnn_inference (child process, iceoryx2) | {:.1} | {:.1} | {:.1} | {:.1} |\n\
         | DNN in process (baseline, same run) | {:.1} | {:.1} | {:.1} | {:.1} |\n\
         | ratio iceoryx2 / in process (p99) | | {} | | |\n\
         | ratio to the thesis' 31 ms (p99) | | {} | | |\n",
        SEQUENCE - 1,
        child.cycle_missed,
        cycle.p50_ns / 1e3,
        cycle.p99_ns / 1e3,
        cycle.p999_ns / 1e3,
        cycle.max_ns / 1e3,
        local_cycle.p50_ns / 1e3,
        local_cycle.p99_ns / 1e3,
        local_cycle.p999_ns / 1e3,
        local_cycle.max_ns / 1e3,
        cycle_ratio.map_or("–".into(), |x| format!("{x:.2}")),
        thesis_ratio.map_or("–".into(), |x| format!("{x:.4}")),
    ));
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
        "ratios": [
            {"ratio": "etna/candle", "p50": r},
            {"ratio": "lbmpc cycle iceoryx2/in-process", "p99": cycle_ratio},
            {"ratio": "lbmpc cycle iceoryx2/thesis 31 ms", "p99": thesis_ratio},
        ],
        "round_trip": rt,
        "round_trip_missed": late,
        "lbmpc_cycle": cycle,
        "lbmpc_cycle_in_process": local_cycle,
        "lbmpc_cycle_missed": child.cycle_missed,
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
    finish("dnn_bench", args.mode.json, run(&args))
}
