//! Statistics over seeds for QMDRL studies, by the standard of Agarwal et al., "Deep
//! Reinforcement Learning at the Edge of the Statistical Precipice" (NeurIPS 2021, the `rliable`
//! library): mean and interquartile mean (IQM), stratified percentile-bootstrap 95 % confidence
//! intervals, the probability of improvement P(X > Y) with its interval, and performance
//! profiles.
//!
//! What it is not: it knows nothing about runs, files, policies or scenarios — a caller turns
//! its runs into [`Sample`]s (one metric over seeds) and [`Strata`] (a cell's samples over
//! scenarios) and names each bootstrap with a [`Key`].
//!
//! Invariants it owns:
//! - **Deterministic.** An interval is a pure function of the values (in seed order), the
//!   [`Key`] and the [`Bootstrap`] settings: the generator is `ChaCha8Rng` seeded from SHA-256
//!   of the key, and the order of draws is fixed (see [`bootstrap`]). Sorting by seed happens in
//!   [`Sample::from_seeded`], so a merge of shards reproduces an unsharded summary.
//! - **`rliable`'s definitions**, operation by operation: `scipy.stats.trim_mean(x, 0.25)` for
//!   the IQM, mean of per-stratum means, Mann–Whitney U/(m·n) averaged over strata, the run-score
//!   distribution `mean(x > τ)`, numpy's linear-interpolation percentiles.
//! - **A reference path:** [`exact`] enumerates the exact bootstrap distribution for small
//!   samples; the Monte Carlo bootstrap is tested against it.
//!
//! ```
//! use stats::{Aggregate, Bootstrap, Key, Sample, Strata};
//! let quantum = Strata::from(Sample::from_seeded([(1, 0.81), (0, 0.78), (2, 0.80)])?);
//! let mlp = Strata::from(Sample::from_seeded([(0, 0.79), (1, 0.82), (2, 0.80)])?);
//! let bs = Bootstrap::default(); // 10 000 resamples, 95 %
//! let iqm = bs.aggregate(&quantum, Aggregate::Iqm, &Key::new(["nominal", "quantum", "support_rate", "iqm"]));
//! assert!(iqm.lower <= iqm.estimate && iqm.estimate <= iqm.upper);
//! let p = bs.improvement(&quantum, &mlp, &Key::new(["nominal", "quantum>mlp", "support_rate"]))?;
//! // of the 9 pairs, 0.81 beats 0.79 and 0.80, 0.80 beats 0.79 and ties 0.80, 0.78 beats none
//! assert_eq!(p.estimate, 3.5 / 9.0);
//! # Ok::<(), stats::StatsError>(())
//! ```

#![warn(missing_docs)]

pub mod bootstrap;
mod error;
mod estimate;
pub mod exact;
mod sample;

pub use bootstrap::{Bootstrap, Interval, Key, quantile_sorted};
pub use error::StatsError;
pub use estimate::{Aggregate, iqm, mean, performance_profile, probability_of_improvement};
pub use sample::{Sample, Strata};
