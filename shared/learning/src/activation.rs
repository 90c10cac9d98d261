//! Fast tanh and logistic sigmoid for the LSTM gates, branch-free so that a
//! loop over a slice vectorises: a rational minimax approximation of tanh
//! (numerator degree 13, denominator degree 6, the one Eigen and PyTorch
//! use for f32), within 1e-6 of the exact function on the whole real line
//! (tested against f64 tanh).

/// Beyond ±9, tanh is ±1 in f32.
const CLAMP: f32 = 9.0;
const ALPHA: [f32; 7] = [
    4.893_524_6e-3,
    6.372_619_3e-4,
    1.485_722_4e-5,
    5.122_297e-8,
    -8.604_672e-11,
    2.000_188e-13,
    -2.760_768_5e-16,
];
const BETA: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6];

/// tanh(x), absolute error < 1e-6.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    let x = x.clamp(-CLAMP, CLAMP);
    let x2 = x * x;
    let mut p = ALPHA[6];
    p = p * x2 + ALPHA[5];
    p = p * x2 + ALPHA[4];
    p = p * x2 + ALPHA[3];
    p = p * x2 + ALPHA[2];
    p = p * x2 + ALPHA[1];
    p = p * x2 + ALPHA[0];
    let mut q = BETA[3];
    q = q * x2 + BETA[2];
    q = q * x2 + BETA[1];
    q = q * x2 + BETA[0];
    (x * p / q).clamp(-1.0, 1.0)
}

/// σ(x) = 1 / (1 + e^{−x}) = (1 + tanh(x/2)) / 2, absolute error < 1e-6.
#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    0.5 + 0.5 * tanh(0.5 * x)
}

/// [`tanh`] of every element.
#[inline]
pub fn tanh_in_place(v: &mut [f32]) {
    for x in v {
        *x = tanh(*x);
    }
}

/// [`sigmoid`] of every element.
#[inline]
pub fn sigmoid_in_place(v: &mut [f32]) {
    for x in v {
        *x = sigmoid(*x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_error(f: impl Fn(f32) -> f32, exact: impl Fn(f64) -> f64) -> (f64, f32) {
        let mut worst = (0.0f64, 0.0f32);
        // Dense near 0, then out to where both saturate.
        let mut x = -20.0f32;
        while x <= 20.0 {
            let e = (f64::from(f(x)) - exact(f64::from(x))).abs();
            if e > worst.0 {
                worst = (e, x);
            }
            x += 1.0 / 4096.0;
        }
        worst
    }

    #[test]
    fn tanh_is_within_1e_6_everywhere() {
        let (e, at) = max_error(tanh, f64::tanh);
        assert!(e < 1e-6, "tanh error {e:e} at {at}");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(50.0), 1.0);
        assert_eq!(tanh(-f32::MAX), -1.0);
    }

    #[test]
    fn sigmoid_is_within_1e_6_everywhere() {
        let (e, at) = max_error(sigmoid, |x| 1.0 / (1.0 + (-x).exp()));
        assert!(e < 1e-6, "sigmoid error {e:e} at {at}");
        assert_eq!(sigmoid(0.0), 0.5);
    }

    #[test]
    fn the_slice_forms_apply_the_scalar_functions() {
        let mut v = [-3.0f32, -0.5, 0.0, 0.25, 7.0];
        let mut w = v;
        tanh_in_place(&mut v);
        sigmoid_in_place(&mut w);
        for (i, x) in [-3.0f32, -0.5, 0.0, 0.25, 7.0].iter().enumerate() {
            assert_eq!(v[i], tanh(*x));
            assert_eq!(w[i], sigmoid(*x));
        }
    }
}
