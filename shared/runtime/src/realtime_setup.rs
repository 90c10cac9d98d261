//! Best-effort real-time setup: SCHED_FIFO priority, CPU affinity, mlockall,
//! and a zero CPU wake-up latency request (PM QoS) for real-time processes.
//! What was granted is printed in one line and reported in the diagnostics.

use nix::sched::{sched_setaffinity, CpuSet};
use nix::sys::mman::{mlockall, MlockAllFlags};
use nix::unistd::Pid;
use std::io::Write;
use std::sync::OnceLock;

/// What a process asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtRequest {
    /// SCHED_FIFO priority 1–99, or None for SCHED_OTHER.
    pub priority: Option<u8>,
    /// CPU to pin to.
    pub cpu: Option<usize>,
    /// Lock all current and future memory (avoids page faults in the cycle).
    pub mlock: bool,
}

/// What the operating system granted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtGranted {
    /// SCHED_FIFO priority granted, if any.
    pub fifo_priority: Option<u8>,
    /// CPU pinned to, if any.
    pub cpu: Option<usize>,
    /// mlockall succeeded.
    pub mlocked: bool,
    /// The zero wake-up latency request (`/dev/cpu_dma_latency`) is held.
    pub wake_latency_held: bool,
}

/// The PM QoS device: while a process keeps it open with 0 written, no CPU
/// enters an idle state whose exit latency exceeds 0 µs.
const CPU_DMA_LATENCY: &str = "/dev/cpu_dma_latency";

/// The open request; the kernel drops it when the process exits.
static WAKE_LATENCY_REQUEST: OnceLock<std::fs::File> = OnceLock::new();

/// Asks the kernel to keep every CPU out of deep idle states, as cyclictest
/// does by default: waking from a halted (virtual) CPU costs tens of µs
/// before the thread runs, which made the executor's lateness p50 about
/// twice cyclictest's on the 2-core VM. Held for the process' lifetime
/// (the machine's, not only this process': a benchmark holds it for all the
/// paths it compares).
pub fn hold_zero_wake_latency() -> Result<(), String> {
    if WAKE_LATENCY_REQUEST.get().is_some() {
        return Ok(());
    }
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .open(CPU_DMA_LATENCY)
        .map_err(|e| format!("{CPU_DMA_LATENCY} refused ({e})"))?;
    file.write_all(&0i32.to_ne_bytes())
        .map_err(|e| format!("{CPU_DMA_LATENCY} write refused ({e})"))?;
    let _ = WAKE_LATENCY_REQUEST.set(file);
    Ok(())
}

/// Puts the calling thread in the background (SCHED_BATCH at the lowest
/// priority): housekeeping of a process whose other threads are realtime
/// or must not wait for it. A thread inherits its creator's policy, and
/// one at the same SCHED_FIFO priority and CPU would not be preempted by
/// them at all.
pub fn move_current_thread_to_background() -> Result<(), String> {
    use thread_priority::{
        set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy,
        ThreadPriority, ThreadSchedulePolicy,
    };
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Min,
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Batch),
    )
    .map_err(|e| format!("SCHED_BATCH refused ({e:?})"))
}

/// Applies `request` to the calling thread/process as far as permitted and
/// prints one line saying what was granted.
pub fn apply(process: &str, request: &RtRequest) -> RtGranted {
    let mut granted = RtGranted::default();
    let mut notes = Vec::new();

    if let Some(cpu) = request.cpu {
        let mut set = CpuSet::new();
        match set
            .set(cpu)
            .and_then(|_| sched_setaffinity(Pid::from_raw(0), &set))
        {
            Ok(()) => granted.cpu = Some(cpu),
            Err(e) => notes.push(format!("cpu {cpu} refused ({e})")),
        }
    }
    if let Some(prio) = request.priority {
        use thread_priority::{
            set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy,
            ThreadPriority, ThreadSchedulePolicy,
        };
        let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
        let result = ThreadPriority::from_posix(thread_priority::ScheduleParams {
            sched_priority: i32::from(prio.clamp(1, 99)),
        });
        match set_thread_priority_and_policy(thread_native_id(), result, policy) {
            Ok(()) => granted.fifo_priority = Some(prio),
            Err(e) => notes.push(format!("SCHED_FIFO {prio} refused ({e:?})")),
        }
    }
    if granted.fifo_priority.is_some() {
        match hold_zero_wake_latency() {
            Ok(()) => granted.wake_latency_held = true,
            Err(e) => notes.push(e),
        }
    }
    if request.mlock {
        match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
            Ok(()) => granted.mlocked = true,
            Err(e) => notes.push(format!("mlockall refused ({e})")),
        }
    }
    let sched = match granted.fifo_priority {
        Some(p) => format!("SCHED_FIFO {p}"),
        None => "SCHED_OTHER".to_string(),
    };
    let cpu = granted
        .cpu
        .map(|c| format!("cpu {c}"))
        .unwrap_or_else(|| "any cpu".into());
    let mlock = if granted.mlocked {
        "memory locked"
    } else {
        "memory not locked"
    };
    let refused = if notes.is_empty() {
        String::new()
    } else {
        format!("; {}", notes.join("; "))
    };
    let wake = if granted.wake_latency_held {
        ", cpu wake-up latency 0"
    } else {
        ""
    };
    eprintln!("{process}: real-time setup: {sched}, {cpu}, {mlock}{wake}{refused}");
    granted
}
