//! Scripted external wrenches (pushes, tow forces, contact loads) applied to
//! the platform or the end effector from a schedule in the configuration.

use serde::Deserialize;

/// Where a scheduled wrench acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WrenchTarget {
    /// At the platform centre, body-frame axes.
    #[default]
    Platform,
    /// At the end-effector frame origin, world-aligned axes; it enters the
    /// dynamics as the generalised force J(q)ᵀ w on (ξ, η) (Eq. 2.37).
    EndEffector,
    /// On the arm joints directly: the six entries are the external joint
    /// torques τ_m,ext of joints 1–6, N m (the "virtual external torques"
    /// of Exp. 3.10 and the operator of Exp. 3.11).
    Joints,
}

/// A constant wrench applied over [start, start + duration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledWrench {
    /// Start time, s.
    pub start: f64,
    /// Duration, s.
    pub duration: f64,
    /// (f_x, f_y, f_z, m_x, m_y, m_z), N / N m, in the frame of `target`
    /// (`Joints`: joint torques 1–6, N m).
    pub wrench: [f64; 6],
    /// Where it acts.
    pub target: WrenchTarget,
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

    /// Sum of the wrenches on `target` active at time `t`.
    pub fn wrench_at(&self, t: f64, target: WrenchTarget) -> [f64; 6] {
        let mut out = [0.0; 6];
        for e in &self.entries {
            if e.target == target && t >= e.start && t < e.start + e.duration {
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
                target: WrenchTarget::Platform,
            },
            ScheduledWrench {
                start: 2.0,
                duration: 0.5,
                wrench: [5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                target: WrenchTarget::Platform,
            },
            ScheduledWrench {
                start: 0.0,
                duration: 10.0,
                wrench: [0.0, 0.0, -7.0, 0.0, 0.0, 0.0],
                target: WrenchTarget::EndEffector,
            },
            ScheduledWrench {
                start: 1.0,
                duration: 2.0,
                wrench: [2.0, -2.0, 2.0, 0.0, 0.0, 0.0],
                target: WrenchTarget::Joints,
            },
        ]);
        let p = WrenchTarget::Platform;
        assert_eq!(s.wrench_at(0.5, p), [0.0; 6]);
        assert_eq!(s.wrench_at(2.2, p)[0], 15.0);
        assert_eq!(s.wrench_at(2.2, p)[5], 1.0);
        assert_eq!(s.wrench_at(2.6, p)[0], 10.0);
        assert_eq!(s.wrench_at(3.0, p), [0.0; 6]);
        let ee = s.wrench_at(2.2, WrenchTarget::EndEffector);
        assert_eq!(ee, [0.0, 0.0, -7.0, 0.0, 0.0, 0.0]);
        let j = s.wrench_at(2.2, WrenchTarget::Joints);
        assert_eq!(j, [2.0, -2.0, 2.0, 0.0, 0.0, 0.0]);
        assert_eq!(s.wrench_at(3.0, WrenchTarget::Joints), [0.0; 6]);
    }
}
