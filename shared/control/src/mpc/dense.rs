//! Small fixed-size dense linear algebra on plain arrays (row-major), for the
//! 3×3 to 5×5 matrices of the MPC model: no heap, sizes known at compile time.

/// Square matrix of size D, row-major.
pub type Square<const D: usize> = [[f64; D]; D];

/// The D×D identity.
pub fn identity<const D: usize>() -> Square<D> {
    let mut m = [[0.0; D]; D];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

/// X Y for X (R×K) and Y (K×C).
pub fn mat_mul<const R: usize, const K: usize, const C: usize>(
    x: &[[f64; K]; R],
    y: &[[f64; C]; K],
) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for (o, xr) in out.iter_mut().zip(x) {
        for (xk, yr) in xr.iter().zip(y) {
            for (oc, yc) in o.iter_mut().zip(yr) {
                *oc += xk * yc;
            }
        }
    }
    out
}

/// Xᵀ for X (R×C).
pub fn transpose<const R: usize, const C: usize>(x: &[[f64; C]; R]) -> [[f64; R]; C] {
    let mut out = [[0.0; R]; C];
    for (i, row) in x.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            out[j][i] = *v;
        }
    }
    out
}

/// X + s Y, element-wise.
pub fn add_scaled<const R: usize, const C: usize>(
    x: &[[f64; C]; R],
    s: f64,
    y: &[[f64; C]; R],
) -> [[f64; C]; R] {
    let mut out = *x;
    for (o, yr) in out.iter_mut().zip(y) {
        for (oc, yc) in o.iter_mut().zip(yr) {
            *oc += s * yc;
        }
    }
    out
}

/// Maximum absolute row sum ‖X‖∞.
pub fn inf_norm<const R: usize, const C: usize>(x: &[[f64; C]; R]) -> f64 {
    x.iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Solves A X = B for X (A: D×D, B: D×C) by Gaussian elimination with
/// partial pivoting; `None` if A is singular to working precision.
pub fn solve<const D: usize, const C: usize>(
    a: &Square<D>,
    b: &[[f64; C]; D],
) -> Option<[[f64; C]; D]> {
    let mut a = *a;
    let mut x = *b;
    let scale = inf_norm(&a).max(f64::MIN_POSITIVE);
    for col in 0..D {
        let pivot = (col..D)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap_or(col);
        if a[pivot][col].abs() <= 1e-14 * scale {
            return None;
        }
        a.swap(col, pivot);
        x.swap(col, pivot);
        for row in col + 1..D {
            let f = a[row][col] / a[col][col];
            if f == 0.0 {
                continue;
            }
            for k in col..D {
                a[row][k] -= f * a[col][k];
            }
            for k in 0..C {
                x[row][k] -= f * x[col][k];
            }
        }
    }
    for col in (0..D).rev() {
        for k in 0..C {
            let mut v = x[col][k];
            for j in col + 1..D {
                v -= a[col][j] * x[j][k];
            }
            x[col][k] = v / a[col][col];
        }
    }
    Some(x)
}

/// Symmetric part ½ (X + Xᵀ), to keep Riccati iterates exactly symmetric.
pub fn symmetrise<const D: usize>(x: &Square<D>) -> Square<D> {
    let mut out = *x;
    for i in 0..D {
        for j in i + 1..D {
            let m = 0.5 * (x[i][j] + x[j][i]);
            out[i][j] = m;
            out[j][i] = m;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solve_matches_a_hand_inverse() {
        let a = [[2.0, 1.0], [1.0, 3.0]];
        let x = solve(&a, &identity::<2>()).unwrap();
        // inverse of [[2,1],[1,3]] is [[3,-1],[-1,2]] / 5
        let expect = [[0.6, -0.2], [-0.2, 0.4]];
        for i in 0..2 {
            for j in 0..2 {
                assert!((x[i][j] - expect[i][j]).abs() < 1e-15);
            }
        }
        assert!(solve(&[[1.0, 2.0], [2.0, 4.0]], &identity::<2>()).is_none());
    }

    #[test]
    fn products_and_transposes() {
        let x = [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]];
        let xt = transpose(&x);
        assert_eq!(xt, [[1.0, 4.0], [2.0, 5.0], [3.0, 6.0]]);
        assert_eq!(mat_mul(&x, &xt), [[14.0, 32.0], [32.0, 77.0]]);
        assert_eq!(inf_norm(&x), 15.0);
    }
}
