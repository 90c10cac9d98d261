//! Which tick a sensor of a given rate fires at.

/// True if a sensor running at `rate_hz` produces a sample at `tick` of a
/// clock ticking at `tick_rate_hz`: at tick 0 and whenever
/// ⌊tick · rate / tick_rate⌋ changes. Integer arithmetic, so the schedule is
/// exact and deterministic (100 Hz at 1 kHz: every 10th tick; 60 Hz: ticks
/// 0, 17, 34, 50, 67, … — 60 samples per 1000 ticks).
pub fn fires_at_tick(tick: u64, rate_hz: u32, tick_rate_hz: u32) -> bool {
    if tick == 0 {
        return true;
    }
    let (rate, base) = (u128::from(rate_hz), u128::from(tick_rate_hz));
    let t = u128::from(tick);
    t * rate / base != (t - 1) * rate / base
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hundred_hertz_fires_every_tenth_tick() {
        let ticks: Vec<u64> = (0..100).filter(|&t| fires_at_tick(t, 100, 1000)).collect();
        assert_eq!(ticks, (0..10).map(|k| 10 * k).collect::<Vec<_>>());
    }

    #[test]
    fn sixty_hertz_fires_sixty_times_a_second_with_16_or_17_tick_gaps() {
        let ticks: Vec<u64> = (0..10_000)
            .filter(|&t| fires_at_tick(t, 60, 1000))
            .collect();
        assert_eq!(ticks.len(), 600);
        assert_eq!(&ticks[..5], &[0, 17, 34, 50, 67]);
        assert!(ticks.windows(2).all(|w| (16..=17).contains(&(w[1] - w[0]))));
    }

    #[test]
    fn full_rate_fires_every_tick() {
        assert!((0..50).all(|t| fires_at_tick(t, 1000, 1000)));
    }
}
