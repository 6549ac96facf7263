//! Finite shots from a measurement distribution: a multinomial draw by successive binomials
//! (one uniform number per basis state, whatever the shot count), with a readout error that
//! flips each shot's bit of wire `k` independently (0 → 1 with probability `P(1|0)`, 1 → 0 with
//! `P(0|1)`).

use crate::channel::Readout;
use crate::kernels::mask;

/// A binomial `Bin(n, p)` draw from one uniform number: the probability masses are laid out
/// from the mode outwards (mode, mode+1, mode−1, mode+2, …) and the first one whose running
/// sum exceeds `u` is returned — a valid inversion in that order, `O(√(n p (1 − p)))` steps.
/// Transcendentals come from `libm`, so the draw is the same on every machine.
pub(crate) fn binomial<R: rand::Rng + ?Sized>(n: u64, p: f64, rng: &mut R) -> u64 {
    if n == 0 || p <= 0.0 {
        return 0;
    }
    if p >= 1.0 {
        return n;
    }
    let u: f64 = rng.random::<f64>();
    let nf = n as f64;
    let m = ((nf + 1.0) * p).floor().min(nf) as u64;
    let mf = m as f64;
    let ln_pm = libm::lgamma(nf + 1.0) - libm::lgamma(mf + 1.0) - libm::lgamma(nf - mf + 1.0)
        + mf * libm::log(p)
        + (nf - mf) * libm::log1p(-p);
    let pm = libm::exp(ln_pm);
    let odds = p / (1.0 - p);
    let mut acc = pm;
    if u < acc {
        return m;
    }
    let (mut lo, mut hi, mut plo, mut phi) = (m, m, pm, pm);
    loop {
        let (up, down) = (hi < n, lo > 0);
        if !up && !down {
            return m; // u beyond the rounded total mass: the mode
        }
        if up {
            phi *= (n - hi) as f64 / (hi + 1) as f64 * odds;
            hi += 1;
            acc += phi;
            if u < acc {
                return hi;
            }
        }
        if down {
            plo *= lo as f64 / (n - lo + 1) as f64 / odds;
            lo -= 1;
            acc += plo;
            if u < acc {
                return lo;
            }
        }
    }
}

/// Flips the bit of wire `k` of the distribution `probs` (`2^n` entries) as `readout` says:
/// the distribution of the measured outcomes under readout error.
pub(crate) fn apply_readout(probs: &mut [f64], n: usize, readout: &Readout) {
    for k in 0..readout.n_wires() {
        let (up, down) = (readout.p1_given_0(k), readout.p0_given_1(k));
        if up == 0.0 && down == 0.0 {
            continue;
        }
        let bit = mask(n, k);
        for x in 0..probs.len() {
            if x & bit != 0 {
                continue;
            }
            let (p0, p1) = (probs[x], probs[x | bit]);
            probs[x] = (1.0 - up) * p0 + down * p1;
            probs[x | bit] = up * p0 + (1.0 - down) * p1;
        }
    }
}

/// The `shots`-shot estimate of `⟨Z_k⟩` for every wire into `out` (length `n`), drawn from
/// `probs` (`2^n` non-negative weights, not necessarily normalised; overwritten with the
/// readout-flipped distribution). Negative weights (rounding of a density matrix's
/// diagonal) count as 0.
pub(crate) fn sample_expval<R: rand::Rng + ?Sized>(
    probs: &mut [f64],
    n: usize,
    shots: u32,
    readout: &Readout,
    rng: &mut R,
    out: &mut [f64],
) {
    for p in probs.iter_mut() {
        *p = p.max(0.0);
    }
    apply_readout(probs, n, readout);
    let dim = probs.len();
    let mut mass: f64 = probs.iter().sum();
    let mut left = u64::from(shots);
    out[..n].fill(0.0);
    for (x, &px) in probs.iter().enumerate() {
        if left == 0 {
            break;
        }
        let c = if x + 1 == dim {
            left
        } else {
            let q = if mass > 0.0 {
                (px / mass).min(1.0)
            } else {
                1.0
            };
            binomial(left, q, rng)
        };
        left -= c;
        mass -= px;
        if c > 0 {
            let cf = c as f64;
            for (k, o) in out[..n].iter_mut().enumerate() {
                if x & mask(n, k) == 0 {
                    *o += cf;
                } else {
                    *o -= cf;
                }
            }
        }
    }
    for o in &mut out[..n] {
        *o /= f64::from(shots);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Mean and variance of many draws match n·p and n·p·(1 − p) (5 standard errors).
    #[test]
    fn binomial_moments() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for &(n, p) in &[
            (1u64, 0.3),
            (10, 0.5),
            (1024, 0.01),
            (1024, 0.73),
            (100_000, 0.2),
        ] {
            let reps = 20_000;
            let (mut s, mut s2) = (0.0, 0.0);
            for _ in 0..reps {
                let k = binomial(n, p, &mut rng) as f64;
                assert!(k <= n as f64);
                s += k;
                s2 += k * k;
            }
            let r = reps as f64;
            let mean = s / r;
            let var = s2 / r - mean * mean;
            let (m0, v0) = (n as f64 * p, n as f64 * p * (1.0 - p));
            assert!(
                (mean - m0).abs() < 5.0 * (v0 / r).sqrt(),
                "{n} {p}: mean {mean}"
            );
            assert!(
                (var - v0).abs() < 5.0 * (2.0 / r).sqrt() * v0,
                "{n} {p}: var {var}"
            );
        }
    }

    /// The exact pmf: for Bin(4, 0.3) the empirical frequencies match C(4,k) 0.3^k 0.7^(4−k).
    #[test]
    fn binomial_pmf_small() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let reps = 200_000;
        let mut counts = [0usize; 5];
        for _ in 0..reps {
            counts[binomial(4, 0.3, &mut rng) as usize] += 1;
        }
        let pmf = [0.2401, 0.4116, 0.2646, 0.0756, 0.0081];
        for k in 0..5 {
            let f = counts[k] as f64 / reps as f64;
            let se = (pmf[k] * (1.0 - pmf[k]) / reps as f64).sqrt();
            assert!((f - pmf[k]).abs() < 5.0 * se, "k {k}: {f} vs {}", pmf[k]);
        }
    }

    #[test]
    fn edge_probabilities() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        assert_eq!(binomial(50, 0.0, &mut rng), 0);
        assert_eq!(binomial(50, 1.0, &mut rng), 50);
        assert_eq!(binomial(0, 0.5, &mut rng), 0);
    }

    /// Readout flips on a point mass give the product distribution of independent flips.
    #[test]
    fn readout_flip_distribution() {
        // |10⟩ (index 2 on 2 wires), flips 0.1 on wire 0 and 0.2 on wire 1.
        let mut p = [0.0, 0.0, 1.0, 0.0];
        apply_readout(&mut p, 2, &Readout::per_wire(&[0.1, 0.2]).expect("valid"));
        let want = [0.1 * 0.8, 0.1 * 0.2, 0.9 * 0.8, 0.9 * 0.2];
        for k in 0..4 {
            assert!((p[k] - want[k]).abs() < 1e-15);
        }
    }

    /// Asymmetric flips: a 1 on a wire reads 0 with `P(0|1)`, a 0 reads 1 with `P(1|0)`.
    #[test]
    fn asymmetric_readout_distribution() {
        // wire 0: P(1|0) 0.3, P(0|1) 0.1; wire 1: P(1|0) 0.2, P(0|1) 0.4; index = 2·bit0 + bit1
        let ro = Readout::asymmetric(&[0.3, 0.2], &[0.1, 0.4]).expect("valid");
        let read = |state: usize| {
            let mut p = [0.0; 4];
            p[state] = 1.0;
            apply_readout(&mut p, 2, &ro);
            p
        };
        // |10⟩: wire 0 reads 1 w.p. 0.9, wire 1 reads 1 w.p. 0.2
        // |01⟩: wire 0 reads 1 w.p. 0.3, wire 1 reads 1 w.p. 0.6
        let cases = [
            (2, [0.1 * 0.8, 0.1 * 0.2, 0.9 * 0.8, 0.9 * 0.2]),
            (1, [0.7 * 0.4, 0.7 * 0.6, 0.3 * 0.4, 0.3 * 0.6]),
        ];
        for (state, want) in cases {
            let p = read(state);
            for k in 0..4 {
                assert!(
                    (p[k] - want[k]).abs() < 1e-15,
                    "{state} → {k}: {p:?} vs {want:?}"
                );
            }
        }
    }
}
