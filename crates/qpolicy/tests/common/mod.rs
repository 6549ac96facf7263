//! Helpers shared by the integration tests.
#![allow(dead_code)]

use qpolicy::Policy;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded RNG.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// `n` values uniform in `[lo, hi]`.
pub fn uniform(rng: &mut ChaCha8Rng, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(lo..=hi)).collect()
}

/// The spec's gradient error `max_i |g_i − r_i| / max(1, max_i |r_i|)`.
pub fn rel_err(g: &[f64], r: &[f64]) -> f64 {
    assert_eq!(g.len(), r.len(), "length mismatch");
    let num = g
        .iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let den = r.iter().map(|x| x.abs()).fold(1.0, f64::max);
    num / den
}

/// A random nonlinear scalar loss of the values: `L = Σ c·v + ½ Σ v²`, so
/// `∂L/∂v = c + v`.
pub struct Loss {
    pub c: Vec<f64>,
}

impl Loss {
    pub fn new(rng: &mut ChaCha8Rng, n: usize) -> Loss {
        Loss {
            c: uniform(rng, n, -1.0, 1.0),
        }
    }
    pub fn value(&self, v: &[f64]) -> f64 {
        v.iter()
            .zip(&self.c)
            .map(|(v, c)| c * v + 0.5 * v * v)
            .sum()
    }
    pub fn grad(&self, v: &[f64]) -> Vec<f64> {
        v.iter().zip(&self.c).map(|(v, c)| c + v).collect()
    }
}

/// Values of `policy` on `obs`.
pub fn values(policy: &mut dyn Policy, obs: &[f64], batch: usize) -> Vec<f64> {
    let mut v = vec![0.0; batch * policy.action_count()];
    policy.forward(obs, batch, &mut v).expect("forward");
    v
}

/// `∂L/∂params` from the policy's own backward (on zeroed gradients).
pub fn analytic_grad(policy: &mut dyn Policy, obs: &[f64], batch: usize, loss: &Loss) -> Vec<f64> {
    let v = values(policy, obs, batch);
    policy.zero_grad();
    policy.backward(&loss.grad(&v)).expect("backward");
    policy.grads().to_vec()
}

/// `∂L/∂params` by central differences of step `h`.
pub fn fd_grad(
    policy: &mut dyn Policy,
    obs: &[f64],
    batch: usize,
    loss: &Loss,
    h: f64,
) -> Vec<f64> {
    let p0 = policy.params().to_vec();
    let mut g = vec![0.0; p0.len()];
    for i in 0..p0.len() {
        let mut p = p0.clone();
        p[i] = p0[i] + h;
        policy.set_params(&p).expect("set");
        let lp = loss.value(&values(policy, obs, batch));
        p[i] = p0[i] - h;
        policy.set_params(&p).expect("set");
        let lm = loss.value(&values(policy, obs, batch));
        g[i] = (lp - lm) / (2.0 * h);
    }
    policy.set_params(&p0).expect("set");
    g
}
