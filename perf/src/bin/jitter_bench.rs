//! Cyclic jitter: etna's 1 kHz executor (the runtime's realtime HAL shell
//! `etna_runtime::run_hal`, absolute `clock_nanosleep` releases, its
//! `LoopStats` wake-up lateness, event notification and diagnostics each
//! cycle) driving an empty node, against `cyclictest` with the same
//! SCHED_FIFO priority, CPU, interval and total duration.
//!
//! ```text
//! jitter_bench [--json] [--smoke] [--quick] [--duration S] [--rounds R] [--cpu N] [--priority P]
//! ```
//! The two alternate in R rounds (`etna_perf::jitter_rounds`: cyclictest
//! right before and right after every executor round, each round divided
//! by the mean of its two neighbours, the budget reading the median round).
//! The executor's numbers come from its own final diagnostics sample
//! (`etna/diag/perf_executor`), exactly what a graph process reports.
//!
//! This is the brief's "RTC loop wake-up lateness within 1.5 × cyclictest"
//! for the loop that sleeps on a timer, as cyclictest does: the HAL's
//! executor, which releases the 1 kHz cycle. The RTC loops themselves wake
//! on the HAL's tick; their lateness runs from the state's stamp and is
//! judged end to end (`e2e_bench`, report.md; docs/architecture.md).

use clap::Parser;
use etna_contracts::SourceId;
use etna_perf::bench_line::emit;
use etna_perf::iox_files;
use etna_perf::jitter_rounds::{self, RoundArgs, Spec};
use etna_runtime::bus::{Bus, Outbox, TopicSet};
use etna_runtime::{ipc, Node, Side, StepContext};

#[derive(Parser, Debug)]
#[command(
    about = "1 kHz wake-up lateness: etna's executor beside cyclictest",
    after_help = "Executor time in all: 60 s in 6 rounds (full), 10 s in 2 (--quick), 1 s in 1 (--smoke)."
)]
struct Args {
    #[command(flatten)]
    mode: etna_perf::bench_mode::BenchMode,
    #[command(flatten)]
    rounds: RoundArgs,
}

/// A node that does nothing: the executor's own overhead and wake-up only.
struct IdleNode {
    ticks: u64,
}

impl Node for IdleNode {
    fn name(&self) -> &'static str {
        "perf_executor"
    }
    fn source(&self) -> SourceId {
        SourceId::Hal
    }
    fn side(&self) -> Side {
        Side::Hal
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::EMPTY
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::EMPTY
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn step(&mut self, _ctx: &StepContext, _bus: &Bus, _out: &mut Outbox) {
        self.ticks += 1;
    }
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    let (at, rounds, chunk_s) = args.rounds.plan(&args.mode);
    let prefix = iox_files::unique_prefix("jitter");
    std::env::set_var(ipc::PREFIX_ENV, &prefix);
    let result = jitter_rounds::alternate(&at, rounds, chunk_s, |s| {
        jitter_rounds::run_round(&at, "perf_executor", s, |_| Ok(IdleNode { ticks: 0 }))
    });
    iox_files::remove_prefixed(&prefix);
    let r = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("jitter_bench: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let spec = Spec {
        bench: "jitter",
        title: "Cyclic jitter at 1 kHz: etna executor vs cyclictest",
        row: "etna executor (run_hal, idle node)",
        budget: "1 kHz loop (the HAL's timer) lateness p99 etna/cyclictest",
        smoke: args.mode.smoke,
    };
    let v = jitter_rounds::report(&at, &spec, &r);
    emit(&v, args.mode.json);
    std::process::ExitCode::SUCCESS
}
