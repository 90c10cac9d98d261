//! `etna-deploy set …` sends a one-shot command on a service that keeps no
//! history: with nobody subscribed it is lost, which must be an error (exit
//! 2) rather than a silent success; with a subscriber it is delivered.

use etna_contracts::services::HAL_RESET;
use etna_contracts::{ArmModeCmd, HalResetCmd, LbmpcModeCmd};
use etna_deploy::set_command::{self, ArmModeName, LbmpcModeName};
use etna_runtime::ipc;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

/// An iceoryx2 prefix of this test alone; its files are removed on drop
/// (also when an assertion unwinds), after the test's nodes are gone.
struct Prefix(String);

impl Prefix {
    fn new(test: &str) -> Self {
        Self(format!("etna_set_test_{}_{test}_", std::process::id()))
    }

    /// Files carrying the prefix (shared memory, service and node records).
    fn files(&self) -> Vec<PathBuf> {
        let mut found = Vec::new();
        let mut dirs = vec![PathBuf::from("/dev/shm"), PathBuf::from("/tmp/iceoryx2")];
        while let Some(dir) = dirs.pop() {
            let Ok(entries) = std::fs::read_dir(&dir) else {
                continue;
            };
            for e in entries.flatten() {
                let path = e.path();
                if e.file_name().to_string_lossy().starts_with(&self.0) {
                    found.push(path);
                } else if path.is_dir() && !dir.starts_with("/dev/shm") {
                    dirs.push(path);
                }
            }
        }
        found
    }
}

impl Drop for Prefix {
    fn drop(&mut self) {
        for p in self.files() {
            let _ = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
        }
    }
}

#[test]
fn a_command_nobody_subscribes_to_is_an_error_naming_service_and_prefix() {
    let prefix = Prefix::new("nobody");
    {
        let node = ipc::create_node_with_prefix("etna_deploy_set", &prefix.0).unwrap();
        let e = set_command::send_hal_reset(&node).unwrap_err();
        assert!(
            e.contains("no subscriber on `etna/hal/reset`") && e.contains(&prefix.0),
            "{e}"
        );
        assert!(e.contains("is the graph running"), "{e}");
        let e = set_command::send_lbmpc_mode(&node, LbmpcModeName::Mpc).unwrap_err();
        assert!(e.contains("`etna/obc/lbmpc_mode`"), "{e}");
        let e = set_command::send_arm_mode(&node, ArmModeName::Gtc).unwrap_err();
        assert!(e.contains("`etna/obc/arm_mode`"), "{e}");
    }
    drop(prefix);
}

#[test]
fn a_command_with_a_subscriber_reaches_it() {
    let prefix = Prefix::new("listener");
    {
        let graph = ipc::create_node_with_prefix("hal_sim", &prefix.0).unwrap();
        let reset = ipc::subscriber::<HalResetCmd>(&graph, HAL_RESET).unwrap();
        let lbmpc = ipc::subscriber::<LbmpcModeCmd>(&graph, "etna/obc/lbmpc_mode").unwrap();
        let arm = ipc::subscriber::<ArmModeCmd>(&graph, "etna/obc/arm_mode").unwrap();
        // The sender stays for its linger: the samples are taken meanwhile
        // (they go with its publisher).
        let name = prefix.0.clone();
        let sender = std::thread::spawn(move || {
            let node = ipc::create_node_with_prefix("etna_deploy_set", &name).unwrap();
            [
                set_command::send_hal_reset(&node),
                set_command::send_lbmpc_mode(&node, LbmpcModeName::Closed),
                set_command::send_arm_mode(&node, ArmModeName::Hold),
            ]
        });
        let deadline = Instant::now() + Duration::from_secs(10);
        let (mut got_reset, mut got_lbmpc, mut got_arm) = (false, None, None);
        while !(got_reset && got_lbmpc.is_some() && got_arm.is_some()) && Instant::now() < deadline
        {
            got_reset |= reset.receive().unwrap().is_some();
            if let Some(s) = lbmpc.receive().unwrap() {
                got_lbmpc = Some(s.payload().mode);
            }
            if let Some(s) = arm.receive().unwrap() {
                got_arm = Some(s.payload().mode);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        assert_eq!(sender.join().unwrap(), [Ok(1), Ok(1), Ok(1)]);
        assert!(got_reset, "no reset received");
        assert_eq!(got_lbmpc, Some(LbmpcModeName::Closed.code()));
        assert_eq!(got_arm, Some(ArmModeName::Hold.code()));
    }
    drop(prefix);
}

#[test]
fn set_hal_reset_without_a_graph_exits_2() {
    let prefix = Prefix::new("cli");
    let out = Command::new(env!("CARGO_BIN_EXE_etna-deploy"))
        .args(["set", "hal-reset"])
        .env(ipc::PREFIX_ENV, &prefix.0)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("etna-deploy set hal-reset: no subscriber on `etna/hal/reset`")
            && stderr.contains(&prefix.0),
        "{stderr}"
    );
    drop(prefix);
}
