//! dnn_inference in process over real iceoryx2 (a prefix of its own):
//! answers, hot reload on a file change and on a command, and a refused file
//! that keeps the running network.

use etna_contracts::services::NN_RELOAD;
use etna_contracts::{NnReloadCmd, Sample, SourceId};
use etna_dnn_inference::{DnnCounters, DnnInferenceConfig, Server};
use etna_learning::{write_weights, Network, NetworkParameters, NnClient, INPUTS};
use etna_runtime::ipc_files::PrefixFiles;
use iceoryx2::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

fn test_config(test: &str) -> (Config, PrefixFiles) {
    set_log_level_from_env_or(LogLevel::Error);
    let mut config = etna_runtime::ipc::ipc_config().unwrap();
    let prefix = format!("etna_dnn_{}_{test}_", std::process::id());
    config.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
    (config, PrefixFiles::new(prefix))
}

fn ipc_node(config: &Config, name: &str) -> etna_runtime::ipc::IpcNode {
    NodeBuilder::new()
        .name(&NodeName::new(name).unwrap())
        .config(config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .unwrap()
}

/// The server in a thread of its own until dropped; its counters mirrored.
struct RunningServer {
    stop: Arc<AtomicBool>,
    counters: Arc<Mutex<DnnCounters>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RunningServer {
    fn start(config: &Config, weights: &Path) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let counters = Arc::new(Mutex::new(DnnCounters::default()));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (c, s, cs) = (config.clone(), stop.clone(), counters.clone());
        let dnn = DnnInferenceConfig {
            weights: weights.to_path_buf(),
            poll_interval_s: 0.02,
        };
        let thread = std::thread::spawn(move || {
            let nn = etna_learning::create_nn_node_with("dnn_inference", &c).unwrap();
            let node = ipc_node(&c, "dnn_inference");
            let mut server = Server::new(nn, &node, &dnn).unwrap();
            ready_tx.send(()).unwrap();
            while !s.load(Ordering::Relaxed) {
                server.serve(Duration::from_millis(5)).unwrap();
                *cs.lock().unwrap() = server.counters();
            }
        });
        ready_rx
            .recv_timeout(Duration::from_secs(10))
            .expect("server started");
        Self {
            stop,
            counters,
            thread: Some(thread),
        }
    }

    fn counters(&self) -> DnnCounters {
        *self.counters.lock().unwrap()
    }
}

impl Drop for RunningServer {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn parameters(seed: u64) -> NetworkParameters {
    let mut p = NetworkParameters::seeded(seed);
    p.target_std.iter_mut().for_each(|s| *s = 0.05);
    p
}

fn write(p: &NetworkParameters, path: &Path) {
    write_weights(p, &BTreeMap::new(), path).unwrap();
}

fn gamma() -> [f32; INPUTS] {
    std::array::from_fn(|i| ((i * 37 % 101) as f32 / 50.0) - 1.0)
}

const DEADLINE: Duration = Duration::from_secs(2);

/// Asks until `accept` holds for an answer, for at most 20 s.
fn ask_until(
    client: &mut NnClient,
    accept: impl Fn(&etna_learning::NnAnswer) -> bool,
) -> etna_learning::NnAnswer {
    let t0 = Instant::now();
    let mut tick = 0;
    loop {
        tick += 1;
        if let Some(a) = client.request(tick, 0, &gamma(), DEADLINE) {
            if accept(&a) {
                return a;
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "condition never met"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn until(what: &str, cond: impl Fn() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "{what} never happened"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn weights_path(dir: &tempfile::TempDir) -> PathBuf {
    dir.path().join("weights.safetensors")
}

#[test]
fn a_request_is_answered_with_the_networks_forward_pass() {
    let (config, _cleanup) = test_config("answer");
    let dir = tempfile::tempdir().unwrap();
    let (path, p) = (weights_path(&dir), parameters(1));
    write(&p, &path);
    let server = RunningServer::start(&config, &path);
    let nn = etna_learning::create_nn_node_with("lbmpc", &config).unwrap();
    let mut client = NnClient::with_node(nn, SourceId::Lbmpc).unwrap();
    let a = client.request(5, 0, &gamma(), DEADLINE).expect("answered");
    assert_eq!(a.output, Network::new(&p).unwrap().predict(&gamma()));
    assert_eq!(a.generation, 1);
    // A request the server refuses (NaN) comes back refused, at once.
    let mut bad = gamma();
    bad[7] = f32::NAN;
    assert!(client.request(6, 0, &bad, DEADLINE).is_none());
    assert_eq!(client.counters().refused, 1);
    until("the refusal counted", || {
        server.counters().refused_requests == 1
    });
    assert_eq!(server.counters().answered, 1);
}

#[test]
fn new_weights_are_swapped_in_and_a_bad_file_keeps_the_running_network() {
    let (config, _cleanup) = test_config("reload");
    let dir = tempfile::tempdir().unwrap();
    let path = weights_path(&dir);
    let (first, second) = (parameters(1), parameters(2));
    write(&first, &path);
    let server = RunningServer::start(&config, &path);
    let nn = etna_learning::create_nn_node_with("lbmpc", &config).unwrap();
    let mut client = NnClient::with_node(nn, SourceId::Lbmpc).unwrap();
    let answer_1 = Network::new(&first).unwrap().predict(&gamma());
    let answer_2 = Network::new(&second).unwrap().predict(&gamma());
    assert_ne!(answer_1, answer_2);
    assert_eq!(ask_until(&mut client, |_| true).output, answer_1);

    // A new file (written atomically, as etna-train does) is swapped in.
    write(&second, &path);
    let a = ask_until(&mut client, |a| a.generation == 2);
    assert_eq!(a.output, answer_2);
    until("the reload counted", || server.counters().reloads == 1);

    // A file with a NaN, one with a wrong shape: refused, generation 2 serves on.
    let mut nan = second.clone();
    nan.lstm_weight_hh[3] = f32::NAN;
    let bytes = etna_learning::weights_bytes(&first, &BTreeMap::new()).unwrap();
    let text = String::from_utf8_lossy(&bytes).replace("\"dense1.bias\"", "\"dense9.bias\"");
    std::fs::write(&path, text.as_bytes()).unwrap();
    until("the misnamed file refused", || {
        server.counters().refused_weights == 1
    });
    // NaN cannot be written through write_weights (it validates): by hand.
    let nan_bytes = {
        let mut ok = second.clone();
        ok.lstm_weight_hh[3] = 123.0;
        let b = etna_learning::weights_bytes(&ok, &BTreeMap::new()).unwrap();
        let needle = 123.0f32.to_le_bytes();
        let at = b.windows(4).position(|w| w == needle).unwrap();
        let mut b = b;
        b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        b
    };
    std::fs::write(&path, nan_bytes).unwrap();
    until("the NaN file refused", || {
        server.counters().refused_weights == 2
    });
    let a = client
        .request(100, 0, &gamma(), DEADLINE)
        .expect("answered");
    assert_eq!((a.generation, a.output), (2, answer_2));

    // A reload command loads the file as it is now (valid again).
    write(&first, &path);
    // Settle the file-change reload first, so the command is what counts next.
    let a = ask_until(&mut client, |a| a.generation == 3);
    assert_eq!(a.output, answer_1);
    let node = ipc_node(&config, "operator");
    let publisher = etna_runtime::ipc::publisher::<NnReloadCmd>(&node, NN_RELOAD).unwrap();
    let mut cmd = NnReloadCmd::zeroed();
    cmd.header.seq = 1;
    etna_runtime::ipc::send(&publisher, cmd).unwrap();
    let a = ask_until(&mut client, |a| a.generation == 4);
    assert_eq!(a.output, answer_1);
    until("the command reload counted", || {
        server.counters().generation == 4
    });
    let c = server.counters();
    assert_eq!((c.reloads, c.refused_weights), (3, 2));
}

#[test]
fn a_bad_file_at_start_is_refused_with_its_reason() {
    let (config, _cleanup) = test_config("start");
    let dir = tempfile::tempdir().unwrap();
    let path = weights_path(&dir);
    std::fs::write(&path, b"not safetensors").unwrap();
    let nn = etna_learning::create_nn_node_with("dnn_inference", &config).unwrap();
    let node = ipc_node(&config, "dnn_inference");
    let dnn = DnnInferenceConfig {
        weights: path.clone(),
        poll_interval_s: 0.5,
    };
    let e = Server::new(nn, &node, &dnn).err().expect("refused");
    assert!(
        e.contains("weights.safetensors") && e.contains("not a safetensors file"),
        "{e}"
    );
}

#[test]
fn the_scenario_names_the_weights_relative_to_itself() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("s.toml");
    let text = format!(
        "{}\n[dnn_inference]\nweights = \"nets/w.safetensors\"\n",
        etna_scenario::DEFAULT_SCENARIO
    );
    std::fs::write(&scenario, &text).unwrap();
    let s = etna_scenario::Scenario::load(&scenario).unwrap();
    let c = DnnInferenceConfig::from_scenario(&s).unwrap();
    assert_eq!(c.weights, dir.path().join("nets/w.safetensors"));
    assert_eq!(c.poll_interval_s, 0.5);

    std::fs::write(
        &scenario,
        format!("{}\n[dnn_inference]\n", etna_scenario::DEFAULT_SCENARIO),
    )
    .unwrap();
    let e = DnnInferenceConfig::from_scenario(&etna_scenario::Scenario::load(&scenario).unwrap())
        .unwrap_err();
    assert!(e.contains("s.toml") && e.contains("weights"), "{e}");

    // Without its own key it serves the file the in-process runner loads.
    std::fs::write(
        &scenario,
        format!(
            "{}
[controller.lbmpc]
weights = \"lb/w.safetensors\"\n",
            etna_scenario::DEFAULT_SCENARIO
        ),
    )
    .unwrap();
    let c = DnnInferenceConfig::from_scenario(&etna_scenario::Scenario::load(&scenario).unwrap())
        .unwrap();
    assert_eq!(c.weights, dir.path().join("lb/w.safetensors"));
}
