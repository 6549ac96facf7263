//! A linear action-value function `Q(o) = W o + b`, a tiny policy for tests and examples (a real, exact linear model, not a stub).

use qpolicy::{ParamCount, Policy, PolicyError};
use rand::Rng;

/// `Q(o)_a = Σ_j W[a][j] o_j + b_a`; parameters `W` row-major then `b`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearQ {
    d: usize,
    a: usize,
    params: Vec<f64>,
    grads: Vec<f64>,
    cache: Vec<f64>,
    batch: usize,
}

impl LinearQ {
    /// Weights uniform in [−0.5, 0.5], biases 0.
    pub fn random(d: usize, a: usize, rng: &mut impl Rng) -> Self {
        let mut params = vec![0.0; a * d + a];
        for p in &mut params[..a * d] {
            *p = rng.random_range(-0.5..0.5);
        }
        Self {
            d,
            a,
            grads: vec![0.0; params.len()],
            params,
            cache: Vec::new(),
            batch: 0,
        }
    }
}

impl Policy for LinearQ {
    fn obs_dim(&self) -> usize {
        self.d
    }
    fn action_count(&self) -> usize {
        self.a
    }
    fn param_count(&self) -> ParamCount {
        ParamCount {
            quantum: 0,
            classical: self.params.len(),
        }
    }
    fn learning_rate(&self) -> f64 {
        0.05
    }
    fn forward(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        let (d, a) = (self.d, self.a);
        if obs.len() != batch * d || values.len() != batch * a {
            return Err(PolicyError::ParamLength {
                expected: batch * d,
                got: obs.len(),
            });
        }
        self.cache.clear();
        self.cache.extend_from_slice(obs);
        self.batch = batch;
        for s in 0..batch {
            for k in 0..a {
                let w = &self.params[k * d..(k + 1) * d];
                values[s * a + k] = self.params[a * d + k]
                    + w.iter()
                        .zip(&obs[s * d..(s + 1) * d])
                        .map(|(w, x)| w * x)
                        .sum::<f64>();
            }
        }
        Ok(())
    }
    fn backward(&mut self, d_values: &[f64]) -> Result<(), PolicyError> {
        let (d, a) = (self.d, self.a);
        for s in 0..self.batch {
            for k in 0..a {
                let g = d_values[s * a + k];
                for j in 0..d {
                    self.grads[k * d + j] += g * self.cache[s * d + j];
                }
                self.grads[a * d + k] += g;
            }
        }
        Ok(())
    }
    fn params(&self) -> &[f64] {
        &self.params
    }
    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }
    fn grads(&self) -> &[f64] {
        &self.grads
    }
    fn zero_grad(&mut self) {
        self.grads.iter_mut().for_each(|g| *g = 0.0);
    }
}
