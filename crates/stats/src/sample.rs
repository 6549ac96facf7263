//! Validated inputs: one metric over seeds ([`Sample`]), and a cell's samples over scenarios
//! ([`Strata`]).

use crate::StatsError;

/// The values of one metric over the seeds of one cell, in seed order.
///
/// The order matters only for determinism: the bootstrap draws indices into this list, so the
/// same runs must always be listed in the same order. [`Sample::from_seeded`] sorts by seed;
/// [`Sample::from_ordered`] trusts the caller's order.
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    values: Vec<f64>,
}

impl Sample {
    /// From `(seed, value)` pairs in any order: sorted by seed. Errors on no pairs, a repeated
    /// seed or a non-finite value.
    pub fn from_seeded(pairs: impl IntoIterator<Item = (u64, f64)>) -> Result<Self, StatsError> {
        let mut pairs: Vec<(u64, f64)> = pairs.into_iter().collect();
        pairs.sort_by_key(|&(seed, _)| seed);
        if let Some(w) = pairs.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(StatsError::DuplicateSeed(w[0].0));
        }
        if let Some(&(seed, value)) = pairs.iter().find(|(_, v)| !v.is_finite()) {
            return Err(StatsError::NonFiniteSeed { seed, value });
        }
        Self::nonempty(pairs.into_iter().map(|(_, v)| v).collect())
    }

    /// From values already in a fixed order (e.g. by seed). Errors on no values or a
    /// non-finite value.
    pub fn from_ordered(values: impl Into<Vec<f64>>) -> Result<Self, StatsError> {
        let values = values.into();
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(StatsError::NonFiniteValue { index, value });
        }
        Self::nonempty(values)
    }

    fn nonempty(values: Vec<f64>) -> Result<Self, StatsError> {
        if values.is_empty() {
            return Err(StatsError::EmptySample);
        }
        Ok(Sample { values })
    }

    /// The values, in seed order.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Number of values (at least 1).
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Always `false`: a sample has at least one value.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }
}

/// One cell's samples over strata (scenarios), kept in stratum-name order.
///
/// Aggregates pool the strata (see [`crate::Aggregate`]); the bootstrap resamples every
/// stratum separately with its own size, as `rliable`'s stratified bootstrap does. A cell on
/// one scenario is one stratum ([`Strata::single`] or `From<Sample>`).
#[derive(Debug, Clone, PartialEq)]
pub struct Strata {
    names: Vec<String>,
    samples: Vec<Vec<f64>>,
}

impl Strata {
    /// From `(stratum name, sample)` pairs in any order; errors on none or a repeated name.
    pub fn new<S: Into<String>>(
        strata: impl IntoIterator<Item = (S, Sample)>,
    ) -> Result<Self, StatsError> {
        let mut strata: Vec<(String, Sample)> =
            strata.into_iter().map(|(n, s)| (n.into(), s)).collect();
        if strata.is_empty() {
            return Err(StatsError::NoStrata);
        }
        strata.sort_by(|a, b| a.0.cmp(&b.0));
        if let Some(w) = strata.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(StatsError::DuplicateStratum(w[0].0.clone()));
        }
        let (names, samples) = strata.into_iter().map(|(n, s)| (n, s.values)).unzip();
        Ok(Strata { names, samples })
    }

    /// One unnamed stratum (name `""`). Cells compared with each other must be built the same
    /// way: an unnamed stratum does not match one named `nominal`.
    pub fn single(sample: Sample) -> Self {
        Strata {
            names: vec![String::new()],
            samples: vec![sample.values],
        }
    }

    /// Stratum names, sorted.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Each stratum's values (in seed order), in name order.
    pub fn samples(&self) -> &[Vec<f64>] {
        &self.samples
    }

    /// Total number of values over all strata.
    pub fn total_len(&self) -> usize {
        self.samples.iter().map(Vec::len).sum()
    }

    /// Error unless `other` has the same stratum names.
    pub(crate) fn check_same_strata(&self, other: &Strata) -> Result<(), StatsError> {
        if self.names == other.names {
            Ok(())
        } else {
            Err(StatsError::StrataDiffer {
                x: self.names.clone(),
                y: other.names.clone(),
            })
        }
    }
}

impl From<Sample> for Strata {
    fn from(sample: Sample) -> Self {
        Strata::single(sample)
    }
}
