//! Scripted external wrenches (pushes, tow forces, contact loads) applied to
//! the platform from a schedule in the configuration.

/// A constant wrench applied over [start, start + duration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledWrench {
    /// Start time, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// (f_x, f_y, f_z, m_x, m_y, m_z) at the platform centre, body frame, N / N m.
    pub wrench: [f64; 6],
}

/// All scheduled wrenches; overlapping entries add.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WrenchSchedule {
    entries: Vec<ScheduledWrench>,
}

impl WrenchSchedule {
    /// A schedule of the given entries.
    pub fn new(entries: Vec<ScheduledWrench>) -> Self {
        Self { entries }
    }

    /// Sum of the wrenches active at time `t`.
    pub fn wrench_at(&self, t: f64) -> [f64; 6] {
        let mut out = [0.0; 6];
        for e in &self.entries {
            if t >= e.start && t < e.start + e.duration {
                for (o, w) in out.iter_mut().zip(e.wrench) {
                    *o += w;
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlapping_entries_add_and_end_on_time() {
        let s = WrenchSchedule::new(vec![
            ScheduledWrench {
                start: 1.0,
                duration: 2.0,
                wrench: [10.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            },
            ScheduledWrench {
                start: 2.0,
                duration: 0.5,
                wrench: [5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
            },
        ]);
        assert_eq!(s.wrench_at(0.5), [0.0; 6]);
        assert_eq!(s.wrench_at(2.2)[0], 15.0);
        assert_eq!(s.wrench_at(2.2)[5], 1.0);
        assert_eq!(s.wrench_at(2.6)[0], 10.0);
        assert_eq!(s.wrench_at(3.0), [0.0; 6]);
    }
}
