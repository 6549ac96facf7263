//! [`MlpPolicy`]: the classical baseline `D → hidden… → A` with ReLU.
//!
//! # Parameter order
//!
//! For each layer `l` (input side first) with `n_in` inputs and `n_out` outputs: the weight
//! matrix stored **input-major** (`W[i][j]`, index `i · n_out + j`, the weight from input `i`
//! to output `j`), then the `n_out` biases. Output `j` of the layer is
//! `b[j] + Σ_i in[i] · W[i][j]`, followed by ReLU except on the last layer.
//!
//! # Kernel choice
//!
//! Forward and backward are plain loops whose inner loop runs over the outputs with unit
//! stride (`out[..] += in[i] · W[i][..]`, skipping inputs that ReLU set to 0), which the
//! compiler vectorises. The same network written with `faer` matrix products is kept in
//! `benches/policies.rs` (checked there to agree to 1e-10) and was measured against it —
//! forward + backward per call, divan medians, one thread, this shared 2-core machine:
//!
//! | MLP                | B = 1 loops / faer | B = 32 loops / faer | B = 256 loops / faer |
//! |--------------------|--------------------|---------------------|----------------------|
//! | `[64, 64]` (5573)  | 2.6 µs / 2.9 µs    | 96 µs / 26 µs       | 1.10 ms / 0.30 ms    |
//! | `[6]` (137)        | 0.20 µs / 0.32 µs  | 4.5 µs / 1.5 µs     | 35 µs / 15 µs        |
//!
//! The loops are faster at B = 1 (acting, the most frequent call); faer is 3–4× faster
//! at B = 32 because its matmul selects AVX2/FMA or AVX-512 kernels from the CPU features it
//! finds at run time. That dispatch is also why the loops are kept: runs must be
//! bit-identical on any x86-64, and a kernel (and FMA rounding) chosen per machine breaks
//! that; the loops use baseline SSE2 only and never fuse multiply–add. At B = 32 the MLP
//! (~3 µs per sample) is still cheaper than the quantum policy (~7 µs), so it is not the
//! training bottleneck. A register-blocked loop version (4 × 4 accumulator tiles) was tried
//! and gained < 20 % at B = 32 while losing at B = 1, so it was not kept.

use serde::{Deserialize, Serialize};

use crate::config::MlpConfig;
use crate::{ParamCount, Policy, PolicyError};

/// Batch size from which the backward pass transposes a weight matrix (below it, dot products).
const TRANSPOSE_FROM_BATCH: usize = 4;

/// A fully connected ReLU network behind the [`Policy`] trait. See the module docs for the
/// parameter order.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "MlpState", try_from = "MlpState")]
pub struct MlpPolicy {
    config: MlpConfig,
    /// `[D, hidden…, A]`.
    sizes: Vec<usize>,
    /// Offsets of each layer's weights; biases follow at `w_off + n_in · n_out`.
    offsets: Vec<usize>,
    params: Vec<f64>,
    grads: Vec<f64>,
    /// `acts[l]` is the input of layer `l` (`acts[0]` the observations), batch-major;
    /// `acts[L]` the values. Grown on demand, never shrunk.
    acts: Vec<Vec<f64>>,
    /// Backward scratch: deltas of the current and previous layer.
    delta: Vec<f64>,
    delta_prev: Vec<f64>,
    /// Backward scratch: the transposed weights of the layer being differentiated, so that
    /// `∂L/∂x = Wᵀ·δ` runs as contiguous multiply-adds (same summation order as a dot product).
    wt: Vec<f64>,
    /// Batch size of the last successful forward (0: none, backward not allowed).
    last_batch: usize,
}

/// What is serialised of an [`MlpPolicy`]: configuration, shape and parameters.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpState {
    /// Configuration.
    pub config: MlpConfig,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action count.
    pub action_count: usize,
    /// Flat parameters.
    pub params: Vec<f64>,
}

impl From<MlpPolicy> for MlpState {
    fn from(p: MlpPolicy) -> Self {
        MlpState {
            obs_dim: p.obs_dim(),
            action_count: p.action_count(),
            config: p.config,
            params: p.params,
        }
    }
}

impl TryFrom<MlpState> for MlpPolicy {
    type Error = PolicyError;
    fn try_from(s: MlpState) -> Result<Self, Self::Error> {
        let mut p = MlpPolicy::zeros(s.config, s.obs_dim, s.action_count)?;
        p.set_params(&s.params)?;
        Ok(p)
    }
}

impl MlpPolicy {
    /// Builds the network with seeded He (Kaiming) uniform weights — `U(−√(6/n_in),
    /// √(6/n_in))` — and zero biases.
    pub fn new<R: rand::Rng + ?Sized>(
        config: MlpConfig,
        obs_dim: usize,
        action_count: usize,
        rng: &mut R,
    ) -> Result<Self, PolicyError> {
        let mut p = Self::zeros(config, obs_dim, action_count)?;
        for l in 0..p.sizes.len() - 1 {
            let (n_in, n_out) = (p.sizes[l], p.sizes[l + 1]);
            let bound = (6.0 / n_in as f64).sqrt();
            let w = p.offsets[l];
            for v in &mut p.params[w..w + n_in * n_out] {
                *v = rng.random_range(-bound..=bound);
            }
        }
        Ok(p)
    }

    /// Builds the network with every parameter 0 (for deserialisation and tests).
    pub fn zeros(
        config: MlpConfig,
        obs_dim: usize,
        action_count: usize,
    ) -> Result<Self, PolicyError> {
        config.validate(obs_dim, action_count)?;
        let mut sizes = Vec::with_capacity(config.hidden.len() + 2);
        sizes.push(obs_dim);
        sizes.extend_from_slice(&config.hidden);
        sizes.push(action_count);
        let mut offsets = Vec::with_capacity(sizes.len() - 1);
        let mut n = 0;
        for l in 0..sizes.len() - 1 {
            offsets.push(n);
            n += sizes[l] * sizes[l + 1] + sizes[l + 1];
        }
        let acts = vec![Vec::new(); sizes.len()];
        Ok(MlpPolicy {
            config,
            sizes,
            offsets,
            params: vec![0.0; n],
            grads: vec![0.0; n],
            acts,
            delta: Vec::new(),
            delta_prev: Vec::new(),
            wt: Vec::new(),
            last_batch: 0,
        })
    }

    /// The configuration this network was built from.
    pub fn config(&self) -> &MlpConfig {
        &self.config
    }

    /// Layer sizes `[D, hidden…, A]`.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }
}

impl Policy for MlpPolicy {
    fn obs_dim(&self) -> usize {
        self.sizes[0]
    }

    fn action_count(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    fn param_count(&self) -> ParamCount {
        ParamCount {
            quantum: 0,
            classical: self.params.len(),
        }
    }

    fn learning_rate(&self) -> f64 {
        self.config.learning_rate
    }

    fn forward(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.last_batch = 0;
        let d = self.obs_dim();
        let a = self.action_count();
        check_inputs(obs, batch, d, values.len(), a)?;
        let n_layers = self.sizes.len() - 1;
        for (l, buf) in self.acts.iter_mut().enumerate() {
            let need = batch * self.sizes[l];
            if buf.len() < need {
                buf.resize(need, 0.0);
            }
        }
        self.acts[0][..batch * d].copy_from_slice(obs);
        for l in 0..n_layers {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let w = &self.params[self.offsets[l]..self.offsets[l] + n_in * n_out];
            let b = &self.params
                [self.offsets[l] + n_in * n_out..self.offsets[l] + n_in * n_out + n_out];
            let (lo, hi) = self.acts.split_at_mut(l + 1);
            let input = &lo[l][..batch * n_in];
            let output = &mut hi[0][..batch * n_out];
            let relu = l + 1 < n_layers;
            // Input-outer, sample-inner: one weight row stays in cache for the whole batch.
            // Every output still accumulates its inputs in ascending order, so a sample's
            // values do not depend on the batch it is in.
            for y in output.chunks_exact_mut(n_out) {
                y.copy_from_slice(b);
            }
            for (i, wi) in w.chunks_exact(n_out).enumerate() {
                for (x, y) in input.chunks_exact(n_in).zip(output.chunks_exact_mut(n_out)) {
                    let xi = x[i];
                    if xi != 0.0 {
                        for (yj, &wij) in y.iter_mut().zip(wi) {
                            *yj += xi * wij;
                        }
                    }
                }
            }
            if relu {
                for yj in output.iter_mut() {
                    *yj = yj.max(0.0);
                }
            }
        }
        values[..batch * a].copy_from_slice(&self.acts[n_layers][..batch * a]);
        self.last_batch = batch;
        Ok(())
    }

    fn backward(&mut self, d_values: &[f64]) -> Result<(), PolicyError> {
        let batch = self.last_batch;
        if batch == 0 {
            return Err(PolicyError::BackwardWithoutForward);
        }
        let a = self.action_count();
        if d_values.len() != batch * a {
            return Err(PolicyError::GradLength {
                expected: batch * a,
                got: d_values.len(),
            });
        }
        let n_layers = self.sizes.len() - 1;
        let max_width = self.sizes.iter().copied().max().unwrap_or(0);
        if self.delta.len() < batch * max_width {
            self.delta.resize(batch * max_width, 0.0);
            self.delta_prev.resize(batch * max_width, 0.0);
        }
        self.delta[..batch * a].copy_from_slice(d_values);
        for l in (0..n_layers).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let w_off = self.offsets[l];
            let b_off = w_off + n_in * n_out;
            let input = &self.acts[l][..batch * n_in];
            let delta = &self.delta[..batch * n_out];
            {
                let (gw, gb) = self.grads[w_off..b_off + n_out].split_at_mut(n_in * n_out);
                for dy in delta.chunks_exact(n_out) {
                    for (gbj, &dj) in gb.iter_mut().zip(dy) {
                        *gbj += dj;
                    }
                }
                // Input-outer, sample-inner (a gradient row stays in cache); each entry still
                // sums its samples in ascending order.
                for (i, gwi) in gw.chunks_exact_mut(n_out).enumerate() {
                    for (x, dy) in input.chunks_exact(n_in).zip(delta.chunks_exact(n_out)) {
                        let xi = x[i];
                        if xi != 0.0 {
                            for (g, &dj) in gwi.iter_mut().zip(dy) {
                                *g += xi * dj;
                            }
                        }
                    }
                }
            }
            if l > 0 {
                let w = &self.params[w_off..b_off];
                let prev = &mut self.delta_prev[..batch * n_in];
                // dx_i = Σ_j W_ij δ_j, j ascending from 0.0 in both paths (so a sample's
                // gradient does not depend on its batch). Small batches take the dot
                // products directly; larger ones transpose W once so the same sums run as
                // multiply-adds over contiguous rows of Wᵀ.
                if batch < TRANSPOSE_FROM_BATCH {
                    for ((x, dy), dx) in input
                        .chunks_exact(n_in)
                        .zip(delta.chunks_exact(n_out))
                        .zip(prev.chunks_exact_mut(n_in))
                    {
                        for ((dxi, &xi), wi) in dx.iter_mut().zip(x).zip(w.chunks_exact(n_out)) {
                            let mut acc = 0.0;
                            for (&wij, &dj) in wi.iter().zip(dy) {
                                acc += wij * dj;
                            }
                            // The input of a hidden layer is a ReLU output: its derivative
                            // is 1 where the output is positive, 0 elsewhere.
                            *dxi = if xi > 0.0 { acc } else { 0.0 };
                        }
                    }
                } else {
                    if self.wt.len() < n_in * n_out {
                        self.wt.resize(n_in * n_out, 0.0);
                    }
                    let wt = &mut self.wt[..n_in * n_out];
                    for (i, wi) in w.chunks_exact(n_out).enumerate() {
                        for (j, &wij) in wi.iter().enumerate() {
                            wt[j * n_in + i] = wij;
                        }
                    }
                    for ((x, dy), dx) in input
                        .chunks_exact(n_in)
                        .zip(delta.chunks_exact(n_out))
                        .zip(prev.chunks_exact_mut(n_in))
                    {
                        dx.fill(0.0);
                        for (&dj, wtj) in dy.iter().zip(wt.chunks_exact(n_in)) {
                            for (dxi, &wij) in dx.iter_mut().zip(wtj) {
                                *dxi += wij * dj;
                            }
                        }
                        for (dxi, &xi) in dx.iter_mut().zip(x) {
                            if xi <= 0.0 {
                                *dxi = 0.0;
                            }
                        }
                    }
                }
                std::mem::swap(&mut self.delta, &mut self.delta_prev);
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
        self.grads.fill(0.0);
    }
}

/// Shared argument checks of `forward`: lengths, and every observation entry finite.
pub(crate) fn check_inputs(
    obs: &[f64],
    batch: usize,
    d: usize,
    values_len: usize,
    a: usize,
) -> Result<(), PolicyError> {
    if batch == 0 {
        return Err(PolicyError::EmptyBatch);
    }
    if obs.len() != batch * d {
        return Err(PolicyError::ObsLength {
            expected: batch * d,
            got: obs.len(),
        });
    }
    if values_len != batch * a {
        return Err(PolicyError::ValuesLength {
            expected: batch * a,
            got: values_len,
        });
    }
    if let Some(i) = obs.iter().position(|v| !v.is_finite()) {
        return Err(PolicyError::NonFiniteObservation {
            sample: i / d,
            index: i % d,
            value: obs[i],
        });
    }
    Ok(())
}
