//! The request to stop the graph: set by SIGINT/SIGTERM/SIGHUP handlers
//! (signal-hook) or by a caller, polled by the supervisor.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// Shared flag holding the number of the last stop signal (0 = none).
#[derive(Debug, Clone, Default)]
pub struct StopSignal(Arc<AtomicUsize>);

impl StopSignal {
    /// A flag nothing has raised yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Routes SIGINT, SIGTERM and SIGHUP of this process into the flag (their
    /// default action, terminating etna-deploy without stopping the
    /// children, is replaced).
    pub fn install_handlers(&self) -> std::io::Result<()> {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        for sig in [SIGINT, SIGTERM, SIGHUP] {
            signal_hook::flag::register_usize(sig, Arc::clone(&self.0), sig as usize)?;
        }
        Ok(())
    }

    /// Requests a stop as if `signal` had arrived.
    pub fn raise(&self, signal: i32) {
        self.0.store(signal.max(1) as usize, Ordering::SeqCst);
    }

    /// The signal that requested the stop, if any.
    pub fn raised(&self) -> Option<i32> {
        match self.0.load(Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }

    /// Takes the pending request (so a second one can be told apart).
    pub fn take(&self) -> Option<i32> {
        match self.0.swap(0, Ordering::SeqCst) {
            0 => None,
            s => Some(s as i32),
        }
    }
}
