//! Point estimates: mean, IQM, probability of improvement, performance profiles.
//!
//! Each has a kernel on raw strata (`&[Vec<f64>]`, one vector per stratum) that the bootstrap
//! and the exact enumeration call on every resample, and a public form on validated
//! [`Strata`]. Definitions follow `rliable` (Agarwal et al., NeurIPS 2021), operation by
//! operation, so that point estimates agree with it to the last bit whenever the sums are exact.

use crate::{StatsError, Strata};

/// How a cell's values over seeds (and strata) are summarised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Aggregate {
    /// Mean over strata of each stratum's mean (`rliable.metrics.aggregate_mean`); with equal
    /// stratum sizes this is the mean of all values.
    Mean,
    /// Interquartile mean of all values pooled over strata:
    /// `scipy.stats.trim_mean(x, 0.25)` (`rliable.metrics.aggregate_iqm`) — sort, drop
    /// `⌊n/4⌋` values at each end, average the rest (the middle 3 of 5, 6 of 10; all of 3).
    Iqm,
}

impl Aggregate {
    /// Short lower-case name (`mean`, `iqm`), for keys and column names.
    pub fn name(self) -> &'static str {
        match self {
            Aggregate::Mean => "mean",
            Aggregate::Iqm => "iqm",
        }
    }

    /// The point estimate of a cell.
    pub fn of(self, x: &Strata) -> f64 {
        self.kernel(x.samples(), &mut Vec::new())
    }

    /// The kernel: `scratch` is reused between calls (the IQM sorts a pooled copy).
    pub(crate) fn kernel(self, strata: &[Vec<f64>], scratch: &mut Vec<f64>) -> f64 {
        match self {
            Aggregate::Mean => mean_of_means(strata),
            Aggregate::Iqm => pooled_iqm(strata, scratch),
        }
    }
}

/// Sum left to right, divided by the count.
fn mean_of(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

fn mean_of_means(strata: &[Vec<f64>]) -> f64 {
    let means: f64 = strata.iter().map(|s| mean_of(s)).sum();
    means / strata.len() as f64
}

fn pooled_iqm(strata: &[Vec<f64>], scratch: &mut Vec<f64>) -> f64 {
    scratch.clear();
    for s in strata {
        scratch.extend_from_slice(s);
    }
    trimmed_mean_quarter(scratch)
}

/// `scipy.stats.trim_mean(values, 0.25)`: sorts `values` in place, then averages
/// `values[⌊n/4⌋ .. n − ⌊n/4⌋]`. `n/4` in integers equals scipy's `int(0.25 * n)`.
fn trimmed_mean_quarter(values: &mut [f64]) -> f64 {
    values.sort_unstable_by(f64::total_cmp);
    let cut = values.len() / 4;
    mean_of(&values[cut..values.len() - cut])
}

/// The interquartile mean of one list of values (`None` when empty), with
/// `scipy.stats.trim_mean(x, 0.25)` semantics (see [`Aggregate::Iqm`]).
pub fn iqm(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    Some(trimmed_mean_quarter(&mut values.to_vec()))
}

/// The mean of one list of values (`None` when empty).
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| mean_of(values))
}

/// Probability of improvement of cell `x` over cell `y`: per stratum,
/// P(X > Y) = mean over all pairs (x, y) of \[x > y\] + ½·\[x = y\] (the Mann–Whitney U
/// statistic over m·n), averaged over strata (`rliable.metrics.probability_of_improvement`).
/// Errors unless both cells cover the same strata.
pub fn probability_of_improvement(x: &Strata, y: &Strata) -> Result<f64, StatsError> {
    x.check_same_strata(y)?;
    Ok(improvement_kernel(x.samples(), y.samples()))
}

pub(crate) fn improvement_kernel(x: &[Vec<f64>], y: &[Vec<f64>]) -> f64 {
    let per_stratum: f64 = x
        .iter()
        .zip(y)
        .map(|(xs, ys)| pairwise_improvement(xs, ys))
        .sum();
    per_stratum / x.len() as f64
}

/// Mean over all pairs of \[x > y\] + ½·\[x = y\].
fn pairwise_improvement(xs: &[f64], ys: &[f64]) -> f64 {
    let mut u = 0.0;
    for &x in xs {
        for &y in ys {
            if x > y {
                u += 1.0;
            } else if x == y {
                u += 0.5;
            }
        }
    }
    u / (xs.len() * ys.len()) as f64
}

/// The performance profile (run-score distribution) of a cell: for each threshold τ, the
/// fraction of all its runs, pooled over strata, whose value is strictly above τ
/// (`rliable.library.create_performance_profile`, `np.mean(scores > tau)`).
pub fn performance_profile(x: &Strata, thresholds: &[f64]) -> Result<Vec<f64>, StatsError> {
    check_thresholds(thresholds)?;
    let mut out = vec![0.0; thresholds.len()];
    profile_kernel(x.samples(), thresholds, &mut out);
    Ok(out)
}

pub(crate) fn check_thresholds(thresholds: &[f64]) -> Result<(), StatsError> {
    match thresholds.iter().find(|t| !t.is_finite()) {
        Some(&t) => Err(StatsError::Threshold(t)),
        None => Ok(()),
    }
}

pub(crate) fn profile_kernel(strata: &[Vec<f64>], thresholds: &[f64], out: &mut [f64]) {
    let total: usize = strata.iter().map(Vec::len).sum();
    for (o, &tau) in out.iter_mut().zip(thresholds) {
        let above = strata.iter().flatten().filter(|&&v| v > tau).count();
        *o = above as f64 / total as f64;
    }
}
