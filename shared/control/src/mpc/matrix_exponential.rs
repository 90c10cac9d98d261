//! Matrix exponential e^X of a small fixed-size matrix by scaling and
//! squaring with the diagonal [6/6] Padé approximant (Moler & Van Loan,
//! "Nineteen dubious ways", method 3), allocation-free. It gives the state
//! transition matrix Φ(Δt) = e^{AΔt} of Eq. (4.51).

use super::dense::{add_scaled, identity, inf_norm, mat_mul, solve, Square};

/// ‖X / 2^s‖∞ is brought below this before the Padé approximant: there the
/// [q/q] approximant's relative backward error is at most
/// 2^{3−2q} (q!)² / ((2q)! (2q+1)!) ≈ 3.4·10⁻¹⁶ for q = 6 (Moler & Van Loan),
/// i.e. double precision.
const SCALED_NORM_MAX: f64 = 0.5;

/// Coefficients c_k = (2q−k)! q! / ((2q)! k! (q−k)!) of the [6/6] Padé
/// approximant of e^x, k = 0..6.
const PADE6: [f64; 7] = [
    1.0,
    1.0 / 2.0,
    5.0 / 44.0,
    1.0 / 66.0,
    1.0 / 792.0,
    1.0 / 15840.0,
    1.0 / 665_280.0,
];

/// e^X. `None` only for a non-finite X (the Padé denominator is
/// non-singular for ‖X‖∞ ≤ 0.5).
pub fn expm<const D: usize>(x: &Square<D>) -> Option<Square<D>> {
    if x.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let norm = inf_norm(x);
    let squarings = if norm > SCALED_NORM_MAX {
        (norm / SCALED_NORM_MAX).log2().ceil() as i32
    } else {
        0
    };
    let scale = 0.5f64.powi(squarings);
    let mut xs = *x;
    for row in xs.iter_mut() {
        for v in row.iter_mut() {
            *v *= scale;
        }
    }
    let eye = identity::<D>();
    let x2 = mat_mul(&xs, &xs);
    let x4 = mat_mul(&x2, &x2);
    let x6 = mat_mul(&x4, &x2);
    // Odd part U = X (c1 I + c3 X² + c5 X⁴), even part V = c0 I + c2 X² + c4 X⁴ + c6 X⁶.
    let odd = add_scaled(
        &add_scaled(&scaled(&eye, PADE6[1]), PADE6[3], &x2),
        PADE6[5],
        &x4,
    );
    let u = mat_mul(&xs, &odd);
    let v = add_scaled(
        &add_scaled(
            &add_scaled(&scaled(&eye, PADE6[0]), PADE6[2], &x2),
            PADE6[4],
            &x4,
        ),
        PADE6[6],
        &x6,
    );
    let numerator = add_scaled(&v, 1.0, &u);
    let denominator = add_scaled(&v, -1.0, &u);
    let mut e = solve(&denominator, &numerator)?;
    for _ in 0..squarings {
        e = mat_mul(&e, &e);
    }
    Some(e)
}

fn scaled<const D: usize>(x: &Square<D>, s: f64) -> Square<D> {
    let mut out = *x;
    for row in out.iter_mut() {
        for v in row.iter_mut() {
            *v *= s;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Σ X^k / k! until the terms vanish (accurate for moderate ‖X‖).
    fn taylor<const D: usize>(x: &Square<D>) -> Square<D> {
        let mut sum = identity::<D>();
        let mut term = identity::<D>();
        for k in 1..200 {
            term = scaled(&mat_mul(&term, x), 1.0 / k as f64);
            sum = add_scaled(&sum, 1.0, &term);
            if inf_norm(&term) < 1e-300 {
                break;
            }
        }
        sum
    }

    /// Integrates Ẏ = X Y, Y(0) = I over [0, 1] with classical RK4.
    fn ode<const D: usize>(x: &Square<D>, steps: usize) -> Square<D> {
        let h = 1.0 / steps as f64;
        let mut y = identity::<D>();
        for _ in 0..steps {
            let k1 = mat_mul(x, &y);
            let k2 = mat_mul(x, &add_scaled(&y, 0.5 * h, &k1));
            let k3 = mat_mul(x, &add_scaled(&y, 0.5 * h, &k2));
            let k4 = mat_mul(x, &add_scaled(&y, h, &k3));
            let s = add_scaled(&add_scaled(&k1, 2.0, &k2), 2.0, &k3);
            y = add_scaled(&y, h / 6.0, &add_scaled(&s, 1.0, &k4));
        }
        y
    }

    fn max_diff<const D: usize>(a: &Square<D>, b: &Square<D>) -> f64 {
        let mut m = 0.0f64;
        for i in 0..D {
            for j in 0..D {
                m = m.max((a[i][j] - b[i][j]).abs());
            }
        }
        m
    }

    #[test]
    fn rotation_generator_gives_the_rotation() {
        let w = 2.7;
        let e = expm(&[[0.0, w], [-w, 0.0]]).unwrap();
        let (s, c) = w.sin_cos();
        assert!(max_diff(&e, &[[c, s], [-s, c]]) < 1e-14, "{e:?}");
    }

    #[test]
    fn nilpotent_and_diagonal_are_exact() {
        let e = expm(&[[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]).unwrap();
        assert!(max_diff(&e, &[[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]) < 1e-15);
        let e = expm(&[[-3.0, 0.0], [0.0, 1.5]]).unwrap();
        assert!((e[0][0] - (-3.0f64).exp()).abs() < 1e-15);
        assert!((e[1][1] - 1.5f64.exp()).abs() < 4e-15);
        assert_eq!(e[0][1], 0.0);
    }

    #[test]
    fn matches_the_series_and_the_ode_on_random_matrices() {
        let mut s = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for case in 0..200 {
            // Norms from small (no squaring) to ≈ 10 (several squarings).
            let size = [0.01, 0.3, 1.0, 3.0][case % 4];
            let x: Square<5> = std::array::from_fn(|_| std::array::from_fn(|_| size * next()));
            let e = expm(&x).unwrap();
            let t = taylor(&x);
            let scale = inf_norm(&t).max(1.0);
            assert!(
                max_diff(&e, &t) <= 1e-13 * scale,
                "case {case}: {e:?} vs {t:?}"
            );
            if case % 10 == 0 {
                let o = ode(&x, 4000);
                assert!(max_diff(&e, &o) <= 1e-9 * scale, "case {case} vs ODE");
            }
        }
    }

    #[test]
    fn refuses_non_finite_input() {
        assert!(expm(&[[f64::NAN, 0.0], [0.0, 0.0]]).is_none());
        assert!(expm(&[[f64::INFINITY, 0.0], [0.0, 0.0]]).is_none());
    }
}
