//! The recorder's discovery of the graph's diagnostics services
//! (`etna/diag/<process>`), on a thread of its own in the background:
//! listing the domain's services took 7–34 ms on the 2-core VM, and on the
//! recording loop it held every sample back that long once a second (the
//! whole p99 of the run report's publish → record latency).

use etna_contracts::services::DIAG_PREFIX;
use iceoryx2::config::Config;
use iceoryx2::prelude::*;
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How many new names can wait for the recording loop (a graph has a few
/// dozen processes; a name that does not fit is offered again next time).
const QUEUE: usize = 64;

/// Every diagnostics service of the domain of `config`, by name.
pub fn diag_services(config: &Config) -> Vec<String> {
    let mut names = Vec::new();
    let _ = <ipc::Service as iceoryx2::prelude::Service>::list(config, |s| {
        let name = s.static_details.name().to_string();
        if name.starts_with(DIAG_PREFIX) {
            names.push(name);
        }
        CallbackProgression::Continue
    });
    names
}

/// A background thread listing the diagnostics services every `period`,
/// handing each name it has not handed before to [`DiagDiscovery::next`].
pub struct DiagDiscovery {
    names: Receiver<String>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl DiagDiscovery {
    /// Starts the thread on the domain of `config`.
    pub fn spawn(config: Config, period: Duration) -> Result<Self, String> {
        let (tx, names) = sync_channel(QUEUE);
        let stop = Arc::new(AtomicBool::new(false));
        let stopped = stop.clone();
        let thread = std::thread::Builder::new()
            .name("diag_discovery".into())
            .spawn(move || {
                if let Err(e) = etna_runtime::realtime_setup::move_current_thread_to_background() {
                    eprintln!(
                        "recorder: diagnostics discovery runs at the recorder's priority: {e}"
                    );
                }
                let mut handed = BTreeSet::new();
                while !stopped.load(Ordering::Relaxed) {
                    for name in diag_services(&config) {
                        if handed.contains(&name) {
                            continue;
                        }
                        match tx.try_send(name.clone()) {
                            Ok(()) => {
                                handed.insert(name);
                            }
                            Err(TrySendError::Full(_)) => break,
                            Err(TrySendError::Disconnected(_)) => return,
                        }
                    }
                    // Bounded: the stop flag is looked at every 50 ms.
                    let next = Instant::now() + period;
                    while !stopped.load(Ordering::Relaxed) && Instant::now() < next {
                        std::thread::sleep(Duration::from_millis(50).min(period));
                    }
                }
            })
            .map_err(|e| format!("cannot start the diagnostics discovery thread: {e}"))?;
        Ok(Self {
            names,
            stop,
            thread: Some(thread),
        })
    }

    /// A service found since the last call, if any (does not block).
    pub fn next(&self) -> Option<String> {
        self.names.try_recv().ok()
    }
}

impl Drop for DiagDiscovery {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
