//! Chi-square quantiles for the Mahalanobis gates of the EKF.
//!
//! A measurement with m active components and innovation covariance S is
//! accepted when d² = yᵀ S⁻¹ y ≤ χ²_m(p): under the filter's own noise model
//! d² is chi-square distributed with m degrees of freedom, so the gate
//! refuses a fraction 1 − p of correct measurements.

/// Most degrees of freedom of one measurement (a 6-D pose or twist).
pub const MAX_DOF: usize = 6;

/// Γ(k/2) for k = 1 … 2·MAX_DOF, exact for half-integer arguments.
fn gamma_half(k: usize) -> f64 {
    // Γ(1/2) = √π, Γ(1) = 1, Γ(a + 1) = a Γ(a).
    let (mut a, mut g) = if k % 2 == 1 {
        (0.5, std::f64::consts::PI.sqrt())
    } else {
        (1.0, 1.0)
    };
    while a < k as f64 / 2.0 - 1e-9 {
        g *= a;
        a += 1.0;
    }
    g
}

/// Regularized lower incomplete gamma function P(k/2, x) (the chi-square
/// CDF of k degrees of freedom at 2x), by its power series (converges for
/// every x; 500 terms are plenty for the quantiles used here, x < 60).
fn regularized_gamma_half(k: usize, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let a = k as f64 / 2.0;
    // P(a, x) = x^a e^{−x} / Γ(a + 1) · Σ_n x^n / ((a + 1) … (a + n)).
    let mut term = 1.0;
    let mut sum = 1.0;
    for n in 1..500 {
        term *= x / (a + n as f64);
        sum += term;
        if term < sum * 1e-17 {
            break;
        }
    }
    let log = a * x.ln() - x - (gamma_half(k) * a).ln() + sum.ln();
    log.exp().min(1.0)
}

/// The chi-square CDF with `dof` degrees of freedom at `x`.
pub fn chi_square_cdf(dof: usize, x: f64) -> f64 {
    regularized_gamma_half(dof, x / 2.0)
}

/// The quantile χ²_dof(p): the gate that accepts a fraction `probability`
/// of measurements consistent with the noise model. `probability ≥ 1`
/// (or `dof = 0`) gives +∞ (no gate).
pub fn chi_square_quantile(dof: usize, probability: f64) -> f64 {
    if dof == 0 || probability >= 1.0 {
        return f64::INFINITY;
    }
    if probability <= 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while chi_square_cdf(dof, hi) < probability {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi_square_cdf(dof, mid) < probability {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_the_tables() {
        // Standard chi-square table values (e.g. NIST/SEMATECH handbook, 1.3.6.7.4).
        for (dof, p, table) in [
            (1, 0.95, 3.841),
            (1, 0.99, 6.635),
            (2, 0.99, 9.210),
            (3, 0.99, 11.345),
            (3, 0.999, 16.266),
            (6, 0.999, 22.458),
            (6, 0.95, 12.592),
        ] {
            let q = chi_square_quantile(dof, p);
            assert!(
                (q - table).abs() < 2e-3,
                "χ²_{dof}({p}) = {q}, table {table}"
            );
        }
        // dof 2 has the closed form −2 ln(1 − p).
        let q = chi_square_quantile(2, 0.9973);
        assert!((q + 2.0 * (1.0f64 - 0.9973).ln()).abs() < 1e-9);
        assert_eq!(chi_square_quantile(3, 1.0), f64::INFINITY);
    }
}
