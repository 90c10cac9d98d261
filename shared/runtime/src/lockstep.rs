//! The lockstep tick rules, once for every runner.
//!
//! - The HAL steps tick k once every participant due at k − 1 has completed
//!   it ([`Participants`]); a participant with period p is due at the ticks
//!   that are multiples of p ([`is_due`], [`next_due_tick`]).
//! - A participant announces itself with a hello before tick 0 and then
//!   acknowledges every tick it completed ([`Acknowledger`]).
//! - What a step at tick k sees: HAL samples of tick k, node samples of
//!   ticks < k (`Visibility::Lockstep` in [`crate::ipc`]; the in-process
//!   runner applies the same rule by delivering node outputs after the tick).
//!
//! The process hosts ([`crate::node_host`], [`crate::hal_host`]), the
//! recorder and the in-process runner ([`crate::in_process`]) all use this module.

use crate::ipc::{self, IpcNode, IpcNotifier, Pub, Sub};
use etna_contracts::samples::diag::HELLO;
use etna_contracts::services::{LOCKSTEP_ACK, LOCKSTEP_ACK_EVENT};
use etna_contracts::{flags, LockstepAck, Sample, SourceId};

/// A participant that has not stepped yet repeats its hello this often,
/// because the HAL may subscribe after it.
pub const HELLO_REPEAT_NS: u64 = 100_000_000;

/// `true` if a node with `period` steps at `tick` (phase 0).
pub fn is_due(tick: u64, period: u64) -> bool {
    period <= 1 || tick.is_multiple_of(period)
}

/// The tick a participant with `period` steps next, after completing `last`
/// (`None`: it has not stepped yet, so tick 0).
pub fn next_due_tick(last: Option<u64>, period: u64) -> u64 {
    let period = period.max(1);
    match last {
        None => 0,
        Some(t) => (t / period + 1) * period,
    }
}

/// The acknowledgement of `completed_tick` (or [`HELLO`]) by `participant`.
pub fn ack_sample(participant: SourceId, period: u64, completed_tick: u64) -> LockstepAck {
    let mut a = LockstepAck::zeroed();
    a.header.flags = flags::VALID | flags::LOCKSTEP;
    a.header.tick = if completed_tick == HELLO {
        0
    } else {
        completed_tick
    };
    a.header.source_id = participant as u32;
    a.participant = participant as u32;
    a.period_ticks = period.min(u64::from(u32::MAX)) as u32;
    a.completed_tick = completed_tick;
    a
}

/// A participant's side of the handshake: hello before tick 0, then one
/// acknowledgement per completed tick, each followed by the ack event that
/// wakes the HAL.
pub struct Acknowledger {
    participant: SourceId,
    period: u64,
    ack: Pub<LockstepAck>,
    event: IpcNotifier,
    hello_sent_ns: Option<u64>,
    started: bool,
}

impl Acknowledger {
    /// Opens the ack service and event on `node` for `participant` stepping
    /// every `period` ticks.
    pub fn new(node: &IpcNode, participant: SourceId, period: u64) -> Result<Self, String> {
        Ok(Self {
            participant,
            period: period.max(1),
            ack: ipc::publisher::<LockstepAck>(node, LOCKSTEP_ACK)?,
            event: ipc::notifier(node, LOCKSTEP_ACK_EVENT)?,
            hello_sent_ns: None,
            started: false,
        })
    }

    /// Before the first acknowledged tick: sends the hello if it was not sent
    /// within [`HELLO_REPEAT_NS`] of `now_ns`.
    pub fn hello_if_due(&mut self, now_ns: u64) -> Result<(), String> {
        if self.started
            || self
                .hello_sent_ns
                .is_some_and(|t| now_ns.saturating_sub(t) <= HELLO_REPEAT_NS)
        {
            return Ok(());
        }
        self.hello_sent_ns = Some(now_ns);
        self.send(HELLO)
    }

    /// Acknowledges that everything due at `tick` is published.
    pub fn completed(&mut self, tick: u64) -> Result<(), String> {
        self.started = true;
        self.send(tick)
    }

    fn send(&self, tick: u64) -> Result<(), String> {
        ipc::send(&self.ack, ack_sample(self.participant, self.period, tick))?;
        let _ = self.event.notify();
        Ok(())
    }
}

/// Progress of the lockstep participants, known to the HAL.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Participants {
    ids: Vec<u32>,
    periods: Vec<u64>,
    completed: Vec<Option<u64>>,
}

impl Participants {
    /// Takes one acknowledgement (hello or completed tick) into account;
    /// invalid ones are ignored.
    pub fn absorb_one(&mut self, a: &LockstepAck) {
        if a.validate().is_err() {
            return;
        }
        let idx = match self.ids.iter().position(|&id| id == a.participant) {
            Some(i) => i,
            None => {
                self.ids.push(a.participant);
                self.periods.push(u64::from(a.period_ticks.max(1)));
                self.completed.push(None);
                self.ids.len() - 1
            }
        };
        if a.completed_tick != HELLO {
            self.completed[idx] = Some(a.completed_tick);
        }
    }

    /// Takes every queued acknowledgement into account.
    pub fn absorb(&mut self, sub: &Sub<LockstepAck>) {
        while let Ok(Some(s)) = sub.receive() {
            self.absorb_one(s.payload());
        }
    }

    /// Number of participants that announced themselves.
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// `true` before the first hello.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Participants due at `tick` that have not completed it.
    pub fn missing(&self, tick: u64) -> Vec<u32> {
        self.ids
            .iter()
            .zip(&self.periods)
            .zip(&self.completed)
            .filter(|((_, &p), &done)| is_due(tick, p) && done.is_none_or(|d| d < tick))
            .map(|((&id, _), _)| id)
            .collect()
    }

    /// The announced participants' process names.
    pub fn names(&self) -> String {
        names(&self.ids)
    }
}

/// Process names of participant ids, comma separated.
pub fn names(ids: &[u32]) -> String {
    ids.iter()
        .map(|&id| {
            SourceId::from_u32(id)
                .map(|s| s.process_name().to_string())
                .unwrap_or(id.to_string())
        })
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_participant_is_due_at_the_multiples_of_its_period() {
        assert_eq!(next_due_tick(None, 10), 0);
        assert_eq!(next_due_tick(Some(0), 10), 10);
        assert_eq!(next_due_tick(Some(10), 10), 20);
        assert_eq!(next_due_tick(Some(3), 1), 4);
        assert!(is_due(20, 10) && !is_due(21, 10) && is_due(21, 1));
    }

    #[test]
    fn the_hal_waits_for_every_due_participant() {
        let mut p = Participants::default();
        p.absorb_one(&ack_sample(SourceId::WheelTorqueInterface, 1, HELLO));
        p.absorb_one(&ack_sample(SourceId::Planner, 10, HELLO));
        assert_eq!(p.len(), 2);
        assert_eq!(p.missing(0).len(), 2);
        p.absorb_one(&ack_sample(SourceId::WheelTorqueInterface, 1, 0));
        assert_eq!(p.missing(0), vec![SourceId::Planner as u32]);
        p.absorb_one(&ack_sample(SourceId::Planner, 10, 0));
        p.absorb_one(&ack_sample(SourceId::WheelTorqueInterface, 1, 1));
        // The planner is not due at tick 1.
        assert!(p.missing(1).is_empty());
        assert_eq!(p.missing(2), vec![SourceId::WheelTorqueInterface as u32]);
        assert_eq!(p.names(), "wheel_torque_interface, planner");
    }
}
