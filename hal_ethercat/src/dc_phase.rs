//! The bus's SYNC0 locked to the HAL's cycle: where in the SYNC0 cycle the
//! cyclic frame passes the DC reference clock, and the time the MainDevice
//! writes to the reference's system time (0x0910) so that the frames pass
//! it `[bus] sync0_shift_us` after SYNC0, cycle after cycle.
//!
//! ethercrab's `tx_rx_dc` hands the reference clock's time to every other
//! SubDevice (FRMW of 0x0910) and returns, in its `CycleInfo`, where in the
//! SYNC0 cycle the frame passed the reference (`cycle_start_offset`);
//! ethercrab means the MainDevice to sleep `next_cycle_wait` after it, so
//! that the next frame goes out at SYNC0 + `sync0_shift`. Here the HAL's
//! tick on CLOCK_MONOTONIC is the graph's clock and decides when a cycle
//! runs, so the bus's clock is moved to the tick instead of the tick to the
//! bus: the reference clock follows the MainDevice's (ETG.1020's "reference
//! clock adjusted to the master clock", the mode ethercrab's reset sets the
//! SubDevices' control loops up for), and the frames pass it at the shift.
//!
//! - **Acquiring**, the first [`ACQUIRE`] cycles: the offset from the
//!   MainDevice's clock to the reference's (`dc − sent`, which includes
//!   the frame's way there) and the phase the frames pass at. Their
//!   medians give the offset `Δ` that puts the median frame at the target
//!   phase, moving SYNC0 without crossing it.
//! - **Locked**: every cycle the MainDevice writes `sent + Δ` to the
//!   reference's 0x0910; its time control loop slews towards it, as the
//!   other SubDevices' slew towards the reference's time, and SYNC0 keeps
//!   its place against the HAL's ticks whatever the reference's crystal
//!   does. `Δ` starts at the offset the acquisition found and ramps to the
//!   chosen one at [`RAMP_PPM`] of the cycle per cycle, slow enough for
//!   every clock's control loop to follow (the drives see their SYNC0
//!   period off by that much meanwhile: at most 2 s at 1 kHz for half a
//!   cycle). Once there, `Δ` follows the phase error slowly (1/[`FOLLOW`]
//!   of it per cycle, at most an eighth of a cycle's worth), which takes
//!   out what is left: the frames' way to the reference, the control
//!   loop's lag.
//!
//! The HAL's wake-up lateness moves each frame against the target: the
//! phase error of one cycle is that cycle's lateness less the typical one.

/// Cycles over which the offset is chosen.
pub const ACQUIRE: usize = 64;
/// The offset follows 1/FOLLOW of the phase error per cycle.
pub const FOLLOW: i64 = 64;
/// How fast the offset ramps to the chosen one: parts per million of the
/// cycle, per cycle (250 ns per 1 ms cycle).
pub const RAMP_PPM: u64 = 250;

/// Bins of [`DcPhase::error_bins`]: |error| 0 … half a cycle.
pub const ERROR_BINS: usize = 32;

/// Where the frames pass the reference clock, and how well they keep to
/// the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DcPhase {
    /// The target: ns after SYNC0 (`[bus] sync0_shift_us`).
    pub target_ns: u64,
    /// The last frame's phase, ns after SYNC0.
    pub last_ns: u64,
    /// The last frame's error against the target, ns (−half a cycle …
    /// half a cycle).
    pub last_error_ns: i64,
    /// Cycles observed.
    pub cycles: u64,
    /// The cycle whose observation ended the acquisition.
    pub locked_at: Option<u64>,
    /// How far the acquisition moved SYNC0, ns (positive: frames later in
    /// the SYNC0 cycle).
    pub moved_ns: i64,
    /// The first cycle after the ramp whose error was within
    /// [`DcPhase::settle_band_ns`].
    pub settled_at: Option<u64>,
    /// The largest |error| since settled, ns.
    pub max_error_ns: u64,
    /// Cycles since settled whose frame passed more than a quarter cycle
    /// off the target.
    pub off_by_a_quarter: u64,
    /// Cycles since settled by |error|: bin `b` holds errors of
    /// `b … b + 1` half cycles / [`ERROR_BINS`] (15.6 µs at 1 kHz).
    pub error_bins: [u32; ERROR_BINS],
}

impl DcPhase {
    /// The `q`-quantile (0 … 1) of |error| since settled, ns: the upper
    /// edge of its bin (`None` before settling).
    pub fn error_quantile_ns(&self, q: f64, period_ns: u64) -> Option<u64> {
        let n: u64 = self.error_bins.iter().map(|&c| u64::from(c)).sum();
        if n == 0 {
            return None;
        }
        let want = ((q.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        let bin = self
            .error_bins
            .iter()
            .position(|&c| {
                seen += u64::from(c);
                seen >= want
            })
            .unwrap_or(ERROR_BINS - 1);
        Some((bin as u64 + 1) * (period_ns / 2) / ERROR_BINS as u64)
    }

    /// Within this of the target, the lock has settled: a fiftieth of the
    /// cycle (20 µs at 1 kHz).
    pub fn settle_band_ns(period_ns: u64) -> u64 {
        period_ns / 50
    }
}

/// The offset of the MainDevice's clock to the reference's, chosen and
/// followed as the module documentation says.
#[derive(Debug, Clone)]
pub struct PhaseLock {
    period_ns: u64,
    /// Offsets (dc − sent) and phases of the acquisition.
    offsets: [i64; ACQUIRE],
    phases: [u64; ACQUIRE],
    seen: usize,
    /// `Δ` once locked: what is written.
    delta: Option<i64>,
    /// Where `Δ` ramps to.
    goal: i64,
    stats: DcPhase,
}

/// `x` in (−period/2, period/2], period ≤ 2⁶².
fn wrap(x: i64, period: u64) -> i64 {
    let p = period as i64;
    let r = x.rem_euclid(p);
    if r > p / 2 {
        r - p
    } else {
        r
    }
}

fn median(v: &mut [i64]) -> i64 {
    v.sort_unstable();
    v[v.len() / 2]
}

impl PhaseLock {
    /// For a SYNC0 cycle of `period_ns` (> 0), the frames to pass the
    /// reference `target_ns` after SYNC0 (taken modulo the cycle).
    pub fn new(period_ns: u64, target_ns: u64) -> Self {
        let period_ns = period_ns.max(1);
        Self {
            period_ns,
            offsets: [0; ACQUIRE],
            phases: [0; ACQUIRE],
            seen: 0,
            delta: None,
            goal: 0,
            stats: DcPhase {
                target_ns: target_ns % period_ns,
                ..DcPhase::default()
            },
        }
    }

    /// What to write to the reference's system time for a frame sent at
    /// the MainDevice's time `sent_ns`; `None` while acquiring.
    pub fn reference_time(&self, sent_ns: u64) -> Option<u64> {
        self.delta.map(|d| sent_ns.wrapping_add_signed(d))
    }

    /// The statistics so far.
    pub fn stats(&self) -> DcPhase {
        self.stats
    }

    /// One cycle's frame, sent at the MainDevice's time `sent_ns`, passed
    /// the reference when its system time was `dc_ns`.
    pub fn observe(&mut self, sent_ns: u64, dc_ns: u64) {
        let period = self.period_ns;
        let phase = dc_ns % period;
        let error = wrap(phase as i64 - self.stats.target_ns as i64, period);
        let s = &mut self.stats;
        s.cycles += 1;
        s.last_ns = phase;
        s.last_error_ns = error;
        match self.delta.as_mut() {
            None => {
                self.offsets[self.seen] = dc_ns.wrapping_sub(sent_ns) as i64;
                self.phases[self.seen] = phase;
                self.seen += 1;
                if self.seen == ACQUIRE {
                    self.lock();
                }
            }
            Some(delta) if *delta != self.goal => {
                let step = (period * RAMP_PPM / 1_000_000).max(1) as i64;
                *delta += (self.goal - *delta).clamp(-step, step);
            }
            Some(delta) => {
                let eighth = (period / 8) as i64;
                *delta -= error.clamp(-eighth, eighth) / FOLLOW;
                self.goal = *delta;
                if s.settled_at.is_none() && error.unsigned_abs() <= DcPhase::settle_band_ns(period)
                {
                    s.settled_at = Some(s.cycles);
                }
                if s.settled_at.is_some() {
                    let e = error.unsigned_abs();
                    s.max_error_ns = s.max_error_ns.max(e);
                    if e > period / 4 {
                        s.off_by_a_quarter += 1;
                    }
                    let bin = (e * ERROR_BINS as u64 / (period / 2).max(1)) as usize;
                    let b = &mut s.error_bins[bin.min(ERROR_BINS - 1)];
                    *b = b.saturating_add(1);
                }
            }
        }
    }

    /// The end of the acquisition: `Δ` from the medians.
    fn lock(&mut self) {
        let period = self.period_ns;
        let d0 = median(&mut self.offsets);
        // Phases around the first one (they may straddle SYNC0).
        let first = self.phases[0] as i64;
        let mut around = [0i64; ACQUIRE];
        for (a, p) in around.iter_mut().zip(self.phases.iter()) {
            *a = wrap(*p as i64 - first, period);
        }
        let phase = (first + median(&mut around)).rem_euclid(period as i64);
        // Both in [0, period): the way there does not cross SYNC0.
        let moved = self.stats.target_ns as i64 - phase;
        self.delta = Some(d0);
        self.goal = d0 + moved;
        self.stats.moved_ns = moved;
        self.stats.locked_at = Some(self.stats.cycles);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: u64 = 1_000_000;

    #[test]
    fn errors_wrap_to_half_a_cycle_either_side() {
        assert_eq!(wrap(0, T), 0);
        assert_eq!(wrap(400_000, T), 400_000);
        assert_eq!(wrap(600_000, T), -400_000);
        assert_eq!(wrap(-600_000, T), 400_000);
        assert_eq!(wrap(500_000, T), 500_000);
    }

    /// A reference that follows what is written to it at once: its time is
    /// `sent + offset` until a write, then the written time.
    fn run(lock: &mut PhaseLock, cycles: u64, offset: i64, late: impl Fn(u64) -> u64) -> i64 {
        let mut offset = offset;
        for k in 0..cycles {
            let sent = 5_000_000_000 + k * T + late(k);
            if let Some(t) = lock.reference_time(sent) {
                offset = t as i64 - sent as i64;
            }
            lock.observe(sent, sent.wrapping_add_signed(offset));
        }
        offset
    }

    #[test]
    fn the_median_frame_is_put_at_the_target_without_crossing_sync0() {
        // Frames pass 900 µs after SYNC0, the target is 300 µs: SYNC0 moves
        // by −600 µs, not +400 µs across the pulse.
        let mut lock = PhaseLock::new(T, 300_000);
        let offset0 = 900_000 - (5_000_000_000 % T as i64);
        run(&mut lock, ACQUIRE as u64, offset0, |k| (k % 3) * 10_000);
        let s = lock.stats();
        assert_eq!(s.locked_at, Some(ACQUIRE as u64));
        assert_eq!(s.moved_ns, -600_000 - 10_000);
        assert!(lock.reference_time(0).is_some());
        // Locked: the offset ramps there (610 µs at 250 ns a cycle), then
        // the frames pass at the target, give or take their lateness, which
        // averages out.
        run(&mut lock, 2_440, offset0, |k| (k % 3) * 10_000);
        assert_eq!(lock.stats().settled_at, None, "still ramping");
        run(&mut lock, 200, offset0, |k| (k % 3) * 10_000);
        let s = lock.stats();
        assert!(s.settled_at.is_some());
        assert!(s.last_error_ns.unsigned_abs() <= 20_000, "{s:?}");
        assert_eq!(s.off_by_a_quarter, 0);
        // ±10 µs of lateness about the target: within the first bin
        // (0 … 15.6 µs).
        assert_eq!(s.error_quantile_ns(0.99, T), Some(15_625));
        assert_eq!(PhaseLock::new(T, 0).stats().error_quantile_ns(0.5, T), None);
    }

    #[test]
    fn a_bias_on_the_way_is_followed_out() {
        // The reference takes 30 µs more than the acquisition saw (a frame
        // ahead of the cyclic one): the offset follows until the error is
        // gone.
        let mut lock = PhaseLock::new(T, 500_000);
        let mut offset = 120_000i64;
        for k in 0..4_000u64 {
            let sent = 7_000_000_000 + k * T;
            if let Some(t) = lock.reference_time(sent) {
                offset = t as i64 - sent as i64 + 30_000;
            }
            lock.observe(sent, sent.wrapping_add_signed(offset));
        }
        let s = lock.stats();
        assert!(s.last_error_ns.abs() < 1_000, "{s:?}");
        assert!(s.max_error_ns <= 30_000, "{s:?}");
    }
}
