//! Distributed clocks of an emulated ESC (ETG.1000.4 §9.1, registers
//! 0x0900–0x09A7): a 64-bit local clock per SubDevice that starts at its
//! own power-up and runs at its own rate, receive times latched at every
//! port by a write to 0x0900, the system time (local time + offset 0x0920)
//! and the SYNC0 cycle (0x09A0) once cyclic operation is activated
//! (0x0981).
//!
//! - **Drift**: a [`LocalClock`] runs `drift_ppb` fast (negative: slow)
//!   against the emulator's time, as a crystal off by that much does; two
//!   clocks left alone drift apart by the difference of their drifts.
//! - **Time control loop**: a write of the system time (0x0910; the
//!   MainDevice's FRMW hands the reference clock's time to every other
//!   SubDevice) is compared with the ESC's own system time when the frame
//!   passes it. The written time plus the transmission delay (0x0928) is
//!   the reference's time at that instant; the difference
//!   `d = written + delay − own` is recorded (0x092C) and slewed away at
//!   most [`SLEW_PPB`], never past it (a bounded slew, as `adjtime` does:
//!   stable whatever the interval between writes). A clock so written
//!   every cycle stays within its drift over one cycle of the reference;
//!   the MainDevice steers the reference itself the same way, by writing
//!   its own time to the reference's 0x0910. A write of the speed counter
//!   start (0x0930) resets the loop: nothing is left to slew.
//!
//! A real ESC filters the difference and changes its clock's speed
//! (ESC-specific, ETG.1000.4 leaves it open); the emulator's loop is this
//! simpler one, with the same behaviour seen from the bus: written clocks
//! converge, unwritten ones drift.

use super::esc::{reg, EscMemory};

/// Forwarding delay of one SubDevice and its cable, ns.
pub const HOP_NS: u64 = 500;

/// Fastest slew of the time control loop, parts per billion: 1 µs per ms.
pub const SLEW_PPB: i64 = 1_000_000;

const PPB: i128 = 1_000_000_000;

/// One SubDevice's local clock: emulator time in, local time out.
///
/// Piecewise linear: from an anchor (emulator time, local time) it runs at
/// `1 + drift_ppb · 10⁻⁹` and slews the pending difference at
/// [`SLEW_PPB`] until it is gone; every change of rate or of the pending
/// difference moves the anchor to that moment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LocalClock {
    /// Emulator time of the anchor, ns.
    at: u64,
    /// Local time at the anchor, ns.
    local: u64,
    /// Rate error, ppb.
    drift_ppb: i64,
    /// Difference still to slew, ns (positive: the clock goes faster).
    pending: i64,
}

impl LocalClock {
    /// A clock powered up at emulator time `start_ns` (local time 0 then),
    /// running `drift_ppb` fast.
    pub fn new(start_ns: u64, drift_ppb: i64) -> Self {
        Self {
            at: start_ns,
            local: 0,
            drift_ppb,
            pending: 0,
        }
    }

    /// The rate error, ppb.
    pub fn drift_ppb(&self) -> i64 {
        self.drift_ppb
    }

    /// What is slewed of the pending difference `dt` ns after the anchor.
    fn slewed(&self, dt: i128) -> i128 {
        if dt <= 0 {
            return 0;
        }
        let most = dt * i128::from(SLEW_PPB) / PPB;
        i128::from(self.pending).clamp(-most, most)
    }

    /// Local time at emulator time `now_ns` (before the anchor, the
    /// clock's rate is extrapolated back and nothing is slewed).
    pub fn time(&self, now_ns: u64) -> u64 {
        let dt = i128::from(now_ns) - i128::from(self.at);
        let natural = dt + dt * i128::from(self.drift_ppb) / PPB;
        let t = i128::from(self.local) + natural + self.slewed(dt);
        t.clamp(0, i128::from(u64::MAX)) as u64
    }

    /// Moves the anchor to `now_ns`, keeping the clock's time.
    fn anchor(&mut self, now_ns: u64) {
        let dt = i128::from(now_ns) - i128::from(self.at);
        if dt <= 0 {
            return;
        }
        let slewed = self.slewed(dt);
        self.local = self.time(now_ns);
        self.pending -= slewed as i64;
        self.at = now_ns;
    }

    /// From `now_ns` on, runs `drift_ppb` fast.
    pub fn set_drift(&mut self, now_ns: u64, drift_ppb: i64) {
        self.anchor(now_ns);
        self.drift_ppb = drift_ppb;
    }

    /// From `now_ns` on, slews `by_ns` (replacing what was still pending:
    /// the newest difference is the one to remove).
    pub fn slew(&mut self, now_ns: u64, by_ns: i64) {
        self.anchor(now_ns);
        self.pending = by_ns;
    }
}

/// The latch of a write to 0x0900 in a line of `n` SubDevices, at
/// SubDevice `i`'s local time `local_ns` as the frame reaches it: port 0
/// then and, unless it is the last, port 1 when the frame comes back from
/// the rest of the line, `2 (n − 1 − i)` hops later.
pub fn latch(mem: &mut EscMemory, local_ns: u64, i: usize, n: usize) {
    let (i, n) = (i as u64, n as u64);
    mem.set_u32(reg::DC_PORT0_TIME, local_ns as u32);
    let t1 = if i + 1 < n {
        (local_ns + 2 * (n - 1 - i) * HOP_NS) as u32
    } else {
        0
    };
    mem.set_u32(reg::DC_PORT0_TIME + 4, t1);
    mem.set_u32(reg::DC_PORT0_TIME + 8, 0);
    mem.set_u32(reg::DC_PORT0_TIME + 12, 0);
    mem.set_u64(reg::DC_RECEIVE_TIME, local_ns);
}

/// The system time a SubDevice reports at local time `local_ns`.
pub fn system_time(mem: &EscMemory, local_ns: u64) -> u64 {
    local_ns.wrapping_add(mem.u64(reg::DC_SYSTEM_TIME_OFFSET))
}

/// SYNC0 cycle, ns, when cyclic operation and SYNC0 are active.
pub fn sync0_cycle_ns(mem: &EscMemory) -> Option<u64> {
    let active = mem.byte(reg::DC_ACTIVATION) & 0x03 == 0x03;
    let cycle = mem.u32(reg::DC_SYNC0_CYCLE);
    (active && cycle > 0).then_some(u64::from(cycle))
}

/// The time control loop's input: a system time `written` (the low 32
/// bits only if `len` is 4) arriving at local time `local_ns`. Returns
/// `d = written + delay − own` (ns, positive: the clock is behind) and
/// records |d| with its sign in bit 31, set where the own time is ahead
/// (ETG.1000.4 Table 62, 0x092C).
pub fn difference(mem: &mut EscMemory, written: u64, len: usize, local_ns: u64) -> i64 {
    let own = system_time(mem, local_ns);
    let arrived = written.wrapping_add(u64::from(mem.u32(reg::DC_SYSTEM_TIME_DELAY)));
    let d = if len == 4 {
        i64::from((arrived as u32).wrapping_sub(own as u32) as i32)
    } else {
        arrived.wrapping_sub(own) as i64
    };
    let mag = d.unsigned_abs().min(0x7FFF_FFFF) as u32;
    let v = if d < 0 { mag | 0x8000_0000 } else { mag };
    mem.set_u32(reg::DC_SYSTEM_TIME_DIFFERENCE, v);
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_latch_sees_the_frame_go_out_and_come_back() {
        let n = 8;
        let mut times = vec![];
        for i in 0..n {
            let mut m = EscMemory::new();
            latch(&mut m, 1_000_000, i, n);
            times.push((m.u32(0x0900), m.u32(0x0904)));
            assert_eq!(m.u64(reg::DC_RECEIVE_TIME), u64::from(m.u32(0x0900)));
        }
        // The loop time through port 1 shrinks by two hops per SubDevice.
        for i in 0..n - 2 {
            let a = times[i].1 - times[i].0;
            let b = times[i + 1].1 - times[i + 1].0;
            assert_eq!(a - b, 2 * HOP_NS as u32);
        }
        assert_eq!(times[n - 1].1, 0, "the last one's port 1 is open");
    }

    #[test]
    fn system_time_is_local_time_plus_offset_and_sync0_needs_activation() {
        let mut m = EscMemory::new();
        m.set_u64(reg::DC_SYSTEM_TIME_OFFSET, 5_000);
        assert_eq!(system_time(&m, 1_000), 6_000);
        assert_eq!(difference(&mut m, 5_900, 8, 1_000), -100);
        assert_eq!(m.u32(reg::DC_SYSTEM_TIME_DIFFERENCE), 0x8000_0000 | 100);
        // The transmission delay is the reference's time on the way here.
        m.set_u32(reg::DC_SYSTEM_TIME_DELAY, 300);
        assert_eq!(difference(&mut m, 5_900, 8, 1_000), 200);
        assert_eq!(m.u32(reg::DC_SYSTEM_TIME_DIFFERENCE), 200);
        // 32-bit DC: the low words only.
        assert_eq!(difference(&mut m, (7 << 32) | 5_900, 4, 1_000), 200);
        m.set_u32(reg::DC_SYNC0_CYCLE, 1_000_000);
        assert_eq!(sync0_cycle_ns(&m), None);
        m.set_byte(reg::DC_ACTIVATION, 0x03);
        assert_eq!(sync0_cycle_ns(&m), Some(1_000_000));
    }

    #[test]
    fn a_clock_drifts_at_its_rate_and_slews_a_difference_away_at_a_bounded_rate() {
        // 50 ppm fast: 50 µs per second more than the emulator's time.
        let mut c = LocalClock::new(1_000, 50_000);
        assert_eq!(c.time(1_000), 0);
        assert_eq!(c.time(1_000_001_000), 1_000_050_000);
        // Slewing 3 µs takes 3 ms at 1 µs/ms, and then stops.
        let t0 = 2_000_000_000;
        let before = c.time(t0);
        c.slew(t0, 3_000);
        let natural = |dt: u64| dt + dt / 20_000;
        assert_eq!(c.time(t0 + 1_000_000), before + natural(1_000_000) + 1_000);
        assert_eq!(c.time(t0 + 3_000_000), before + natural(3_000_000) + 3_000);
        assert_eq!(c.time(t0 + 9_000_000), before + natural(9_000_000) + 3_000);
        // A newer difference replaces what is still pending, backwards too.
        c.slew(t0 + 9_000_000, -500);
        assert_eq!(
            c.time(t0 + 10_000_000),
            before + natural(10_000_000) + 3_000 - 500
        );
        // A change of drift keeps the time.
        let t = c.time(t0 + 20_000_000);
        c.set_drift(t0 + 20_000_000, -10_000);
        assert_eq!(c.time(t0 + 20_000_000), t);
        assert_eq!(c.time(t0 + 1_020_000_000), t + 1_000_000_000 - 10_000);
    }
}
