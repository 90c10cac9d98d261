//! The planner's window as the controllers read it: the `Trajectory` sample
//! of `etna/obc/trajectory` (fixed-size arrays, `n_points` of them valid)
//! interpolated at a time.

use etna_contracts::Trajectory;
use etna_control::trajectory::{interpolate_window, Reference, WindowRef};

/// The reference at `t` (s, scenario time) from the planner's window `w`;
/// `None` outside it.
pub fn window_reference(w: &Trajectory, t: f64) -> Option<Reference> {
    let n = (w.n_points as usize).min(w.x.len());
    interpolate_window(
        w.t0,
        w.dt,
        n,
        &WindowRef {
            x: &w.x[..n],
            y: &w.y[..n],
            theta: &w.theta[..n],
            v: &w.v[..n],
            omega: &w.omega[..n],
        },
        t,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_contracts::Sample;

    /// A straight line at 0.5 m/s along x from x = 1 m, 3 points 0.1 s apart from t₀ = 2 s.
    fn window() -> Trajectory {
        let mut w = Trajectory::zeroed();
        w.n_points = 3;
        w.dt = 0.1;
        w.t0 = 2.0;
        for i in 0..3 {
            w.x[i] = 1.0 + 0.05 * i as f64;
            w.v[i] = 0.5;
        }
        // Beyond n_points: must be ignored.
        w.x[3] = 99.0;
        w
    }

    #[test]
    fn interpolates_inside_the_window_and_ignores_points_beyond_n_points() {
        let r = window_reference(&window(), 2.15).unwrap();
        assert!((r.x - 1.075).abs() < 1e-12, "{r:?}");
        assert!((r.v - 0.5).abs() < 1e-12);
        assert_eq!((r.y, r.theta, r.omega), (0.0, 0.0, 0.0));
    }

    #[test]
    fn is_none_outside_the_window_and_for_an_empty_one() {
        assert!(window_reference(&window(), 1.9).is_none());
        assert!(window_reference(&window(), 2.3).is_none());
        assert!(window_reference(&Trajectory::zeroed(), 0.0).is_none());
    }
}
