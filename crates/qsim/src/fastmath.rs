//! Batched `sin` / `cos` for the per-sample encoder angles: Cody–Waite reduction by π/2
//! and Taylor polynomials on [−π/4, π/4], written branch-free so the loop vectorises.
//! Plain IEEE additions and multiplications only (no FMA), so results are identical on
//! every x86-64. Accurate to a few ulp for |x| ≤ 1e5; larger or non-finite arguments fall
//! back to `f64::sin_cos`.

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

/// `sin(r), cos(r)` for |r| ≤ π/4 (Taylor terms up to r^15 and r^16; truncation < 5e-17).
#[inline(always)]
fn poly(r: f64) -> (f64, f64) {
    let z = r * r;
    let s = 1.0
        + z * (-1.0 / 6.0
            + z * (1.0 / 120.0
                + z * (-1.0 / 5040.0
                    + z * (1.0 / 362_880.0
                        + z * (-1.0 / 39_916_800.0
                            + z * (1.0 / 6_227_020_800.0 + z * (-1.0 / 1_307_674_368_000.0)))))));
    let c = 1.0
        + z * (-0.5
            + z * (1.0 / 24.0
                + z * (-1.0 / 720.0
                    + z * (1.0 / 40_320.0
                        + z * (-1.0 / 3_628_800.0
                            + z * (1.0 / 479_001_600.0
                                + z * (-1.0 / 87_178_291_200.0
                                    + z * (1.0 / 20_922_789_888_000.0))))))));
    (r * s, c)
}

#[inline(always)]
fn sin_cos_reduced(x: f64) -> (f64, f64) {
    let k = (x * FRAC_2_PI + ROUND) - ROUND;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let (s, c) = poly(r);
    let q = (k as i64) & 3;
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
            let (s, c) = x[i].sin_cos();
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
