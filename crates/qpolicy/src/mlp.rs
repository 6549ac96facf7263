//! [`MlpPolicy`]: the classical baseline `D → hidden… → A` with ReLU.
//!
//! # Parameter order
//!
//! For each layer `l` (input side first) with `n_in` inputs and `n_out` outputs: the weight
//! matrix stored **input-major** (`W[i][j]`, index `i · n_out + j`, the weight from input `i`
//! to output `j`), then the `n_out` biases. Output `j` of the layer is
//! `b[j] + Σ_i in[i] · W[i][j]`, followed by ReLU except on the last layer.
//!
//! # Kernels
//!
//! Every product is a set of linear combinations of the rows of a matrix (`Combinations`):
//! the layer outputs `y_s = b + Σ_i x_si · W[i][..]` (rows of `W`), the weight gradient
//! `∂W[i][..] += Σ_s x_si · δ_s` (rows of the deltas) and the input deltas
//! `Σ_j δ_sj · Wᵀ[j][..]` (rows of the transposed weights). One kernel computes them all, in
//! plain safe loops: the output columns in register blocks of 32 (8 AVX2 accumulators, then
//! 8, then the 1–7 left, two rows at a time for narrow blocks), each block swept over all rows
//! while its 32 columns of the matrix stay in L1, and each row's terms taken from a bit set
//! (`Terms`, built with vector compares) so that ReLU's zeros cost nothing.
//!
//! Every term is a **fused multiply-add**, `acc = c.mul_add(m, acc)` (`c · m + acc` rounded
//! once), written out: Rust never contracts `a * b + c` by itself. The workspace builds for
//! x86-64-v3, where each is one `vfmadd` instruction (four lanes at a time in the blocks); a
//! build for a CPU without FMA computes the same correctly rounded results in software, so
//! the bits do not depend on the machine, only the speed does. No run-time CPU dispatch.
//!
//! **Results are bit-identical to the plain loops** (`tests/mlp_reference.rs` checks them bit
//! for bit against a naive triple loop of `mul_add`s): every output entry still takes its
//! terms one by one, in ascending order, from the same start — only the loops around it are
//! exchanged, and blocking runs over outputs and rows, never over the summation index. The
//! terms left out are exactly the ones the plain loops skip (an input of 0 in the forward pass
//! and the weight gradient), plus, in the input deltas, terms `W_ij · 0` from a zero delta:
//! `W_ij · 0 + acc` is `acc` exactly unless `acc` is −0.0 (adding ±0.0 to anything else is
//! exact), and a fused sum that starts at +0.0 reaches −0.0 only by underflow — an exact value
//! below 2⁻¹⁰⁷⁵ in magnitude, products of numbers near 1e-162, which weights and deltas do not
//! reach — so those change no bit, as long as `W_ij` is finite: a layer with a non-finite
//! weight keeps them.
//!
//! Forward, and forward + backward, µs per sample (`cargo xtask bench qpolicy`, best of 5,
//! random inputs and output gradients; the plain loops before, these kernels after, then with
//! FMA — its rows best of three alternating runs against the kernels without it, whose own
//! figures that session were 0.45 / 4.7, 0.36 / 1.12, 0.41 / 1.30 for `[64, 64]`; the machine
//! was shared, so figures vary by 10–20 %):
//!
//! | MLP                | B = 1 fwd / fwd + bwd | B = 32 fwd / fwd + bwd | B = 256 fwd / fwd + bwd |
//! |--------------------|-----------------------|------------------------|-------------------------|
//! | `[64, 64]` before  | 0.87 / 4.5            | 0.57 / 2.1             | 1.31 / 3.5              |
//! | `[64, 64]` after   | 0.47 / 4.7            | 0.38 / 1.1             | 0.44 / 1.3              |
//! | `[64, 64]` FMA     | 0.45 / 5.0            | 0.35 / 1.09            | 0.40 / 1.25             |
//! | `[6]` before       | 0.14 / 0.28           | 0.080 / 0.19           | 0.082 / 0.20            |
//! | `[6]` after        | 0.10 / 0.29           | 0.052 / 0.12           | 0.050 / 0.11            |
//! | `[6]` FMA          | 0.10 / 0.28           | 0.057 / 0.12           | 0.056 / 0.12            |
//!
//! FMA gains little on the development machine (AMD Zen 3): its adds run on pipes of their
//! own, so a multiply and an add already issued at the rate of one FMA, and the 32-wide blocks
//! are bound by that rate and by the loads; the fused form saves instructions. At B = 1 the
//! input deltas are dot products, one dependent chain, where an FMA's latency (4 cycles) is
//! longer than an add's (3).
//!
//! Below 4 samples the input deltas are plain dot products (transposing `W` costs more than
//! it saves). The same network written with `faer` matrix products is kept in
//! `benches/policies.rs` for comparison: faer picks AVX2/FMA or AVX-512 kernels from the CPU
//! it runs on, which is exactly what would break bit-identical runs across x86-64 machines.

use serde::{Deserialize, Serialize};

use crate::config::MlpConfig;
use crate::{ParamCount, Policy, PolicyError};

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
    /// The widest layer (`max(sizes)`).
    max_width: usize,
    /// Scratch: the term lists of the combinations being summed.
    terms: Terms,
    /// Backward scratch: the deltas of the current layer's outputs, and the sums `Wᵀ·δ`
    /// before ReLU's derivative is applied.
    delta: Vec<f64>,
    sums: Vec<f64>,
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
        let max_width = sizes.iter().copied().max().unwrap_or(0);
        Ok(MlpPolicy {
            config,
            sizes,
            offsets,
            params: vec![0.0; n],
            grads: vec![0.0; n],
            acts,
            max_width,
            terms: Terms::default(),
            delta: Vec::new(),
            sums: Vec::new(),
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
            grow(buf, batch * self.sizes[l]);
        }
        self.acts[0][..batch * d].copy_from_slice(obs);
        for l in 0..n_layers {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = layer_params(&self.params, &self.offsets, &self.sizes, l);
            let (lo, hi) = self.acts.split_at_mut(l + 1);
            let input = &lo[l][..batch * n_in];
            let output = &mut hi[0][..batch * n_out];
            // y_s = b + Σ_i x_si · W[i][..] over the inputs that are not 0 (ReLU zeros most of
            // a hidden layer's), i ascending for every output
            self.terms.collect_rows(input, batch, n_in, Zeros::Skip);
            Combinations {
                terms: &self.terms,
                coef: input,
                row_step: n_in,
                term_step: 1,
                m: w,
                stride: n_out,
                start: Start::Row(b),
            }
            .write(output, n_out);
            if l + 1 < n_layers {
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
        grow(&mut self.delta, batch * self.max_width);
        grow(&mut self.sums, batch * self.max_width);
        self.delta[..batch * a].copy_from_slice(d_values);
        for l in (0..n_layers).rev() {
            self.layer_grads(l, batch);
            if l > 0 {
                self.input_deltas(l, batch);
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

/// Layer `l`'s weights (`n_in × n_out`, input-major) and biases.
fn layer_params<'a>(
    params: &'a [f64],
    offsets: &[usize],
    sizes: &[usize],
    l: usize,
) -> (&'a [f64], &'a [f64]) {
    let (n_in, n_out) = (sizes[l], sizes[l + 1]);
    let w = offsets[l];
    params[w..w + n_in * n_out + n_out].split_at(n_in * n_out)
}

impl MlpPolicy {
    /// Adds layer `l`'s parameter gradients, given the deltas `∂L/∂out` of its outputs in
    /// `self.delta`: `∂b_j += Σ_s δ_sj` and `∂W_ij += Σ_s x_si δ_sj`, samples ascending,
    /// skipping samples whose input `x_si` is 0.
    fn layer_grads(&mut self, l: usize, batch: usize) {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let w_off = self.offsets[l];
        let b_off = w_off + n_in * n_out;
        let input = &self.acts[l][..batch * n_in];
        let delta = &self.delta[..batch * n_out];
        let (gw, gb) = self.grads[w_off..b_off + n_out].split_at_mut(n_in * n_out);
        for dy in delta.chunks_exact(n_out) {
            for (gbj, &dj) in gb.iter_mut().zip(dy) {
                *gbj += dj;
            }
        }
        // row i of ∂W is a combination of the rows of δ: one term per sample whose input i
        // is not 0 (column i of the inputs)
        self.terms.collect_columns(input, n_in, batch);
        Combinations {
            terms: &self.terms,
            coef: input,
            row_step: 1,
            term_step: n_in,
            m: delta,
            stride: n_out,
            start: Start::Out,
        }
        .write(gw, n_out);
    }

    /// The deltas of layer `l`'s inputs (the outputs of the ReLU layer `l − 1`), which replace
    /// those of its outputs in `self.delta`: `dx_si = Σ_j W_ij δ_sj` (j ascending from 0.0)
    /// where `x_si > 0`, else 0 (ReLU's derivative).
    ///
    /// From [`TRANSPOSE_FROM_BATCH`] samples on, the sums run as combinations of the rows of
    /// `Wᵀ` (so the inner loop is contiguous) over the non-zero `δ_sj` only; leaving out a term
    /// `W_ij · 0` changes no bit when `W_ij` is finite (see the module docs: short of an
    /// underflow below 2⁻¹⁰⁷⁵, a sum that starts at +0.0 is never −0.0, and adding ±0.0 to
    /// anything else is exact), so with a non-finite weight in the layer every term is kept.
    /// Smaller batches take the dot products directly.
    fn input_deltas(&mut self, l: usize, batch: usize) {
        let n_in = self.sizes[l];
        if batch < TRANSPOSE_FROM_BATCH {
            self.sums_by_dot_products(l, batch);
        } else {
            self.sums_by_combinations(l, batch);
        }
        // written out of place (in place, the compiler turns the select into a masked store,
        // which is slow) over the deltas just consumed
        let input = &self.acts[l][..batch * n_in];
        let sums = &self.sums[..batch * n_in];
        let prev = &mut self.delta[..batch * n_in];
        for ((dxi, &sum), &xi) in prev.iter_mut().zip(sums).zip(input) {
            *dxi = if xi <= 0.0 { 0.0 } else { sum };
        }
    }

    /// `sums_si = Σ_j W_ij δ_sj` as combinations of the rows of `Wᵀ` over the non-zero `δ_sj`
    /// (see [`MlpPolicy::input_deltas`]).
    fn sums_by_combinations(&mut self, l: usize, batch: usize) {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let w = &self.params[self.offsets[l]..self.offsets[l] + n_in * n_out];
        grow(&mut self.wt, n_in * n_out);
        let wt = &mut self.wt[..n_in * n_out];
        transpose(w, n_in, n_out, wt);
        let zeros = if all_finite(w) {
            Zeros::Skip
        } else {
            Zeros::Keep
        };
        let delta = &self.delta[..batch * n_out];
        self.terms.collect_rows(delta, batch, n_out, zeros);
        Combinations {
            terms: &self.terms,
            coef: delta,
            row_step: n_out,
            term_step: 1,
            m: wt,
            stride: n_in,
            start: Start::Zero,
        }
        .write(&mut self.sums[..batch * n_in], n_in);
    }

    /// `sums_si = Σ_j W_ij δ_sj` as plain dot products (every term): for a batch too small
    /// to pay for transposing `W`.
    fn sums_by_dot_products(&mut self, l: usize, batch: usize) {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let w = &self.params[self.offsets[l]..self.offsets[l] + n_in * n_out];
        let delta = &self.delta[..batch * n_out];
        let sums = &mut self.sums[..batch * n_in];
        for (row, dy) in sums.chunks_exact_mut(n_in).zip(delta.chunks_exact(n_out)) {
            for (sum, wi) in row.iter_mut().zip(w.chunks_exact(n_out)) {
                *sum = wi
                    .iter()
                    .zip(dy)
                    .fold(0.0, |acc, (&wij, &dj)| wij.mul_add(dj, acc));
            }
        }
    }
}

/// Batch size from which the backward pass transposes a weight matrix (below it, dot products).
const TRANSPOSE_FROM_BATCH: usize = 4;

/// Whether a term list leaves out the terms whose coefficient is ±0.0.
#[derive(Clone, Copy, PartialEq)]
enum Zeros {
    Skip,
    Keep,
}

/// The term lists of several output rows as bit sets: bit `r % 64` of word `r / 64` of row
/// `o` is set when position `r` is a term of row `o`. Word `w` of row `o` is
/// `masks[w · rows + o]`. Reused between calls (grown, never shrunk).
#[derive(Debug, Clone, Default)]
struct Terms {
    masks: Vec<u64>,
    rows: usize,
    words: usize,
}

impl Terms {
    /// Sizes the sets for `rows` rows over `width` positions, all empty.
    fn clear(&mut self, rows: usize, width: usize) {
        self.rows = rows;
        self.words = width.div_ceil(64);
        let n = rows * self.words;
        if self.masks.len() < n {
            self.masks.resize(n, 0);
        }
        self.masks[..n].fill(0);
    }

    /// Row `o`'s terms are the positions `r` where `vals[o · width + r]` is not 0 (or every
    /// position, with [`Zeros::Keep`]).
    fn collect_rows(&mut self, vals: &[f64], rows: usize, width: usize, zeros: Zeros) {
        self.clear(rows, width);
        for (o, row) in vals.chunks_exact(width.max(1)).take(rows).enumerate() {
            for (w, chunk) in row.chunks(64).enumerate() {
                self.masks[w * rows + o] = match zeros {
                    Zeros::Skip => chunk
                        .iter()
                        .enumerate()
                        .fold(0, |m, (k, &v)| m | (u64::from(v != 0.0) << k)),
                    Zeros::Keep => u64::MAX >> (64 - chunk.len()),
                };
            }
        }
    }

    /// Row `o`'s terms are the positions `r` where `vals[r · rows + o]` (column `o` of a
    /// `width × rows` matrix) is not 0.
    fn collect_columns(&mut self, vals: &[f64], rows: usize, width: usize) {
        self.clear(rows, width);
        for (r, line) in vals.chunks_exact(rows.max(1)).take(width).enumerate() {
            let masks = &mut self.masks[(r / 64) * rows..][..rows];
            let bit = r % 64;
            for (m, &v) in masks.iter_mut().zip(line) {
                *m |= u64::from(v != 0.0) << bit;
            }
        }
    }

    /// Word `w` of row `o`'s set.
    fn word(&self, o: usize, w: usize) -> u64 {
        self.masks[w * self.rows + o]
    }

    /// Whether row `o` has no term.
    fn is_empty(&self, o: usize) -> bool {
        (0..self.words).all(|w| self.word(o, w) == 0)
    }

    /// Calls `f(r)` for every term `r` of row `o`, ascending.
    #[inline(always)]
    fn for_each(&self, o: usize, mut f: impl FnMut(usize)) {
        for w in 0..self.words {
            let mut bits = self.word(o, w);
            while bits != 0 {
                f(w * 64 + bits.trailing_zeros() as usize);
                bits &= bits - 1;
            }
        }
    }
}

/// A set of linear combinations of the rows of a matrix `m` (row stride `stride`), one per
/// output row `o`: `start_o + Σ_r c(o, r) · m_r` over the terms `r` of row `o` in `terms`,
/// ascending, with coefficient `c(o, r) = coef[o · row_step + r · term_step]` (a row of a
/// matrix, or a column).
///
/// [`Combinations::write`] adds each entry's terms one by one, in that order, exactly as the
/// plain loop `for r in terms(o) { for t { out_o[t] += c(o, r) * m[r * stride + t] } }` does —
/// only the loops are exchanged: a block of entries stays in registers across the whole list,
/// and the block of `m`'s columns it reads stays in cache across the rows.
struct Combinations<'a> {
    terms: &'a Terms,
    coef: &'a [f64],
    row_step: usize,
    term_step: usize,
    m: &'a [f64],
    stride: usize,
    start: Start<'a>,
}

/// What the combinations of [`Combinations`] start from.
enum Start<'a> {
    /// The output's current entries (the sums accumulate onto them).
    Out,
    /// 0.0.
    Zero,
    /// The same row for every output (the biases).
    Row(&'a [f64]),
}

/// Outputs per register block of [`Combinations::write`]: 32 `f64` are 8 AVX2 registers (16
/// SSE2 ones), which leaves room for the operands.
const BLOCK: usize = 32;

impl Combinations<'_> {
    /// Writes the combinations into the rows of `out` (`width` entries each).
    ///
    /// Blocks are [`BLOCK`] wide, then 8, then one block of the 1–7 entries left (each width a
    /// separate instance of [`Combinations::block`], so narrow layers — the 5 action values —
    /// also keep their accumulators in registers).
    fn write(&self, out: &mut [f64], width: usize) {
        let mut col = 0;
        while col + BLOCK <= width {
            self.block::<BLOCK>(out, width, col);
            col += BLOCK;
        }
        while col + 8 <= width {
            self.block::<8>(out, width, col);
            col += 8;
        }
        match width - col {
            0 => {}
            1 => self.block::<1>(out, width, col),
            2 => self.block::<2>(out, width, col),
            3 => self.block::<3>(out, width, col),
            4 => self.block::<4>(out, width, col),
            5 => self.block::<5>(out, width, col),
            6 => self.block::<6>(out, width, col),
            _ => self.block::<7>(out, width, col),
        }
    }

    /// Columns `col..col + N`, row after row, accumulated in a local array the compiler keeps
    /// in registers.
    ///
    /// A narrow block (fewer than 16 columns) has too few independent additions per term to
    /// hide their latency, so it takes two rows at a time, alternating their terms (each row
    /// still adds its own terms in order).
    fn block<const N: usize>(&self, out: &mut [f64], width: usize, col: usize) {
        let terms = self.terms;
        let mut rows = out.chunks_exact_mut(width).enumerate();
        while let Some((o, y)) = rows.next() {
            let y: &mut [f64; N] = (&mut y[col..col + N])
                .try_into()
                .expect("a block of N entries");
            let next = if N < 16 { rows.next() } else { None };
            let Some((p, z)) = next else {
                if matches!(self.start, Start::Out) && terms.is_empty(o) {
                    continue; // nothing to add (a weight row whose input was 0 in every sample)
                }
                let mut acc = self.initial(y, col);
                terms.for_each(o, |r| self.add_term(&mut acc, o, r, col));
                *y = acc;
                continue;
            };
            let z: &mut [f64; N] = (&mut z[col..col + N])
                .try_into()
                .expect("a block of N entries");
            let (mut a, mut b) = (self.initial(y, col), self.initial(z, col));
            for w in 0..terms.words {
                let (mut bits_o, mut bits_p) = (terms.word(o, w), terms.word(p, w));
                while bits_o | bits_p != 0 {
                    if bits_o != 0 {
                        let r = w * 64 + bits_o.trailing_zeros() as usize;
                        self.add_term(&mut a, o, r, col);
                        bits_o &= bits_o - 1;
                    }
                    if bits_p != 0 {
                        let r = w * 64 + bits_p.trailing_zeros() as usize;
                        self.add_term(&mut b, p, r, col);
                        bits_p &= bits_p - 1;
                    }
                }
            }
            (*y, *z) = (a, b);
        }
    }

    /// Where a block's accumulators start (`y`: the output's current entries).
    #[inline(always)]
    fn initial<const N: usize>(&self, y: &[f64; N], col: usize) -> [f64; N] {
        match self.start {
            Start::Out => *y,
            Start::Zero => [0.0; N],
            Start::Row(row) => row[col..col + N].try_into().expect("a block of N entries"),
        }
    }

    /// `acc[t] += c(o, r) · m[r · stride + col + t]`, fused (one rounding).
    #[inline(always)]
    fn add_term<const N: usize>(&self, acc: &mut [f64; N], o: usize, r: usize, col: usize) {
        let v = self.coef[o * self.row_step + r * self.term_step];
        let row: &[f64; N] = self.m[r * self.stride + col..][..N]
            .try_into()
            .expect("a block of N entries");
        for (a, &x) in acc.iter_mut().zip(row) {
            *a = v.mul_add(x, *a);
        }
    }
}

/// Whether every entry of `w` is finite (no early exit, so it vectorises).
fn all_finite(w: &[f64]) -> bool {
    w.iter().fold(true, |ok, x| ok & x.is_finite())
}

/// `wt[j · n_in + i] = w[i · n_out + j]`, four rows of `wt` (one 4-wide read of a row of `w`)
/// at a time.
fn transpose(w: &[f64], n_in: usize, n_out: usize, wt: &mut [f64]) {
    let fours = n_out / 4 * 4;
    for j0 in (0..fours).step_by(4) {
        let (r0, rest) = wt[j0 * n_in..(j0 + 4) * n_in].split_at_mut(n_in);
        let (r1, rest) = rest.split_at_mut(n_in);
        let (r2, r3) = rest.split_at_mut(n_in);
        for (i, wi) in w.chunks_exact(n_out).take(n_in).enumerate() {
            let q: &[f64; 4] = wi[j0..j0 + 4].try_into().expect("four columns");
            (r0[i], r1[i], r2[i], r3[i]) = (q[0], q[1], q[2], q[3]);
        }
    }
    for j in fours..n_out {
        for (i, t) in wt[j * n_in..(j + 1) * n_in].iter_mut().enumerate() {
            *t = w[i * n_out + j];
        }
    }
}

/// Grows `buf` to at least `len` entries (never shrinks).
fn grow(buf: &mut Vec<f64>, len: usize) {
    if buf.len() < len {
        buf.resize(len, 0.0);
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
