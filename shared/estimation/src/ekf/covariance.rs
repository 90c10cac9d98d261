//! The two covariance steps of the pose EKF in the forms its cycle budget
//! needs (issue #11: predict + update p99 ≤ 20 µs), each equal to the dense
//! textbook form up to rounding (tested against it):
//!
//! - **Propagation** P ← F P Fᵀ with F = I + G, where G holds only the four
//!   3 × 3 blocks of the error dynamics (see [`TransitionBlocks`]). Writing
//!   F P Fᵀ = (P + G P) + (P + G P) Gᵀ touches three row and three column
//!   blocks instead of multiplying two dense 15 × 15 products (≈ 900
//!   instead of ≈ 6 750 multiplications).
//! - **Joseph form** P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ, expanded as
//!   P − K (H P) − (K (H P))ᵀ + K S Kᵀ with S = H P Hᵀ + R. The expansion is
//!   the same identity for *any* gain K (nothing assumes K optimal), it is
//!   symmetric term by term, and it reuses H P and S of the gate
//!   (≈ 3 200 instead of ≈ 10 000 multiplications).

use super::state::{ErrorCovariance, ATT, BA, BG, N_ERROR, POS, VEL};
use nalgebra::{Matrix3, SMatrix};

/// The non-identity blocks of the error-state transition F = I + A dt:
/// F_pv = dt I, F_vϑ = −[R̂ f̂]× dt, F_vba = −R̂ dt, F_ϑbg = −R̂ dt. Without
/// an IMU sample (constant-velocity prediction) only F_pv is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransitionBlocks {
    /// dt, s (F_pv = dt I).
    pub dt: f64,
    /// F_vϑ, F_vba and F_ϑbg; `None` for the constant-velocity model.
    pub imu: Option<ImuBlocks>,
}

/// The IMU-driven blocks of F.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuBlocks {
    /// F_vϑ = −[R̂ f̂]× dt.
    pub vel_att: Matrix3<f64>,
    /// F_vba = −R̂ dt.
    pub vel_accel_bias: Matrix3<f64>,
    /// F_ϑbg = −R̂ dt.
    pub att_gyro_bias: Matrix3<f64>,
}

impl TransitionBlocks {
    /// The dense F (tests and diagnostics; the filter never forms it).
    pub fn dense(&self) -> ErrorCovariance {
        let mut f = ErrorCovariance::identity();
        for k in 0..3 {
            f[(POS + k, VEL + k)] = self.dt;
        }
        if let Some(b) = &self.imu {
            f.fixed_view_mut::<3, 3>(VEL, ATT).copy_from(&b.vel_att);
            f.fixed_view_mut::<3, 3>(VEL, BA)
                .copy_from(&b.vel_accel_bias);
            f.fixed_view_mut::<3, 3>(ATT, BG)
                .copy_from(&b.att_gyro_bias);
        }
        f
    }
}

/// P ← F P Fᵀ in place, F = I + G as in the module doc.
///
/// Rows first (M = F P), then columns (M Fᵀ). Each block is updated in
/// the order POS, VEL, ATT, which reads only blocks not yet updated: POS
/// reads VEL, VEL reads ATT and BA, ATT reads BG (never updated).
pub fn propagate(p: &mut ErrorCovariance, f: &TransitionBlocks) {
    // Rows: M[i,:] += Σ_j G[i,j] P[j,:].
    let vel_rows = p.fixed_rows::<3>(VEL).into_owned();
    let mut pos_rows = p.fixed_rows_mut::<3>(POS);
    pos_rows += vel_rows * f.dt;
    if let Some(b) = &f.imu {
        let att_rows = p.fixed_rows::<3>(ATT).into_owned();
        let ba_rows = p.fixed_rows::<3>(BA).into_owned();
        let bg_rows = p.fixed_rows::<3>(BG).into_owned();
        let mut v = p.fixed_rows_mut::<3>(VEL);
        v.gemm(1.0, &b.vel_att, &att_rows, 1.0);
        v.gemm(1.0, &b.vel_accel_bias, &ba_rows, 1.0);
        let mut a = p.fixed_rows_mut::<3>(ATT);
        a.gemm(1.0, &b.att_gyro_bias, &bg_rows, 1.0);
    }
    // Columns: M[:,i] += Σ_j M[:,j] G[i,j]ᵀ.
    let vel_cols = p.fixed_columns::<3>(VEL).into_owned();
    let mut pos_cols = p.fixed_columns_mut::<3>(POS);
    pos_cols += vel_cols * f.dt;
    if let Some(b) = &f.imu {
        let att_cols = p.fixed_columns::<3>(ATT).into_owned();
        let ba_cols = p.fixed_columns::<3>(BA).into_owned();
        let bg_cols = p.fixed_columns::<3>(BG).into_owned();
        let mut v = p.fixed_columns_mut::<3>(VEL);
        v.gemm(1.0, &att_cols, &b.vel_att.transpose(), 1.0);
        v.gemm(1.0, &ba_cols, &b.vel_accel_bias.transpose(), 1.0);
        let mut a = p.fixed_columns_mut::<3>(ATT);
        a.gemm(1.0, &bg_cols, &b.att_gyro_bias.transpose(), 1.0);
    }
}

/// The Joseph-form covariance after an update with gain `k` (15 × M), from
/// `hp` = H P (M × 15) and `s` = H P Hᵀ + R (M × M), expanded as in the
/// module doc. Each entry is computed once for the upper triangle and
/// mirrored, so the result is exactly symmetric.
pub fn joseph_update<const M: usize>(
    p: &ErrorCovariance,
    k: &SMatrix<f64, N_ERROR, M>,
    hp: &SMatrix<f64, M, N_ERROR>,
    s: &SMatrix<f64, M, M>,
) -> ErrorCovariance {
    let khp = k * hp;
    let ks = k * s;
    let mut out = ErrorCovariance::zeros();
    for c in 0..N_ERROR {
        for r in 0..=c {
            let mut kskt = 0.0;
            for i in 0..M {
                kskt += ks[(r, i)] * k[(c, i)];
            }
            let v = 0.5 * (p[(r, c)] + p[(c, r)]) - khp[(r, c)] - khp[(c, r)] + kskt;
            out[(r, c)] = v;
            out[(c, r)] = v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, Vector3};

    /// Deterministic numbers in [−1, 1) (xorshift64*).
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
            2.0 * (x as f64 / (1u64 << 53) as f64) - 1.0
        }
    }

    fn random_spd(rng: &mut Rng) -> ErrorCovariance {
        let a = ErrorCovariance::from_fn(|_, _| rng.next());
        a * a.transpose() + ErrorCovariance::identity() * 0.1
    }

    fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
    }

    fn blocks(rng: &mut Rng, with_imu: bool) -> TransitionBlocks {
        let dt = 0.01;
        let r = nalgebra::Rotation3::from_euler_angles(rng.next(), rng.next(), 3.0 * rng.next());
        let f = Vector3::new(rng.next(), rng.next(), 9.81 + rng.next());
        let rm = *r.matrix();
        TransitionBlocks {
            dt,
            imu: with_imu.then(|| ImuBlocks {
                vel_att: -skew(&(rm * f)) * dt,
                vel_accel_bias: -rm * dt,
                att_gyro_bias: -rm * dt,
            }),
        }
    }

    #[test]
    fn structured_propagation_equals_the_dense_product() {
        let mut rng = Rng(0x1234_5678_9abc_def1);
        for with_imu in [true, false] {
            for _ in 0..20 {
                let p = random_spd(&mut rng);
                let f = blocks(&mut rng, with_imu);
                let dense = f.dense() * p * f.dense().transpose();
                let mut structured = p;
                propagate(&mut structured, &f);
                let err = (structured - dense).abs().max();
                assert!(err <= 1e-12 * dense.abs().max(), "imu {with_imu}: {err:e}");
            }
        }
    }

    #[test]
    fn expanded_joseph_form_equals_the_product_form_for_any_gain() {
        let mut rng = Rng(0x0fed_cba9_8765_4321);
        for optimal in [true, false] {
            for _ in 0..20 {
                let p = random_spd(&mut rng);
                let h = SMatrix::<f64, 3, N_ERROR>::from_fn(|_, _| rng.next());
                let r = SMatrix::<f64, 3, 3>::from_diagonal(&nalgebra::Vector3::new(
                    0.1 + rng.next().abs(),
                    0.2,
                    0.3,
                ));
                let hp = h * p;
                let s = hp * h.transpose() + r;
                let mut k = (s.cholesky().unwrap().solve(&hp)).transpose();
                if !optimal {
                    // Any gain, e.g. a deliberately wrong one.
                    k *= 0.7;
                    k[(4, 1)] += 0.3;
                }
                let a = ErrorCovariance::identity() - k * h;
                let product = a * p * a.transpose() + k * r * k.transpose();
                let expanded = joseph_update(&p, &k, &hp, &s);
                let err = (expanded - product).abs().max();
                assert!(
                    err <= 1e-11 * product.abs().max(),
                    "optimal {optimal}: {err:e}"
                );
                assert_eq!(expanded, expanded.transpose());
            }
        }
    }
}
