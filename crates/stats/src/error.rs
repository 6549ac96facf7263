//! The crate's one error type.

/// What can be wrong with the input of a statistic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StatsError {
    /// A sample with no value: every stratum needs at least one run.
    #[error("an empty sample: every stratum needs at least one value")]
    EmptySample,
    /// A cell with no stratum.
    #[error("no stratum: a cell needs at least one scenario's sample")]
    NoStrata,
    /// NaN or ±∞ for a seed.
    #[error("seed {seed}: the value {value} is not finite")]
    NonFiniteSeed {
        /// The run seed.
        seed: u64,
        /// The value given for it.
        value: f64,
    },
    /// NaN or ±∞ at a position of an ordered sample.
    #[error("value #{index} (0-based) is {value}, not a finite number")]
    NonFiniteValue {
        /// 0-based position in the ordered sample.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Two values for one seed.
    #[error("seed {0} appears twice in one sample")]
    DuplicateSeed(u64),
    /// Two samples for one stratum name.
    #[error("stratum `{0}` appears twice")]
    DuplicateStratum(String),
    /// Two cells compared over different strata.
    #[error(
        "the two cells cover different strata ({x:?} vs {y:?}); a comparison needs the same scenarios on both sides"
    )]
    StrataDiffer {
        /// Stratum names of the first cell.
        x: Vec<String>,
        /// Stratum names of the second cell.
        y: Vec<String>,
    },
    /// A confidence level outside (0, 1).
    #[error("confidence level {0}: expected a number strictly between 0 and 1, e.g. 0.95")]
    Confidence(f64),
    /// Fewer than two bootstrap resamples.
    #[error("{0} bootstrap resamples: at least 2 are needed")]
    Resamples(usize),
    /// A NaN or infinite performance-profile threshold.
    #[error("performance-profile threshold {0} is not a finite number")]
    Threshold(f64),
    /// An exact bootstrap enumeration that would take too long.
    #[error(
        "the exact bootstrap distribution has {count} distinct resamples, more than the limit of {limit}"
    )]
    TooLargeToEnumerate {
        /// Number of distinct resamples (product over strata of C(2n − 1, n)).
        count: u128,
        /// The limit.
        limit: u128,
    },
}
