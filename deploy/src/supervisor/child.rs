//! One supervised child process. Each child leads its own process group, so
//! a terminal's Ctrl-C reaches only etna-deploy (which then stops the graph
//! in order), and stopping a child also stops anything it forked.

use super::report::ExitKind;
use nix::errno::Errno;
use nix::sys::signal::{killpg, Signal};
use nix::unistd::Pid;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How long a SIGKILLed child may take to be reaped before we give up
/// waiting (a process in uninterruptible sleep cannot die sooner).
const REAP_AFTER_SIGKILL: Duration = Duration::from_secs(2);
/// Poll interval of the bounded waits.
const WAIT_STEP: Duration = Duration::from_millis(10);

/// What the launch needs to know about one start of a process.
#[derive(Debug, Clone)]
pub(crate) struct Launch<'a> {
    pub binary: &'a Path,
    pub args: &'a [String],
    pub log: &'a Path,
    /// Truncate the log (first start) or append (restart).
    pub truncate_log: bool,
    pub env: &'a [(&'a str, String)],
    pub header: String,
}

/// A started child; killed (with its process group) when dropped unreaped,
/// so no child outlives a panicking supervisor or test.
#[derive(Debug)]
pub(crate) struct Supervised {
    child: Option<Child>,
    pub pid: i32,
    pub started: Instant,
    ended: Option<Instant>,
    pub log: PathBuf,
}

/// How a stop request ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum StopResult {
    /// It had already exited before it was signalled.
    AlreadyExited(ExitKind),
    /// It exited after SIGTERM.
    Terminated(ExitKind),
    /// It ignored SIGTERM for the stop timeout and was killed.
    Killed(ExitKind),
    /// Not reaped even after SIGKILL.
    Unreaped,
}

fn exit_kind(status: ExitStatus) -> ExitKind {
    match (status.code(), status.signal()) {
        (Some(code), _) => ExitKind::Code(code),
        (None, Some(sig)) => ExitKind::Signal(sig),
        (None, None) => ExitKind::Code(-1),
    }
}

fn open_log(path: &Path, truncate: bool) -> std::io::Result<File> {
    OpenOptions::new()
        .create(true)
        .write(true)
        .append(!truncate)
        .truncate(truncate)
        .open(path)
}

impl Supervised {
    /// Starts the process in a new process group with stdout and stderr
    /// going to its log.
    pub(crate) fn spawn(launch: &Launch) -> std::io::Result<Self> {
        let mut out = open_log(launch.log, launch.truncate_log)?;
        writeln!(out, "{}", launch.header)?;
        let err = out.try_clone()?;
        let mut command = Command::new(launch.binary);
        command
            .args(launch.args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0);
        for (k, v) in launch.env {
            command.env(k, v);
        }
        let child = command.spawn()?;
        Ok(Self {
            pid: child.id() as i32,
            child: Some(child),
            started: Instant::now(),
            ended: None,
            log: launch.log.to_path_buf(),
        })
    }

    /// Time from the start to the exit (or to now, while it runs).
    pub(crate) fn runtime(&self) -> Duration {
        self.ended.unwrap_or_else(Instant::now) - self.started
    }

    /// Reaps the child if it has exited; then kills whatever it left in its
    /// process group.
    pub(crate) fn try_reap(&mut self) -> Option<ExitKind> {
        let child = self.child.as_mut()?;
        match child.try_wait() {
            Ok(Some(status)) => {
                self.child = None;
                self.ended = Some(Instant::now());
                self.kill_group_leftovers();
                Some(exit_kind(status))
            }
            Ok(None) => None,
            Err(_) => None,
        }
    }

    fn kill_group_leftovers(&self) {
        // The group id stays reserved while any member lives, so this cannot
        // hit an unrelated process group.
        let _ = killpg(Pid::from_raw(self.pid), Signal::SIGKILL);
    }

    fn signal(&self, signal: Signal) -> Result<(), Errno> {
        killpg(Pid::from_raw(self.pid), signal)
    }

    fn wait_until(
        &mut self,
        deadline: Instant,
        mut abort: impl FnMut() -> bool,
    ) -> Option<ExitKind> {
        loop {
            if let Some(exit) = self.try_reap() {
                return Some(exit);
            }
            if Instant::now() >= deadline || abort() {
                return None;
            }
            std::thread::sleep(WAIT_STEP);
        }
    }

    /// SIGTERM to the process group, wait up to `timeout` (cut short when
    /// `hurry()` turns true, e.g. on a second Ctrl-C), then SIGKILL.
    pub(crate) fn stop(&mut self, timeout: Duration, hurry: impl FnMut() -> bool) -> StopResult {
        if let Some(exit) = self.try_reap() {
            return StopResult::AlreadyExited(exit);
        }
        let _ = self.signal(Signal::SIGTERM);
        if let Some(exit) = self.wait_until(Instant::now() + timeout, hurry) {
            return StopResult::Terminated(exit);
        }
        let _ = self.signal(Signal::SIGKILL);
        match self.wait_until(Instant::now() + REAP_AFTER_SIGKILL, || false) {
            Some(exit) => StopResult::Killed(exit),
            None => StopResult::Unreaped,
        }
    }
}

impl Drop for Supervised {
    fn drop(&mut self) {
        if self.child.is_some() {
            let _ = self.signal(Signal::SIGKILL);
            let _ = self.wait_until(Instant::now() + REAP_AFTER_SIGKILL, || false);
        }
    }
}
