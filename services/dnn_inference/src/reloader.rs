//! The loader thread: watches the weights file and loads it on a change or
//! on request, so that reading and validating a file never delays a request.

use etna_learning::Network;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

/// What identifies a version of the file: modification time and size.
pub(crate) type FileStamp = (SystemTime, u64);

/// The stamp of `path` now, `None` if it cannot be read.
pub(crate) fn stamp(path: &Path) -> Option<FileStamp> {
    let m = std::fs::metadata(path).ok()?;
    Some((m.modified().ok()?, m.len()))
}

/// The result of one load.
pub(crate) enum LoadOutcome {
    /// A valid file, as a network ready to serve.
    Loaded(Network),
    /// A refused file: why (names the file, the tensor and the fault).
    Refused(String),
}

/// Handle of the loader thread; dropping it stops the thread.
pub(crate) struct Reloader {
    commands: Option<Sender<()>>,
    outcomes: Receiver<LoadOutcome>,
    thread: Option<JoinHandle<()>>,
}

impl Reloader {
    /// Watches `path` every `poll`; `loaded` is the stamp of the version
    /// already serving. A change is loaded once the stamp held for one poll.
    pub fn start(path: PathBuf, poll: Duration, loaded: Option<FileStamp>) -> Result<Self, String> {
        let (command_tx, command_rx) = mpsc::channel::<()>();
        let (outcome_tx, outcome_rx) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("dnn-reloader".into())
            .spawn(move || watch(&path, poll, loaded, &command_rx, &outcome_tx))
            .map_err(|e| format!("cannot start the weights loader thread: {e}"))?;
        Ok(Self {
            commands: Some(command_tx),
            outcomes: outcome_rx,
            thread: Some(thread),
        })
    }

    /// Loads the file now, changed or not.
    pub fn reload_now(&self) {
        if let Some(c) = &self.commands {
            let _ = c.send(());
        }
    }

    /// A finished load, if any (never blocks).
    pub fn try_take(&self) -> Option<LoadOutcome> {
        self.outcomes.try_recv().ok()
    }
}

impl Drop for Reloader {
    fn drop(&mut self) {
        self.commands = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn load(path: &Path) -> LoadOutcome {
    match etna_learning::load_weights(path) {
        Ok(n) => LoadOutcome::Loaded(n),
        Err(e) => LoadOutcome::Refused(e.to_string()),
    }
}

fn watch(
    path: &Path,
    poll: Duration,
    mut loaded: Option<FileStamp>,
    commands: &Receiver<()>,
    outcomes: &Sender<LoadOutcome>,
) {
    let mut candidate: Option<FileStamp> = None;
    loop {
        match commands.recv_timeout(poll) {
            Ok(()) => {
                loaded = stamp(path);
                candidate = None;
                if outcomes.send(load(path)).is_err() {
                    return;
                }
                continue;
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return,
        }
        let now = stamp(path);
        if now.is_none() || now == loaded {
            candidate = None;
            continue;
        }
        if candidate == now {
            loaded = now;
            candidate = None;
            if outcomes.send(load(path)).is_err() {
                return;
            }
        } else {
            candidate = now;
        }
    }
}
