//! Action selection: greedy, ε-greedy with the linear schedule of TRAINING.md, and Boltzmann
//! sampling of the softmax.
//!
//! Invariant: Boltzmann's `exp` is the pure-Rust `libm` crate's, never std's (glibc picks
//! FMA variants at load time, so std's value may differ across x86-64 CPUs); results are
//! bit-identical on any x86-64.

use qpolicy::greedy_action;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Linear ε schedule: `ε_e = start − (start − end) · min(1, e / (fraction · E))`.
///
/// The defaults (1.0 → 0.05 over the first half) give TRAINING.md's
/// `ε_e = 1 − 0.95 · min(1, e / (E/2))`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpsilonSchedule {
    /// ε at epoch 0.
    pub start: f64,
    /// ε after the decay.
    pub end: f64,
    /// Fraction of the run's epochs over which ε decays.
    pub fraction: f64,
}

impl Default for EpsilonSchedule {
    fn default() -> Self {
        Self {
            start: 1.0,
            end: 0.05,
            fraction: 0.5,
        }
    }
}

impl EpsilonSchedule {
    /// ε for epoch `epoch` of a run of `total` epochs (real division, clamped to the decay).
    pub fn epsilon(&self, epoch: usize, total: usize) -> f64 {
        let span = self.fraction * total as f64;
        let progress = if span > 0.0 {
            (epoch as f64 / span).min(1.0)
        } else {
            1.0
        };
        self.start - (self.start - self.end) * progress
    }
}

/// How a drone explores during training.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Exploration {
    /// With probability ε a uniformly random action, otherwise the greedy one.
    EpsilonGreedy {
        /// The ε schedule.
        #[serde(default)]
        schedule: EpsilonSchedule,
    },
    /// Sample from `softmax(Q / temperature)`.
    Boltzmann {
        /// Softmax temperature (> 0).
        temperature: f64,
    },
}

impl Default for Exploration {
    fn default() -> Self {
        Exploration::EpsilonGreedy {
            schedule: EpsilonSchedule::default(),
        }
    }
}

impl Exploration {
    /// The ε logged for an epoch (0 for Boltzmann, which has none).
    pub fn epsilon(&self, epoch: usize, total: usize) -> f64 {
        match self {
            Exploration::EpsilonGreedy { schedule } => schedule.epsilon(epoch, total),
            Exploration::Boltzmann { .. } => 0.0,
        }
    }

    /// Pick an exploring action from action values `values`, given this epoch's `epsilon`.
    ///
    /// RNG use is fixed: ε-greedy draws one `f64` and, when exploring, one
    /// `random_range(0..A)`; Boltzmann draws one `f64` and inverts the CDF. `scratch` must
    /// have length `values.len()` (it holds the probabilities).
    pub fn select(
        &self,
        values: &[f64],
        epsilon: f64,
        rng: &mut dyn rand::RngCore,
        scratch: &mut [f64],
    ) -> usize {
        match *self {
            Exploration::EpsilonGreedy { .. } => {
                let u: f64 = rng.random();
                if u < epsilon {
                    rng.random_range(0..values.len().max(1))
                } else {
                    greedy_action(values)
                }
            }
            Exploration::Boltzmann { temperature } => {
                // softmax(Q / T), computed stably in `scratch` (max subtracted first)
                let n = values.len().min(scratch.len());
                let max = values[..n]
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max);
                let mut sum = 0.0;
                for (s, v) in scratch[..n].iter_mut().zip(values) {
                    *s = libm::exp((v - max) / temperature);
                    sum += *s;
                }
                let u: f64 = rng.random();
                sample_index(&scratch[..n], u * sum)
            }
        }
    }
}

/// Inverse-CDF draw over unnormalised weights: the first index whose cumulative weight
/// exceeds `u ∈ [0, Σ w)` (the last index when rounding leaves the sum below `u`).
fn sample_index(probs: &[f64], u: f64) -> usize {
    let mut acc = 0.0;
    for (i, p) in probs.iter().enumerate() {
        acc += p;
        if u < acc {
            return i;
        }
    }
    probs.len().saturating_sub(1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use qpolicy::softmax;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn schedule_matches_training_md() {
        let s = EpsilonSchedule::default();
        let e_total = 1000;
        for e in [0usize, 1, 100, 499, 500, 501, 999] {
            // TRAINING.md: ε_e = 1 − 0.95 · min(1, e / (E/2))
            let want = 1.0 - 0.95 * (e as f64 / (e_total as f64 / 2.0)).min(1.0);
            assert!((s.epsilon(e, e_total) - want).abs() < 1e-15, "e={e}");
        }
        assert_eq!(s.epsilon(0, 7), 1.0);
        assert!((s.epsilon(7, 7) - 0.05).abs() < 1e-15);
    }

    #[test]
    fn epsilon_greedy_frequencies() {
        let x = Exploration::default();
        let values = [0.0, 3.0, 1.0, -1.0, 2.0];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut scratch = [0.0; 5];
        let n = 50_000;
        let mut counts = [0usize; 5];
        for _ in 0..n {
            counts[x.select(&values, 0.5, &mut rng, &mut scratch)] += 1;
        }
        // P(greedy=1) = 0.5 + 0.5/5 = 0.6, others 0.1 each
        let p = [0.1, 0.6, 0.1, 0.1, 0.1];
        for (c, p) in counts.iter().zip(p) {
            assert!((*c as f64 / n as f64 - p).abs() < 0.01, "{counts:?}");
        }
        // ε = 0 is greedy
        for _ in 0..100 {
            assert_eq!(x.select(&values, 0.0, &mut rng, &mut scratch), 1);
        }
    }

    #[test]
    fn boltzmann_samples_the_softmax() {
        let t = 0.5;
        let x = Exploration::Boltzmann { temperature: t };
        let values = [0.0, 0.4, -0.3, 0.1];
        let mut probs = [0.0; 4];
        let scaled: Vec<f64> = values.iter().map(|v| v / t).collect();
        softmax(&scaled, &mut probs);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut scratch = [0.0; 4];
        let n = 80_000;
        let mut counts = [0usize; 4];
        for _ in 0..n {
            counts[x.select(&values, 0.9, &mut rng, &mut scratch)] += 1;
        }
        for (c, p) in counts.iter().zip(probs) {
            // sd of a frequency ≤ sqrt(0.25/80000) ≈ 0.0018
            assert!(
                (*c as f64 / n as f64 - p).abs() < 0.01,
                "{counts:?} vs {probs:?}"
            );
        }
        assert_eq!(x.epsilon(3, 10), 0.0);
    }

    #[test]
    fn sample_index_edges() {
        assert_eq!(sample_index(&[0.2, 0.3, 0.5], 0.0), 0);
        assert_eq!(sample_index(&[0.2, 0.3, 0.5], 0.2), 1);
        assert_eq!(sample_index(&[0.2, 0.3, 0.5], 0.999_999), 2);
        assert_eq!(sample_index(&[0.5, 0.5 - 1e-12], 0.999_999_999_999_9), 1);
    }
}
