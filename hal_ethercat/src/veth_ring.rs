//! A ring of emulated drives on a veth pair, for tests and benchmarks of
//! the raw-socket path: a network namespace with one end of the pair, in
//! which `ethercat_emulator` answers as the bus file's drives, and the
//! other end in this namespace for the adapter. Everything is removed on
//! drop, also when a test fails; namespaces of earlier runs that were
//! killed before their drop ran are removed at the next start.
//!
//! It needs root (network namespaces, veth, raw sockets) and `ip`
//! (iproute2); [`VethRing::new`] says why it cannot be made otherwise,
//! which a test reports as its reason to skip.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

pub use etna_netns::ip;

/// Namespaces of earlier runs of this test that were killed before their
/// `Drop` ran (named by the pid of their test process, now gone).
fn remove_stale_namespaces() {
    let Ok(out) = Command::new("ip").args(["netns", "list"]).output() else {
        return;
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let name = line.split_whitespace().next().unwrap_or("");
        if let Some(pid) = name.strip_prefix("etna_ecat_") {
            if !Path::new("/proc").join(pid).exists() {
                let _ = ip(&["netns", "del", name]);
            }
        }
    }
}

/// The namespace, the veth pair and the emulator in it; all removed on
/// drop, also when the test fails.
pub struct VethRing {
    netns: String,
    /// The interface of the adapter (this namespace's end of the pair).
    pub adapter_end: String,
    emulator: Child,
    stdin: ChildStdin,
    lines: Receiver<String>,
}

impl VethRing {
    /// The ring, its emulator at SCHED_FIFO 50 where chrt can grant it;
    /// `Err` (the reason to skip) where the machine cannot make one.
    pub fn new(emulator_bin: &Path, bus_file: &Path) -> Result<Self, String> {
        Self::with_priority(emulator_bin, bus_file, 50)
    }

    /// As [`VethRing::new`], the emulator at SCHED_FIFO `priority` (above
    /// the adapter's, as drives that answer within microseconds are).
    pub fn with_priority(
        emulator_bin: &Path,
        bus_file: &Path,
        priority: u8,
    ) -> Result<Self, String> {
        let priority = priority.to_string();
        remove_stale_namespaces();
        let id = std::process::id();
        let netns = format!("etna_ecat_{id}");
        let adapter_end = format!("ecat{id}m");
        let emulator_end = format!("ecat{id}s");
        // Fails without root (network namespaces, veth) or without iproute2.
        ip(&["netns", "add", &netns])?;
        let up = || -> Result<(), String> {
            ip(&[
                "link",
                "add",
                &adapter_end,
                "type",
                "veth",
                "peer",
                "name",
                &emulator_end,
            ])?;
            ip(&["link", "set", &emulator_end, "netns", &netns])?;
            ip(&["link", "set", &adapter_end, "up"])?;
            ip(&["-n", &netns, "link", "set", &emulator_end, "up"])
        };
        if let Err(e) = up() {
            let _ = ip(&["link", "del", &adapter_end]);
            let _ = ip(&["netns", "del", &netns]);
            return Err(e);
        }
        // The emulator stands in for drives that answer within
        // microseconds: SCHED_FIFO where chrt can grant it.
        let fifo = Command::new("chrt")
            .args(["-f", &priority, "true"])
            .status()
            .is_ok_and(|s| s.success());
        let mut cmd = Command::new("ip");
        cmd.args(["netns", "exec", &netns]);
        if fifo {
            cmd.args(["chrt", "-f", &priority]);
        }
        let mut emulator = cmd
            .arg(emulator_bin)
            .arg("--interface")
            .arg(&emulator_end)
            .arg("--bus")
            .arg(bus_file)
            .args(["--idle-s", "20"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start the emulator: {e}"))?;
        let stdin = emulator.stdin.take().unwrap();
        let stdout = emulator.stdout.take().unwrap();
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let ring = VethRing {
            netns,
            adapter_end,
            emulator,
            stdin,
            lines,
        };
        ring.wait_for("ready")?;
        Ok(ring)
    }

    /// Waits (bounded, 10 s) for an emulator line containing `what`.
    pub fn wait_for(&self, what: &str) -> Result<String, String> {
        let end = Instant::now() + Duration::from_secs(10);
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) if l.contains(what) => return Ok(l),
                Ok(_) => {}
                Err(e) => return Err(format!("emulator: no `{what}` line: {e}")),
            }
        }
    }

    /// Sends a fault-injection command to the emulator and waits until it
    /// was applied (see `ethercat_emulator`).
    pub fn inject(&mut self, command: &str) {
        writeln!(self.stdin, "{command}").unwrap();
        self.wait_for("applied").unwrap();
    }
}

impl Drop for VethRing {
    fn drop(&mut self) {
        let _ = self.emulator.kill();
        let _ = self.emulator.wait();
        // Deleting the namespace deletes its veth end, and with it the pair.
        let _ = ip(&["netns", "del", &self.netns]);
        let _ = ip(&["link", "del", &self.adapter_end]);
    }
}
