//! Graceful shutdown on SIGINT/SIGTERM: the loop finishes its cycle, sends
//! safe outputs and exits 0.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Set once SIGINT or SIGTERM arrived.
#[derive(Debug, Clone)]
pub struct ShutdownFlag(Arc<AtomicBool>);

impl ShutdownFlag {
    /// Registers SIGINT and SIGTERM handlers that set the flag.
    pub fn install() -> std::io::Result<Self> {
        let flag = Arc::new(AtomicBool::new(false));
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(signal, Arc::clone(&flag))?;
        }
        Ok(Self(flag))
    }

    /// A flag no signal sets (in-process runs, tests).
    pub fn never() -> Self {
        Self(Arc::new(AtomicBool::new(false)))
    }

    /// `true` once a stop was requested.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Requests a stop from inside the process.
    pub fn request(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}
