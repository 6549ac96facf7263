//! Batched `sin` / `cos` for the per-sample encoder angles: Cody–Waite reduction by π/2
//! and Taylor polynomials on [−π/4, π/4], written branch-free so the loop vectorises.
//! Plain IEEE additions and multiplications only (no FMA), so results are identical on
//! every x86-64. Accurate to a few ulp for |x| ≤ 1e5; larger or non-finite arguments fall
//! back to `libm::sincos` (pure Rust, so also identical everywhere; glibc's `sin`/`cos` pick
//! FMA variants at load time and are not).

use std::f64::consts::FRAC_2_PI;

// π/2 split into three parts (Cephes' DP1..DP3 for π/4, doubled): the first has 24
// significant bits so `k · P1` is exact for |k| < 2^29.
#[allow(clippy::excessive_precision)]
const P1: f64 = 1.570_796_251_296_997_070_31;
#[allow(clippy::excessive_precision)]
const P2: f64 = 7.549_789_415_861_596_353_36e-8;
#[allow(clippy::excessive_precision)]
const P3: f64 = 5.390_302_858_158_119_052_90e-15;
/// 1.5 · 2^52: adding and subtracting it rounds to the nearest integer.
const ROUND: f64 = 6_755_399_441_055_744.0;
const LIMIT: f64 = 1e5;

/// `sin(r), cos(r)` for |r| ≤ π/4: Cephes' minimax polynomials (`sin.c`, `sincof` and
/// `coscof`), about 1 ulp on the interval.
#[allow(clippy::excessive_precision)]
#[inline(always)]
fn poly(r: f64) -> (f64, f64) {
    let z = r * r;
    let ps = ((((1.589_623_015_765_465_680_60e-10 * z - 2.505_074_776_285_780_728_66e-8) * z
        + 2.755_731_362_138_572_452_13e-6)
        * z
        - 1.984_126_982_958_953_859_96e-4)
        * z
        + 8.333_333_333_322_118_588_78e-3)
        * z
        - 1.666_666_666_666_663_072_95e-1;
    let pc = ((((-1.135_853_652_138_768_173_00e-11 * z + 2.087_570_084_197_473_167_78e-9) * z
        - 2.755_731_417_929_673_881_12e-7)
        * z
        + 2.480_158_728_885_170_453_48e-5)
        * z
        - 1.388_888_888_887_305_641_16e-3)
        * z
        + 4.166_666_666_666_659_292_18e-2;
    (r + r * z * ps, 1.0 - 0.5 * z + z * z * pc)
}

#[inline(always)]
fn sin_cos_reduced(x: f64) -> (f64, f64) {
    let k = (x * FRAC_2_PI + ROUND) - ROUND;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let (s, c) = poly(r);
    let q = (k as i32) & 3;
    let (s1, c1) = if q & 1 == 1 { (c, -s) } else { (s, c) };
    if q & 2 == 2 { (-s1, -c1) } else { (s1, c1) }
}

/// Writes `sin(x[i])` and `cos(x[i])` for every `i` (all slices of equal length).
pub(crate) fn sin_cos(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    let n = x.len();
    let (sin, cos) = (&mut sin[..n], &mut cos[..n]);
    if x.iter().all(|v| v.abs() <= LIMIT) {
        for i in 0..n {
            let (s, c) = sin_cos_reduced(x[i]);
            sin[i] = s;
            cos[i] = c;
        }
    } else {
        for i in 0..n {
            let (s, c) = libm::sincos(x[i]);
            sin[i] = s;
            cos[i] = c;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_std_to_a_few_ulp() {
        let xs: Vec<f64> = (-200_000..=200_000)
            .map(|i| i as f64 * 1e-3 * std::f64::consts::E)
            .collect();
        let mut s = vec![0.0; xs.len()];
        let mut c = vec![0.0; xs.len()];
        sin_cos(&xs, &mut s, &mut c);
        for (i, &x) in xs.iter().enumerate() {
            let (rs, rc) = x.sin_cos();
            assert!((s[i] - rs).abs() < 4e-16, "sin {x}: {} vs {rs}", s[i]);
            assert!((c[i] - rc).abs() < 4e-16, "cos {x}: {} vs {rc}", c[i]);
        }
        // Multiples of π/2 land on the right quadrant.
        let q: Vec<f64> = (-8..=8)
            .map(|k| k as f64 * std::f64::consts::FRAC_PI_2)
            .collect();
        let (mut s, mut c) = (vec![0.0; q.len()], vec![0.0; q.len()]);
        sin_cos(&q, &mut s, &mut c);
        for (i, x) in q.iter().enumerate() {
            assert!((s[i] - x.sin()).abs() < 1e-15 && (c[i] - x.cos()).abs() < 1e-15);
        }
        // Large and non-finite arguments use the fallback.
        let big = [1e9, f64::NAN];
        let (mut s, mut c) = ([0.0; 2], [0.0; 2]);
        sin_cos(&big, &mut s, &mut c);
        assert_eq!(s[0], 1e9f64.sin());
        assert!(s[1].is_nan() && c[1].is_nan());
    }
}
