//! The stratified percentile bootstrap: seeded, deterministic, resampling seeds within each
//! stratum.
//!
//! The determinism contract (what makes `summary.csv` reproducible by `merge`): the generator is
//! `ChaCha8Rng` seeded with SHA-256 of the caller's [`Key`]; for resample `b = 0 .. B`, for each
//! cell in argument order, for each stratum in name order, for each of its `n` positions in
//! turn, one index is drawn uniformly from `0 .. n` by [`index_below`] (Lemire's multiply-shift
//! with rejection, on `next_u64`). Nothing depends on the platform, the thread count or a
//! library's choice of integer-sampling algorithm.

use crate::estimate::{improvement_kernel, profile_kernel};
use crate::{Aggregate, StatsError, Strata};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use sha2::{Digest, Sha256};

/// Identifies one bootstrap: the cell and the metric (e.g.
/// `["nominal", "quantum__lr=0.01", "support_rate", "iqm"]`). Its SHA-256 seeds the resampling
/// generator, so one key always gives the same resamples, and different keys independent ones.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Key {
    seed: [u8; 32],
}

/// Domain separation for the key hash; changing it changes every interval.
const KEY_DOMAIN: &[u8] = b"qmdrl-stats bootstrap v1";

impl Key {
    /// From the parts that name the cell and metric. Each part is hashed with its length, so
    /// `["a/b", "c"]` and `["a", "b/c"]` are different keys.
    pub fn new<S: AsRef<str>>(parts: impl IntoIterator<Item = S>) -> Self {
        let mut h = Sha256::new();
        h.update(KEY_DOMAIN);
        for part in parts {
            let bytes = part.as_ref().as_bytes();
            h.update((bytes.len() as u64).to_le_bytes());
            h.update(bytes);
        }
        Key {
            seed: h.finalize().into(),
        }
    }

    /// The 32-byte ChaCha8 seed.
    pub fn seed(&self) -> [u8; 32] {
        self.seed
    }

    /// A fresh generator for this key.
    pub fn rng(&self) -> ChaCha8Rng {
        ChaCha8Rng::from_seed(self.seed)
    }
}

/// A uniform index in `0 .. n` (`n ≥ 1`): Lemire's nearly divisionless method, unbiased
/// (rejects the `2^64 mod n` low products that would favour some indices).
pub fn index_below(rng: &mut impl RngCore, n: usize) -> usize {
    let n = n as u64;
    let mut product = u128::from(rng.next_u64()) * u128::from(n);
    if (product as u64) < n {
        let threshold = n.wrapping_neg() % n;
        while (product as u64) < threshold {
            product = u128::from(rng.next_u64()) * u128::from(n);
        }
    }
    (product >> 64) as usize
}

/// A point estimate with its percentile-bootstrap confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The statistic on the original sample.
    pub estimate: f64,
    /// Lower end: the `(1 − confidence)/2` quantile of the bootstrap distribution.
    pub lower: f64,
    /// Upper end: the `(1 + confidence)/2` quantile.
    pub upper: f64,
}

/// The `p`-quantile (`p` clamped to \[0, 1\]) of ascending values, by linear interpolation
/// between the order statistics around position `(len − 1)·p` — numpy's default
/// `np.percentile`, which `rliable` (through `arch`) uses for percentile intervals. `None` for
/// no values.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = last as f64 * p.clamp(0.0, 1.0);
    let lo = (h.floor() as usize).min(last);
    let t = h - lo as f64;
    Some(match sorted.get(lo + 1) {
        Some(&next) if t > 0.0 => sorted[lo] + (next - sorted[lo]) * t,
        _ => sorted[lo],
    })
}

/// Percentile bootstrap settings: number of resamples and confidence level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bootstrap {
    resamples: usize,
    confidence: f64,
}

impl Default for Bootstrap {
    /// 10 000 resamples, 95 % (STUDIES.md).
    fn default() -> Self {
        Bootstrap {
            resamples: Self::RESAMPLES,
            confidence: Self::CONFIDENCE,
        }
    }
}

/// Buffers for one resample of each cell: `cells[c][s]` holds stratum `s` of cell `c`.
struct Resampler<'a> {
    sources: Vec<&'a [Vec<f64>]>,
    cells: Vec<Vec<Vec<f64>>>,
    rng: ChaCha8Rng,
}

impl<'a> Resampler<'a> {
    fn new(sources: Vec<&'a [Vec<f64>]>, key: &Key) -> Self {
        let cells = sources.iter().map(|c| c.to_vec()).collect();
        Resampler {
            sources,
            cells,
            rng: key.rng(),
        }
    }

    /// Draw the next resample into `self.cells` (the order of draws is the determinism contract).
    fn draw(&mut self) -> &[Vec<Vec<f64>>] {
        for (src, dst) in self.sources.iter().zip(&mut self.cells) {
            for (values, out) in src.iter().zip(dst.iter_mut()) {
                for slot in out.iter_mut() {
                    *slot = values[index_below(&mut self.rng, values.len())];
                }
            }
        }
        &self.cells
    }
}

impl Bootstrap {
    /// Default number of resamples (STUDIES.md).
    pub const RESAMPLES: usize = 10_000;
    /// Default confidence level.
    pub const CONFIDENCE: f64 = 0.95;

    /// Custom settings; errors unless `resamples ≥ 2` and `0 < confidence < 1`.
    pub fn new(resamples: usize, confidence: f64) -> Result<Self, StatsError> {
        if resamples < 2 {
            return Err(StatsError::Resamples(resamples));
        }
        if !(confidence > 0.0 && confidence < 1.0) {
            return Err(StatsError::Confidence(confidence));
        }
        Ok(Bootstrap {
            resamples,
            confidence,
        })
    }

    /// Number of resamples.
    pub fn resamples(&self) -> usize {
        self.resamples
    }

    /// Confidence level.
    pub fn confidence(&self) -> f64 {
        self.confidence
    }

    /// The quantile levels of the interval's ends: `α = (1 − confidence)/2` and `1 − α`
    /// (computed as `arch` does).
    pub fn levels(&self) -> (f64, f64) {
        let alpha = (1.0 - self.confidence) / 2.0;
        (alpha, 1.0 - alpha)
    }

    /// The interval from a bootstrap distribution (any order; sorted here).
    fn interval(&self, estimate: f64, mut replicates: Vec<f64>) -> Interval {
        replicates.sort_unstable_by(f64::total_cmp);
        let (lo, hi) = self.levels();
        // `Bootstrap::new` guarantees at least 2 replicates
        let at = |p| quantile_sorted(&replicates, p).unwrap_or(f64::NAN);
        Interval {
            estimate,
            lower: at(lo),
            upper: at(hi),
        }
    }

    /// Run the resampling loop over `sources` (one entry per cell), calling `statistic` on every
    /// resample; it writes `outputs` numbers. Returns one series of replicates per output.
    fn replicate(
        &self,
        sources: Vec<&[Vec<f64>]>,
        key: &Key,
        outputs: usize,
        mut statistic: impl FnMut(&[Vec<Vec<f64>>], &mut [f64]),
    ) -> Vec<Vec<f64>> {
        let mut resampler = Resampler::new(sources, key);
        let mut series = vec![Vec::with_capacity(self.resamples); outputs];
        let mut out = vec![0.0; outputs];
        for _ in 0..self.resamples {
            statistic(resampler.draw(), &mut out);
            for (s, &v) in series.iter_mut().zip(&out) {
                s.push(v);
            }
        }
        series
    }

    /// The bootstrap distribution of an aggregate of `x` (resamples in draw order).
    pub fn aggregate_replicates(&self, x: &Strata, aggregate: Aggregate, key: &Key) -> Vec<f64> {
        let mut scratch = Vec::with_capacity(x.total_len());
        let mut series = self.replicate(vec![x.samples()], key, 1, |cells, out| {
            out[0] = aggregate.kernel(&cells[0], &mut scratch);
        });
        series.pop().unwrap_or_default()
    }

    /// An aggregate (mean or IQM) of a cell with its stratified percentile interval.
    pub fn aggregate(&self, x: &Strata, aggregate: Aggregate, key: &Key) -> Interval {
        self.interval(
            aggregate.of(x),
            self.aggregate_replicates(x, aggregate, key),
        )
    }

    /// The bootstrap distribution of the probability of improvement of `x` over `y`: `x` and
    /// `y` are resampled independently, each within its strata (`rliable`'s
    /// `StratifiedIndependentBootstrap`).
    pub fn improvement_replicates(
        &self,
        x: &Strata,
        y: &Strata,
        key: &Key,
    ) -> Result<Vec<f64>, StatsError> {
        x.check_same_strata(y)?;
        let mut series = self.replicate(vec![x.samples(), y.samples()], key, 1, |cells, out| {
            out[0] = improvement_kernel(&cells[0], &cells[1]);
        });
        Ok(series.pop().unwrap_or_default())
    }

    /// Probability of improvement P(X > Y) with its percentile interval.
    pub fn improvement(&self, x: &Strata, y: &Strata, key: &Key) -> Result<Interval, StatsError> {
        let estimate = crate::probability_of_improvement(x, y)?;
        Ok(self.interval(estimate, self.improvement_replicates(x, y, key)?))
    }

    /// The performance profile of a cell with a percentile interval at every threshold (one
    /// resampling shared by all thresholds, as `rliable` does).
    pub fn profile(
        &self,
        x: &Strata,
        thresholds: &[f64],
        key: &Key,
    ) -> Result<Vec<Interval>, StatsError> {
        let estimates = crate::performance_profile(x, thresholds)?;
        let series = self.replicate(vec![x.samples()], key, thresholds.len(), |cells, out| {
            profile_kernel(&cells[0], thresholds, out);
        });
        Ok(estimates
            .into_iter()
            .zip(series)
            .map(|(e, s)| self.interval(e, s))
            .collect())
    }
}
