//! The HAL host: runs the HAL node as the graph's clock master. In lockstep
//! it waits for the participants' hellos, then steps tick k once every
//! participant due at k − 1 has acknowledged it ([`crate::lockstep`]); in
//! realtime it releases every tick at an absolute time and times the
//! commands that answer it.

use crate::bus::{Bus, Outbox, Stamp, Topic, TopicSet};
use crate::cli::CommonArgs;
use crate::clock::{monotonic_ns, sleep_until_ns, ClockMode};
use crate::ipc::{self, Visibility};
use crate::lockstep::{names, Participants};
use crate::node::{Node, StepContext};
use crate::operator_reset::ResetIntake;
use crate::process::{wait_event, Exit, HostedPorts, ProcessSetup, WAIT_SLICE};
use etna_contracts::services::{HAL_TICK_EVENT, LOCKSTEP_ACK, LOCKSTEP_ACK_EVENT};
use etna_contracts::{LockstepAck, TICK_NS};

/// Options of the HAL host beyond [`CommonArgs`].
#[derive(Debug, Clone)]
pub struct HalOptions {
    /// Ticks to run (duration × 1000).
    pub ticks: u64,
    /// Lockstep: number of participants that must announce themselves before tick 0.
    pub participants: usize,
    /// Lockstep: seconds to wait for the participants to announce themselves.
    pub startup_timeout_s: f64,
}

/// End-to-end latency of one HAL cycle (realtime): from the stamp of the state
/// the HAL published to the publication of the last RTC command computed from
/// it, as seen at the next release, when the HAL applies the commands.
///
/// `None` when a command the HAL has seen before did not answer that state in
/// time (it missed the cycle), or when no command came at all. The HAL does not
/// wake up to watch the commands arrive: an earlier version polled every 20 µs
/// at FIFO 80 and thereby preempted the very RTC loops it was timing (p50 296
/// µs), and a timed wait on the event overshot to the kernel tick (4 ms). The
/// commands' own publication stamps (CLOCK_MONOTONIC, shared by all processes)
/// give the same instant without disturbing the loops; the shared-memory hop
/// after publication is the one-way half of `perf/` IPC (a), about 1.5 µs.
fn commands_latency(bus: &Bus, commands: TopicSet, state_stamp_ns: u64) -> Option<u64> {
    let mut latest: Option<u64> = None;
    for topic in commands.iter() {
        let Some(header) = bus.header(topic) else {
            continue;
        };
        if header.input_stamp_ns != state_stamp_ns {
            return None;
        }
        let published = header.stamp_ns.saturating_sub(state_stamp_ns);
        latest = Some(latest.map_or(published, |l| l.max(published)));
    }
    latest
}

/// Runs the HAL node as the clock master until its duration, a signal or a stall.
pub fn run_hal(node: &mut dyn Node, args: &CommonArgs, opts: &HalOptions) -> Exit {
    match run_hal_inner(node, args, opts) {
        Ok(exit) => exit,
        Err(e) => Exit::Failed(e),
    }
}

fn run_hal_inner(
    node: &mut dyn Node,
    args: &CommonArgs,
    opts: &HalOptions,
) -> Result<Exit, String> {
    let process = ProcessSetup::new(node.name(), args)?;
    let mut c = HostedPorts::new(node, TopicSet::EMPTY, process.rt, args.clock)?;
    let tick_notifier = ipc::notifier(&c.node, HAL_TICK_EVENT)?;
    let ack_listener = ipc::listener(&c.node, LOCKSTEP_ACK_EVENT)?;
    let ack_sub = ipc::subscriber::<LockstepAck>(&c.node, LOCKSTEP_ACK)?;
    let mut participants = Participants::default();
    let mut bus = Bus::default();
    let mut out = Outbox::default();
    let stall_ns = (args.stall_timeout_s * 1e9) as u64;
    let command_topics = TopicSet::of(&[Topic::steering_cmd, Topic::wheel_cmd, Topic::arm_cmd]);

    if args.clock == ClockMode::Lockstep {
        let deadline = monotonic_ns() + (opts.startup_timeout_s * 1e9) as u64;
        loop {
            participants.absorb(&ack_sub);
            if participants.len() >= opts.participants {
                break;
            }
            if process.shutdown.requested() {
                return Ok(Exit::Clean);
            }
            if monotonic_ns() > deadline {
                return Err(format!(
                    "lockstep: {} of {} participants announced themselves within {} s ({})",
                    participants.len(),
                    opts.participants,
                    opts.startup_timeout_s,
                    participants.names()
                ));
            }
            wait_event(&ack_listener, WAIT_SLICE);
        }
        eprintln!(
            "hal: lockstep with {} participants: {}",
            participants.len(),
            participants.names()
        );
    }

    let mut resets = match args.clock {
        ClockMode::Realtime => Some(ResetIntake::new(&c.node)?),
        ClockMode::Lockstep => None,
    };
    let start = monotonic_ns();
    let mut exit = Exit::Clean;
    let mut previous_state_stamp: Option<u64> = None;
    for tick in 0..=opts.ticks {
        if process.shutdown.requested() {
            break;
        }
        let release = start + tick * TICK_NS;
        let (ctx, lateness) = match args.clock {
            ClockMode::Lockstep => {
                if tick > 0 {
                    let mut last_progress = monotonic_ns();
                    let mut missing = participants.missing(tick - 1);
                    while !missing.is_empty() {
                        if process.shutdown.requested() {
                            break;
                        }
                        wait_event(&ack_listener, WAIT_SLICE);
                        let before = missing.len();
                        participants.absorb(&ack_sub);
                        missing = participants.missing(tick - 1);
                        if missing.len() < before {
                            last_progress = monotonic_ns();
                        } else if monotonic_ns() - last_progress > stall_ns {
                            exit = Exit::Failed(format!(
                                "lockstep: tick {} not completed by {} within {:.0} s",
                                tick - 1,
                                names(&missing),
                                args.stall_timeout_s
                            ));
                            break;
                        }
                    }
                    if exit != Exit::Clean || process.shutdown.requested() {
                        break;
                    }
                }
                c.inputs.drain(&mut bus, Visibility::Lockstep(tick));
                (
                    StepContext {
                        tick,
                        now_ns: tick * TICK_NS,
                        clock: ClockMode::Lockstep,
                    },
                    None,
                )
            }
            ClockMode::Realtime => {
                if let Some(intake) = resets.as_mut() {
                    if intake.take() {
                        // Between two ticks: the hardware's reset may take
                        // bus cycles of its own (drives enabled again); the
                        // ticks it overran follow at once, as after any overrun.
                        match node.reset_faults() {
                            Ok(what) => {
                                eprintln!("{}: operator reset at tick {tick}: {what}", node.name())
                            }
                            Err(why) => eprintln!(
                                "{}: operator reset at tick {tick} refused: {why}",
                                node.name()
                            ),
                        }
                    }
                }
                sleep_until_ns(release);
                let wake = monotonic_ns();
                c.inputs.drain(&mut bus, Visibility::Newest);
                if let Some(previous) = previous_state_stamp {
                    if let Some(latency) = commands_latency(&bus, command_topics, previous) {
                        c.stats.e2e.record(latency);
                    }
                }
                (
                    StepContext {
                        tick,
                        now_ns: wake,
                        clock: ClockMode::Realtime,
                    },
                    Some(wake - release),
                )
            }
        };
        let t0 = monotonic_ns();
        node.step(&ctx, &bus, &mut out);
        let compute = monotonic_ns() - t0;
        let stamp = match args.clock {
            ClockMode::Lockstep => Stamp {
                input_stamp_ns: 0,
                ..Stamp::lockstep(tick, c.source, &bus)
            },
            ClockMode::Realtime => Stamp {
                tick,
                stamp_ns: monotonic_ns(),
                input_stamp_ns: 0,
                source: c.source,
                extra_flags: 0,
            },
        };
        c.publish_step(&mut out, &stamp)?;
        let _ = tick_notifier.notify();
        c.stats.record_cycle(lateness, compute, TICK_NS);
        previous_state_stamp = Some(stamp.stamp_ns);

        c.maybe_publish_diag(node, tick, false);
        if node.finished() {
            break;
        }
    }
    if args.clock == ClockMode::Lockstep && exit == Exit::Clean && !process.shutdown.requested() {
        // Let the participants finish the final tick so its outputs are recorded.
        let deadline = monotonic_ns() + 2_000_000_000;
        while !participants.missing(opts.ticks).is_empty() && monotonic_ns() < deadline {
            wait_event(&ack_listener, WAIT_SLICE);
            participants.absorb(&ack_sub);
        }
    }
    if let Some(ignored) = resets.as_ref().map(ResetIntake::ignored).filter(|&n| n > 0) {
        eprintln!(
            "{}: reset samples ignored (invalid, or not from etna-deploy): {ignored}",
            node.name()
        );
    }
    let ctx = StepContext {
        tick: opts.ticks + 1,
        now_ns: monotonic_ns(),
        clock: args.clock,
    };
    node.safe_outputs(&ctx, &bus, &mut out);
    out.clear();
    c.maybe_publish_diag(node, opts.ticks, true);
    Ok(exit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::{ArmCmd, Sample, SteeringCmd, WheelCmd};

    fn answered<T: Sample>(input_stamp_ns: u64, stamp_ns: u64) -> Option<T> {
        let mut s = T::zeroed();
        s.header_mut().input_stamp_ns = input_stamp_ns;
        s.header_mut().stamp_ns = stamp_ns;
        Some(s)
    }

    const COMMANDS: [Topic; 3] = [Topic::steering_cmd, Topic::wheel_cmd, Topic::arm_cmd];

    #[test]
    fn the_cycle_latency_is_the_last_command_published_from_that_state() {
        let bus = Bus {
            steering_cmd: answered::<SteeringCmd>(1_000, 1_080),
            wheel_cmd: answered::<WheelCmd>(1_000, 1_250),
            arm_cmd: answered::<ArmCmd>(1_000, 1_170),
            ..Default::default()
        };
        assert_eq!(
            commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000),
            Some(250)
        );
    }

    #[test]
    fn a_command_from_an_older_state_means_the_cycle_was_missed() {
        let bus = Bus {
            steering_cmd: answered::<SteeringCmd>(1_000, 1_080),
            wheel_cmd: answered::<WheelCmd>(0, 300),
            ..Default::default()
        };
        assert_eq!(commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000), None);
    }

    #[test]
    fn commands_never_seen_are_not_waited_for() {
        let mut bus = Bus::default();
        assert_eq!(commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000), None);
        bus.steering_cmd = answered::<SteeringCmd>(1_000, 1_040);
        assert_eq!(
            commands_latency(&bus, TopicSet::of(&COMMANDS), 1_000),
            Some(40)
        );
    }
}
