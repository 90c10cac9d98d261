//! Fixed-size trajectory windows (the `Trajectory` sample of the contracts):
//! n equidistant samples from t₀ with spacing dt, and interpolation inside them.

use super::{PlatformTrajectory, Reference};
use crate::parameter::wrap_angle;

/// Destination arrays of a window (e.g. the fields of a contracts sample).
#[derive(Debug)]
pub struct WindowMut<'a> {
    /// x_des, m.
    pub x: &'a mut [f64],
    /// y_des, m.
    pub y: &'a mut [f64],
    /// θ_des, rad.
    pub theta: &'a mut [f64],
    /// v_x,des, m/s.
    pub v: &'a mut [f64],
    /// ω_des, rad/s.
    pub omega: &'a mut [f64],
}

/// Source arrays of a window.
#[derive(Debug, Clone, Copy)]
pub struct WindowRef<'a> {
    /// x_des, m.
    pub x: &'a [f64],
    /// y_des, m.
    pub y: &'a [f64],
    /// θ_des, rad.
    pub theta: &'a [f64],
    /// v_x,des, m/s.
    pub v: &'a [f64],
    /// ω_des, rad/s.
    pub omega: &'a [f64],
}

/// What [`fill_window`] wrote.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowFill {
    /// Points written: min(n, shortest destination array).
    pub n_points: usize,
    /// The last point is at or beyond the end of the trajectory.
    pub finished: bool,
}

/// Samples `traj` at t₀ + k dt, k = 0…n−1, into `out`.
pub fn fill_window(
    traj: &dyn PlatformTrajectory,
    t0: f64,
    dt: f64,
    n: usize,
    out: &mut WindowMut<'_>,
) -> WindowFill {
    let cap = out
        .x
        .len()
        .min(out.y.len())
        .min(out.theta.len())
        .min(out.v.len())
        .min(out.omega.len());
    let n_points = n.min(cap);
    for k in 0..n_points {
        let r = traj.sample(t0 + dt * k as f64);
        out.x[k] = r.x;
        out.y[k] = r.y;
        out.theta[k] = r.theta;
        out.v[k] = r.v;
        out.omega[k] = r.omega;
    }
    let last = t0 + dt * n_points.saturating_sub(1) as f64;
    WindowFill {
        n_points,
        finished: last >= traj.duration(),
    }
}

/// The reference at time `t` inside a window of `n` points from t₀ with
/// spacing dt: linear in x, y, v, ω, and along the shorter arc in θ.
/// `None` outside [t₀, t₀ + (n−1) dt], for an empty window, a non-positive
/// or non-finite dt, or arrays shorter than `n`.
pub fn interpolate_window(
    t0: f64,
    dt: f64,
    n: usize,
    w: &WindowRef<'_>,
    t: f64,
) -> Option<Reference> {
    let len_ok = [
        w.x.len(),
        w.y.len(),
        w.theta.len(),
        w.v.len(),
        w.omega.len(),
    ]
    .iter()
    .all(|&l| l >= n);
    if n == 0
        || !len_ok
        || dt.is_nan()
        || dt <= 0.0
        || !dt.is_finite()
        || !t.is_finite()
        || !t0.is_finite()
    {
        return None;
    }
    let pos = (t - t0) / dt;
    let last = (n - 1) as f64;
    // Tolerate rounding at the ends of the window.
    if pos < -1e-9 || pos > last + 1e-9 {
        return None;
    }
    let pos = pos.clamp(0.0, last);
    let i = (pos.floor() as usize).min(n.saturating_sub(2));
    if n == 1 {
        return Some(Reference {
            t,
            x: w.x[0],
            y: w.y[0],
            theta: w.theta[0],
            v: w.v[0],
            omega: w.omega[0],
        });
    }
    let a = pos - i as f64;
    let lerp = |s: &[f64]| s[i] + a * (s[i + 1] - s[i]);
    Some(Reference {
        t,
        x: lerp(w.x),
        y: lerp(w.y),
        theta: w.theta[i] + a * wrap_angle(w.theta[i + 1] - w.theta[i]),
        v: lerp(w.v),
        omega: lerp(w.omega),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::Circle;

    #[test]
    fn window_of_a_circle_interpolates_back_to_the_trajectory() {
        let c = Circle::new(1.0, 0.3, 1);
        let (mut x, mut y, mut th, mut v, mut om) =
            ([0.0; 64], [0.0; 64], [0.0; 64], [0.0; 64], [0.0; 64]);
        let fill = fill_window(
            &c,
            2.0,
            0.1,
            64,
            &mut WindowMut {
                x: &mut x,
                y: &mut y,
                theta: &mut th,
                v: &mut v,
                omega: &mut om,
            },
        );
        assert_eq!(
            fill,
            WindowFill {
                n_points: 64,
                finished: false
            }
        );
        let w = WindowRef {
            x: &x,
            y: &y,
            theta: &th,
            v: &v,
            omega: &om,
        };
        let r = interpolate_window(2.0, 0.1, 64, &w, 2.05).unwrap();
        let exact = c.sample(2.05);
        // Chord error of a 3 cm arc on a 1 m circle: ≤ (0.03)²/8 ≈ 1.1e-4 m.
        assert!((r.x - exact.x).hypot(r.y - exact.y) < 1.2e-4);
        assert!((r.theta - exact.theta).abs() < 1e-12); // θ is linear in t
        assert_eq!(interpolate_window(2.0, 0.1, 64, &w, 1.99), None);
        assert_eq!(interpolate_window(2.0, 0.1, 64, &w, 8.31), None);
        assert!(interpolate_window(2.0, 0.1, 64, &w, 8.3).is_some());
        assert_eq!(interpolate_window(2.0, 0.0, 64, &w, 2.0), None);
    }

    #[test]
    fn heading_is_interpolated_along_the_short_arc() {
        let th = [3.1, -3.1];
        let z = [0.0, 0.0];
        let w = WindowRef {
            x: &z,
            y: &z,
            theta: &th,
            v: &z,
            omega: &z,
        };
        let r = interpolate_window(0.0, 1.0, 2, &w, 0.5).unwrap();
        assert!((r.theta - std::f64::consts::PI).abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn window_reaching_the_end_is_finished_and_capped_by_the_arrays() {
        let c = Circle::new(1.0, 1.0, 1);
        let mut a = [[0.0; 8]; 5];
        let [x, y, th, v, om] = &mut a;
        let fill = fill_window(
            &c,
            6.0,
            0.1,
            64,
            &mut WindowMut {
                x,
                y,
                theta: th,
                v,
                omega: om,
            },
        );
        assert_eq!(fill.n_points, 8);
        assert!(fill.finished); // 6.7 s > 2π s
    }
}
