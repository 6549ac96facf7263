//! The [`Policy`] trait: what `mdrl` and `trainer` see of an actor network, and the
//! paper's action-selection helpers [`softmax`] and [`greedy_action`].

use serde::{Deserialize, Serialize};

/// Number of trainable parameters, split by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParamCount {
    /// Gate angles of a quantum circuit (0 for a classical network).
    pub quantum: usize,
    /// Classical weights and biases (the quantum policy's readout head, or a whole MLP).
    pub classical: usize,
}

impl ParamCount {
    /// `quantum + classical`.
    pub fn total(&self) -> usize {
        self.quantum + self.classical
    }
}

/// An action-value network `Q(o, ·)` over a discrete action set, evaluated on batches.
///
/// Layouts are row-major: observations are `batch × obs_dim()`, values and their
/// gradients `batch × action_count()`. Parameters are one flat vector whose order each
/// implementation documents.
///
/// `backward` uses what the immediately preceding `forward` cached (the adjoint sweep
/// reuses the forward state); it accumulates into the gradient buffer, which
/// `zero_grad` clears.
///
/// Implementations keep their work buffers between calls: after the first call at the
/// largest batch size, `forward` and `backward` do not allocate.
pub trait Policy: Send + Sync {
    /// Observation dimension `D`.
    fn obs_dim(&self) -> usize;
    /// Number of actions `A` (the length of a row of values).
    fn action_count(&self) -> usize;
    /// Parameter count split into quantum angles and classical weights.
    fn param_count(&self) -> ParamCount;
    /// The learning rate this policy is configured with (quantum 1e-2, MLP 1e-3 by default).
    fn learning_rate(&self) -> f64;
    /// Batched forward pass: `obs` is `batch × D`, `values` (`batch × A`) is overwritten.
    ///
    /// Errors: wrong slice lengths ([`crate::PolicyError::ObsLength`],
    /// [`crate::PolicyError::ValuesLength`]) and a non-finite observation entry
    /// ([`crate::PolicyError::NonFiniteObservation`]); on error `values` is left
    /// unspecified and no `backward` may follow.
    fn forward(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), crate::PolicyError>;
    /// The acting path of one shared network: `forward(row_i, 1, …)` for every row `i` of
    /// `obs` (`batch × D`), bit for bit, in as few passes as the implementation can (the
    /// quantum policy: one simulator call). The default is that loop. No `backward` may follow
    /// (the quantum policy refuses one: [`crate::PolicyError::BackwardWithoutForward`]).
    /// Afterwards [`Policy::last_readout`] holds every row's readout (`batch × k`): a policy
    /// with a readout overrides this loop, which leaves only the last row's.
    fn forward_rows(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), crate::PolicyError> {
        let (d, a) = (self.obs_dim(), self.action_count());
        crate::mlp::check_inputs(obs, batch, d, values.len(), a)?;
        for (x, v) in obs.chunks_exact(d).zip(values.chunks_exact_mut(a)) {
            self.forward(x, 1, v)?;
        }
        Ok(())
    }
    /// The acting path of several networks of one architecture (one per drone, parameters of
    /// their own): `nets[i].forward(row_i, 1, …)` for row `i` of `obs` (`nets.len() × D`),
    /// bit for bit, in as few passes as the implementation can (the quantum policy: one
    /// simulator call, one parameter set per lane, each network's shots from its own stream).
    /// The default is that loop. No `backward` may follow on any of them; each network's
    /// [`Policy::last_readout`] is its own row's.
    fn forward_each(
        nets: &mut [&mut Self],
        obs: &[f64],
        values: &mut [f64],
    ) -> Result<(), crate::PolicyError>
    where
        Self: Sized,
    {
        forward_each_loop(nets, obs, values)
    }
    /// Given `∂L/∂values` (`batch × A`) for the batch of the last `forward`, add `∂L/∂params`
    /// into the gradient buffer.
    fn backward(&mut self, d_values: &[f64]) -> Result<(), crate::PolicyError>;
    /// The flat parameter vector.
    fn params(&self) -> &[f64];
    /// The flat parameter vector, writable (optimisers step it in place).
    fn params_mut(&mut self) -> &mut [f64];
    /// The accumulated gradient, same order and length as `params()`.
    fn grads(&self) -> &[f64];
    /// Set every gradient entry to 0.
    fn zero_grad(&mut self);
    /// The readout of the last `forward` before the head (`batch × k`, row-major): the
    /// quantum policy's measured `⟨Z_k⟩`; empty (the default) for a policy without one. Reading
    /// it draws no randomness and changes nothing.
    fn last_readout(&self) -> &[f64] {
        &[]
    }
    /// The policy's own random generator in its current state — the quantum policy's
    /// finite-shot sampling stream when `shots > 0` — so a trainer can seed and checkpoint it;
    /// `None` (the default) for a policy that draws no randomness.
    fn rng_state(&self) -> Option<rand_chacha::ChaCha8Rng> {
        None
    }
    /// Replace the generator [`Policy::rng_state`] returns (ignored by a policy without one).
    fn set_rng_state(&mut self, rng: rand_chacha::ChaCha8Rng) {
        let _ = rng;
    }
    /// Copy parameters from another policy of the same shape (hard target update).
    fn copy_params_from(&mut self, other: &dyn Policy) -> Result<(), crate::PolicyError> {
        self.set_params(other.params())
    }
    /// Overwrite the parameters with `src` (same length and order as `params()`).
    fn set_params(&mut self, src: &[f64]) -> Result<(), crate::PolicyError> {
        let dst = self.params_mut();
        if src.len() != dst.len() {
            return Err(crate::PolicyError::ParamLength {
                expected: dst.len(),
                got: src.len(),
            });
        }
        dst.copy_from_slice(src);
        Ok(())
    }
}

/// [`Policy::forward_each`] as its definition: one `forward` per network.
pub(crate) fn forward_each_loop<P: Policy>(
    nets: &mut [&mut P],
    obs: &[f64],
    values: &mut [f64],
) -> Result<(), crate::PolicyError> {
    let Some(first) = nets.first() else {
        return Ok(());
    };
    let (d, a) = (first.obs_dim(), first.action_count());
    crate::mlp::check_inputs(obs, nets.len(), d, values.len(), a)?;
    let rows = obs.chunks_exact(d).zip(values.chunks_exact_mut(a));
    for (net, (x, v)) in nets.iter_mut().zip(rows) {
        net.forward(x, 1, v)?;
    }
    Ok(())
}

/// The paper's action distribution: `out[a] = exp(v[a]) / Σ_b exp(v[b])`.
///
/// Computed stably (the maximum is subtracted first). `out` must have the length of
/// `values`; extra entries of the longer slice are ignored. An empty `values` writes
/// nothing.
pub fn softmax(values: &[f64], out: &mut [f64]) {
    let n = values.len().min(out.len());
    if n == 0 {
        return;
    }
    let max = values[..n]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let mut sum = 0.0;
    for (o, &v) in out[..n].iter_mut().zip(&values[..n]) {
        *o = libm::exp(v - max);
        sum += *o;
    }
    for o in &mut out[..n] {
        *o /= sum;
    }
}

/// The greedy action: the index of the largest value (the arg-max of [`softmax`]), ties
/// broken towards the lowest index. NaN entries are never chosen unless all are NaN;
/// an empty slice gives 0.
pub fn greedy_action(values: &[f64]) -> usize {
    let mut best = 0;
    let mut best_v = f64::NEG_INFINITY;
    let mut found = false;
    for (i, &v) in values.iter().enumerate() {
        if !v.is_nan() && (!found || v > best_v) {
            best = i;
            best_v = v;
            found = true;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_greedy(values: &[f64], expected: usize) {
        assert_eq!(greedy_action(values), expected, "values {values:?}");
    }

    #[test]
    fn greedy_cases() {
        check_greedy(&[0.1, 0.5, 0.2], 1);
        check_greedy(&[0.5, 0.5, 0.2], 0);
        check_greedy(&[0.2, 0.5, 0.5], 1);
        check_greedy(&[-3.0, -1.0, -2.0], 1);
        check_greedy(&[f64::NAN, -1.0, -2.0], 1);
        check_greedy(&[f64::NEG_INFINITY, f64::NEG_INFINITY], 0);
        check_greedy(&[7.0], 0);
        check_greedy(&[], 0);
    }

    #[test]
    fn softmax_matches_definition_and_is_shift_invariant() {
        let v = [0.3, -1.2, 2.5, 0.0];
        let mut p = [0.0; 4];
        softmax(&v, &mut p);
        let z: f64 = v.iter().map(|x: &f64| x.exp()).sum();
        for (pi, vi) in p.iter().zip(&v) {
            assert!((pi - vi.exp() / z).abs() < 1e-15);
        }
        assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-15);
        // Large values overflow exp() without the max shift.
        let big: Vec<f64> = v.iter().map(|x| x + 1000.0).collect();
        let mut q = [0.0; 4];
        softmax(&big, &mut q);
        for (pi, qi) in p.iter().zip(&q) {
            assert!((pi - qi).abs() < 1e-12);
        }
        assert_eq!(greedy_action(&p), greedy_action(&v));
    }
}
