//! NnClient over real iceoryx2 (a prefix of its own per test): no server, a
//! server that never answers, and one that answers.

use etna_contracts::{NnRequest, NnResponse, Sample, SourceId};
use etna_learning::{create_nn_node_with, open_nn_service, NnClient, NnNode, INPUTS, OUTPUTS};
use etna_runtime::ipc_files::PrefixFiles;
use iceoryx2::prelude::*;
use std::time::Duration;

fn test_config(test: &str) -> (Config, PrefixFiles) {
    set_log_level_from_env_or(LogLevel::Error);
    let mut config = etna_runtime::ipc::ipc_config().unwrap();
    let prefix = format!("etna_nn_client_{}_{test}_", std::process::id());
    config.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
    (config, PrefixFiles::new(prefix))
}

fn node(config: &Config, name: &str) -> NnNode {
    create_nn_node_with(name, config).unwrap()
}

#[test]
fn without_a_server_the_client_answers_none_at_once() {
    let (config, _cleanup) = test_config("absent");
    let mut client = NnClient::with_node(node(&config, "client"), SourceId::Lbmpc).unwrap();
    // Counted absent, not late: it did not wait out the deadline for a
    // server that does not exist (how long it took is no test's business).
    assert!(client
        .request(1, 0, &[0.0; INPUTS], Duration::from_secs(5))
        .is_none());
    let c = client.counters();
    assert_eq!((c.requests, c.absent, c.late, c.answered), (1, 1, 0, 0));
}

#[test]
fn a_server_that_does_not_answer_is_waited_for_until_the_deadline_and_counted_late() {
    let (config, _cleanup) = test_config("late");
    let server_node = node(&config, "silent");
    let _silent = open_nn_service(&server_node)
        .unwrap()
        .server_builder()
        .create()
        .unwrap();
    let mut client = NnClient::with_node(node(&config, "client"), SourceId::Lbmpc).unwrap();
    let deadline = Duration::from_millis(30);
    // Each request is counted late (waited for, unanswered by its
    // deadline), none absent; the time it waits is `dnn_bench`'s to measure.
    for round in 1..=3 {
        assert!(client.request(round, 0, &[0.0; INPUTS], deadline).is_none());
        let c = client.counters();
        assert_eq!((c.requests, c.late, c.absent), (round, round, 0));
    }
}

#[test]
fn an_answer_comes_back_with_its_request_and_a_late_one_is_not_mistaken_for_the_next() {
    let (config, _cleanup) = test_config("answer");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let server_stop = stop.clone();
    let server_config = config.clone();
    // The client asks only once the server's ports exist: without a server
    // it answers `None` at once, by design.
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    // Answers with features[0] in every output; request 2 only after 60 ms.
    let server = std::thread::spawn(move || {
        let n = node(&server_config, "echo");
        let s = open_nn_service(&n)
            .unwrap()
            .server_builder()
            .create()
            .unwrap();
        let notifier =
            etna_learning::open_nn_event(&n, etna_contracts::services::NN_RESPONSE_EVENT)
                .unwrap()
                .notifier_builder()
                .create()
                .unwrap();
        ready_tx.send(()).unwrap();
        while !server_stop.load(std::sync::atomic::Ordering::Relaxed) {
            while let Some(active) = s.receive().unwrap() {
                let request: &NnRequest = active.payload();
                if request.header.tick == 2 {
                    std::thread::sleep(Duration::from_millis(60));
                }
                let mut r = NnResponse::zeroed();
                r.n_outputs = OUTPUTS as u32;
                r.generation = 7;
                r.output = [request.features[0]; OUTPUTS];
                active
                    .loan_uninit()
                    .unwrap()
                    .write_payload(r)
                    .send()
                    .unwrap();
                notifier.notify().unwrap();
            }
            std::thread::sleep(Duration::from_micros(200));
        }
    });
    ready_rx
        .recv_timeout(Duration::from_secs(10))
        .expect("the echo server starts within 10 s");
    let mut client = NnClient::with_node(node(&config, "client"), SourceId::Lbmpc).unwrap();
    let deadline = Duration::from_secs(5);
    let mut gamma = [0.0f32; INPUTS];
    gamma[0] = 1.5;
    let a = client.request(1, 10, &gamma, deadline).expect("answered");
    assert_eq!(a.output, [1.5; OUTPUTS]);
    assert_eq!(a.generation, 7);
    gamma[0] = 2.5;
    assert!(client
        .request(2, 20, &gamma, Duration::from_millis(20))
        .is_none());
    gamma[0] = 3.5;
    let b = client.request(3, 30, &gamma, deadline).expect("answered");
    assert_eq!(b.output, [3.5; OUTPUTS]);
    let c = client.counters();
    assert_eq!((c.requests, c.answered, c.late), (3, 2, 1));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    server.join().unwrap();
}
