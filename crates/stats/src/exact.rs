//! The exact bootstrap distribution, by enumeration: the reference the Monte Carlo bootstrap
//! is tested against.
//!
//! A resample of a stratum of `n` values is determined, for a symmetric statistic (all of this
//! crate's are), by how often it draws each value: a vector of counts `k` with `Σk = n`, of
//! probability `n! / (∏ kᵢ! · nⁿ)` (multinomial). There are `C(2n − 1, n)` such vectors (126 for
//! n = 5, 92 378 for n = 10); strata and cells are independent, so the distribution over several
//! is the product. [`MAX_RESAMPLES`] bounds the work.

use crate::estimate::{improvement_kernel, profile_kernel};
use crate::{Aggregate, StatsError, Strata};

/// The most distinct resamples an enumeration may visit.
pub const MAX_RESAMPLES: u128 = 5_000_000;

/// A discrete distribution: atoms `(value, probability)` sorted by value, equal values merged.
#[derive(Debug, Clone, PartialEq)]
pub struct Distribution {
    atoms: Vec<(f64, f64)>,
}

/// Slack on cumulative probabilities, which are sums of rounded terms.
const CUMULATIVE_SLACK: f64 = 1e-12;

impl Distribution {
    /// The atoms `(value, probability)`, ascending by value.
    pub fn atoms(&self) -> &[(f64, f64)] {
        &self.atoms
    }

    /// P(T ≤ t).
    pub fn cdf(&self, t: f64) -> f64 {
        self.atoms
            .iter()
            .take_while(|(v, _)| *v <= t)
            .map(|(_, p)| p)
            .sum()
    }

    /// The `p`-quantile `inf { t : P(T ≤ t) ≥ p }` (`p` clamped to \[0, 1\]; the minimum for 0).
    pub fn quantile(&self, p: f64) -> f64 {
        let p = p.clamp(0.0, 1.0);
        let mut cumulative = 0.0;
        for &(v, q) in &self.atoms {
            cumulative += q;
            if cumulative >= p - CUMULATIVE_SLACK {
                return v;
            }
        }
        self.atoms.last().map_or(f64::NAN, |a| a.0)
    }

    fn from_weighted(mut atoms: Vec<(f64, f64)>) -> Self {
        atoms.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut merged: Vec<(f64, f64)> = Vec::with_capacity(atoms.len());
        for (v, p) in atoms {
            match merged.last_mut() {
                Some(last) if last.0 == v => last.1 += p,
                _ => merged.push((v, p)),
            }
        }
        Distribution { atoms: merged }
    }
}

/// Every distinct resample of one stratum: the resampled values (in index order) and the
/// resample's probability.
fn stratum_resamples(values: &[f64]) -> Vec<(Vec<f64>, f64)> {
    let n = values.len();
    let total = (n as f64).powi(n as i32);
    let mut out = Vec::new();
    let mut counts = vec![0usize; n];
    fill_counts(&mut counts, 0, n, &mut |counts| {
        let resample: Vec<f64> = counts
            .iter()
            .zip(values)
            .flat_map(|(&k, &v)| std::iter::repeat_n(v, k))
            .collect();
        out.push((resample, multinomial(counts) / total));
    });
    out
}

/// Visit every `counts` with `counts[from..]` summing to `left`.
fn fill_counts(counts: &mut [usize], from: usize, left: usize, visit: &mut impl FnMut(&[usize])) {
    if from == counts.len() - 1 {
        counts[from] = left;
        visit(counts);
        return;
    }
    for k in (0..=left).rev() {
        counts[from] = k;
        fill_counts(counts, from + 1, left - k, visit);
    }
}

/// `(Σk)! / ∏ k!` as a float (exact for the sizes enumerated here, n ≤ 12).
fn multinomial(counts: &[usize]) -> f64 {
    let mut coefficient = 1.0;
    let mut drawn = 0usize;
    for &k in counts {
        for j in 1..=k {
            drawn += 1;
            coefficient = coefficient * drawn as f64 / j as f64;
        }
    }
    coefficient.round()
}

/// `C(2n − 1, n)`, the number of distinct resamples of `n` values.
fn distinct_resamples(n: usize) -> u128 {
    let mut c: u128 = 1;
    for j in 0..n as u128 {
        c = c * (n as u128 + j) / (j + 1);
    }
    c
}

/// Enumerate the product of every stratum of every cell, calling `statistic` on each combined
/// resample (`cells[c][s]`, as the Monte Carlo bootstrap builds them).
fn enumerate(
    sources: &[&[Vec<f64>]],
    mut statistic: impl FnMut(&[Vec<Vec<f64>>]) -> f64,
) -> Result<Distribution, StatsError> {
    let count = sources
        .iter()
        .flat_map(|c| c.iter())
        .map(|s| distinct_resamples(s.len()))
        .try_fold(1u128, |acc, c| acc.checked_mul(c))
        .unwrap_or(u128::MAX);
    if count > MAX_RESAMPLES {
        return Err(StatsError::TooLargeToEnumerate {
            count,
            limit: MAX_RESAMPLES,
        });
    }
    // One list of resamples per (cell, stratum), walked like an odometer.
    let lists: Vec<Vec<(Vec<f64>, f64)>> = sources
        .iter()
        .flat_map(|c| c.iter())
        .map(|s| stratum_resamples(s))
        .collect();
    let mut cells: Vec<Vec<Vec<f64>>> = sources.iter().map(|c| c.to_vec()).collect();
    let mut digits = vec![0usize; lists.len()];
    let mut atoms = Vec::with_capacity(count as usize);
    loop {
        let mut probability = 1.0;
        let slots = cells.iter_mut().flat_map(|c| c.iter_mut());
        for ((slot, list), &d) in slots.zip(&lists).zip(&digits) {
            let (values, p) = &list[d];
            slot.clone_from(values);
            probability *= p;
        }
        atoms.push((statistic(&cells), probability));
        if !advance(&mut digits, &lists) {
            break;
        }
    }
    Ok(Distribution::from_weighted(atoms))
}

/// Next odometer position; `false` after the last.
fn advance(digits: &mut [usize], lists: &[Vec<(Vec<f64>, f64)>]) -> bool {
    for (d, list) in digits.iter_mut().zip(lists).rev() {
        *d += 1;
        if *d < list.len() {
            return true;
        }
        *d = 0;
    }
    false
}

/// The exact stratified bootstrap distribution of an aggregate of `x`.
pub fn aggregate(x: &Strata, aggregate: Aggregate) -> Result<Distribution, StatsError> {
    let mut scratch = Vec::new();
    enumerate(&[x.samples()], |cells| {
        aggregate.kernel(&cells[0], &mut scratch)
    })
}

/// The exact bootstrap distribution of the probability of improvement of `x` over `y`
/// (independent stratified resampling of both).
pub fn improvement(x: &Strata, y: &Strata) -> Result<Distribution, StatsError> {
    x.check_same_strata(y)?;
    enumerate(&[x.samples(), y.samples()], |cells| {
        improvement_kernel(&cells[0], &cells[1])
    })
}

/// The exact bootstrap distribution of the performance profile of `x` at one threshold.
pub fn profile_at(x: &Strata, threshold: f64) -> Result<Distribution, StatsError> {
    crate::estimate::check_thresholds(&[threshold])?;
    let mut out = [0.0];
    enumerate(&[x.samples()], |cells| {
        profile_kernel(&cells[0], &[threshold], &mut out);
        out[0]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_of_resamples_are_binomial_coefficients() {
        // C(2n − 1, n): 1, 3, 10, 35, 126 (OEIS A001700).
        for (n, want) in [(1, 1), (2, 3), (3, 10), (4, 35), (5, 126), (10, 92_378)] {
            assert_eq!(distinct_resamples(n), want, "n = {n}");
            if n <= 5 {
                let values: Vec<f64> = (0..n).map(|i| i as f64).collect();
                let list = stratum_resamples(&values);
                assert_eq!(list.len() as u128, want);
                let total: f64 = list.iter().map(|(_, p)| p).sum();
                assert!((total - 1.0).abs() < 1e-14, "n = {n}: {total}");
            }
        }
    }

    #[test]
    fn multinomial_coefficients() {
        // 3!/(1!1!1!) = 6, 3!/(2!1!) = 3, 10!/(5!5!) = 252, 4!/(2!2!) = 6
        for (counts, want) in [
            (&[1, 1, 1][..], 6.0),
            (&[2, 1, 0][..], 3.0),
            (&[5, 5][..], 252.0),
            (&[0, 2, 2, 0][..], 6.0),
        ] {
            assert_eq!(multinomial(counts), want, "{counts:?}");
        }
    }
}
