//! Helpers shared by the integration tests: the Monte Carlo tolerance band, and finding Python.

#![allow(dead_code)]

use stats::exact::Distribution;
use std::path::PathBuf;

/// Failure probability allowed per side of a band.
pub const DELTA: f64 = 1e-6;

/// How far the fraction of `b` Monte Carlo replicates at or below a point may stray from its
/// exact probability `q`, for `q` within 0.03 of `level`: Bernstein's inequality,
/// P(|F̂ − q| ≥ ε) ≤ 2·exp(−b·ε² / (2σ² + 2ε/3)) with σ² = q(1 − q) bounded on that range,
/// solved for ε at failure probability [`DELTA`], plus 2/b for the interpolation between the
/// two order statistics around position (b − 1)·level.
pub fn level_tolerance(level: f64, b: usize) -> f64 {
    let p = level.min(1.0 - level);
    let sigma2 = ((p + 0.03) * (1.0 - p + 0.03)).min(0.25);
    let l = (2.0 / DELTA).ln();
    let b = b as f64;
    let eps = l / (3.0 * b) + ((l / (3.0 * b)).powi(2) + 2.0 * sigma2 * l / b).sqrt() + 2.0 / b;
    assert!(
        eps <= 0.03,
        "the variance bound assumes ε ≤ 0.03, got {eps}"
    );
    eps
}

/// The values a Monte Carlo `level`-quantile of `b` replicates lies between, with probability at
/// least 1 − 2·[`DELTA`]: the exact quantiles at `level ∓ ε` ([`level_tolerance`]). If the
/// replicate fraction at every point is within ε of the exact CDF, the order statistics around
/// (b − 1)·level lie in this band.
pub fn band(dist: &Distribution, level: f64, b: usize) -> (f64, f64) {
    let eps = level_tolerance(level, b);
    (dist.quantile(level - eps), dist.quantile(level + eps))
}

/// Assert that a Monte Carlo interval end lies in the band of the exact distribution.
pub fn assert_in_band(dist: &Distribution, value: f64, level: f64, b: usize, what: &str) {
    let (lo, hi) = band(dist, level, b);
    let slack = 1e-12 * (1.0 + lo.abs().max(hi.abs()));
    assert!(
        lo - slack <= value && value <= hi + slack,
        "{what}: {value} outside the exact band [{lo}, {hi}] of the {level}-quantile (exact {})",
        dist.quantile(level)
    );
}

/// The workspace root ([`testkit::workspace`]).
pub fn workspace() -> PathBuf {
    testkit::workspace()
}

/// A Python interpreter that can `import rliable` ([`testkit::python_with`]).
pub fn python_with_rliable() -> Option<PathBuf> {
    testkit::python_with(
        "rliable.library, rliable.metrics",
        "set up: python3 -m venv .venv && .venv/bin/pip install rliable",
    )
}
