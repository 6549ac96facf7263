//! `MlpPolicy`'s blocked kernels against a naive reference: the definition of the network
//! written as plain per-output loops (one accumulator per output, inputs ascending, every term
//! a fused multiply-add `x.mul_add(w, acc)` rounded once, an input that is exactly 0
//! contributing no term — what the kernels promise), compared bit for bit on seeded random
//! networks, inputs and output gradients; and one network small enough to work out by hand,
//! whose values and gradients are exactly those of single rounding.
//!
//! The cases cover shapes with and without full register blocks (widths below, at and past
//! 32), batch sizes 1 to 37, inputs and gradients with exact zeros (ReLU outputs, the TD
//! loss's one non-zero entry per row), biases of −0.0, and a non-finite weight (where the
//! kernels keep every term).

use qpolicy::{MlpConfig, MlpPolicy, Policy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Layer `l`'s weights (input-major) and biases inside the flat parameter vector.
fn layer<'a>(params: &'a [f64], sizes: &[usize], l: usize) -> (&'a [f64], &'a [f64]) {
    let off: usize = (0..l).map(|k| sizes[k] * sizes[k + 1] + sizes[k + 1]).sum();
    let (n_in, n_out) = (sizes[l], sizes[l + 1]);
    params[off..off + n_in * n_out + n_out].split_at(n_in * n_out)
}

/// Every layer's activations: `acts[0]` the observations, `acts[L]` the values.
fn reference_forward(params: &[f64], sizes: &[usize], obs: &[f64], batch: usize) -> Vec<Vec<f64>> {
    let n_layers = sizes.len() - 1;
    let mut acts = vec![obs.to_vec()];
    for l in 0..n_layers {
        let (n_in, n_out) = (sizes[l], sizes[l + 1]);
        let (w, b) = layer(params, sizes, l);
        let x = &acts[l];
        let mut y = vec![0.0; batch * n_out];
        for s in 0..batch {
            for j in 0..n_out {
                let mut acc = b[j];
                for i in 0..n_in {
                    let xi = x[s * n_in + i];
                    if xi != 0.0 {
                        acc = xi.mul_add(w[i * n_out + j], acc);
                    }
                }
                y[s * n_out + j] = if l + 1 < n_layers { acc.max(0.0) } else { acc };
            }
        }
        acts.push(y);
    }
    acts
}

/// Adds `∂L/∂params` for output gradient `d_values` into `grads`: biases `Σ_s δ_sj`, weights
/// `Σ_s x_si δ_sj` over the samples whose input is not 0 (both samples ascending), and the
/// deltas of a hidden layer's outputs `Σ_j W_ij δ_sj` (j ascending from 0.0) where the
/// output is positive.
fn reference_backward(
    params: &[f64],
    sizes: &[usize],
    acts: &[Vec<f64>],
    d_values: &[f64],
    batch: usize,
    grads: &mut [f64],
) {
    let n_layers = sizes.len() - 1;
    let mut delta = d_values.to_vec();
    for l in (0..n_layers).rev() {
        let (n_in, n_out) = (sizes[l], sizes[l + 1]);
        let off: usize = (0..l).map(|k| sizes[k] * sizes[k + 1] + sizes[k + 1]).sum();
        let x = &acts[l];
        for j in 0..n_out {
            for s in 0..batch {
                grads[off + n_in * n_out + j] += delta[s * n_out + j];
            }
        }
        for i in 0..n_in {
            for j in 0..n_out {
                for s in 0..batch {
                    let xi = x[s * n_in + i];
                    if xi != 0.0 {
                        let g = &mut grads[off + i * n_out + j];
                        *g = xi.mul_add(delta[s * n_out + j], *g);
                    }
                }
            }
        }
        if l > 0 {
            let (w, _) = layer(params, sizes, l);
            let mut prev = vec![0.0; batch * n_in];
            for s in 0..batch {
                for i in 0..n_in {
                    let mut acc = 0.0;
                    for j in 0..n_out {
                        acc = w[i * n_out + j].mul_add(delta[s * n_out + j], acc);
                    }
                    prev[s * n_in + i] = if x[s * n_in + i] > 0.0 { acc } else { 0.0 };
                }
            }
            delta = prev;
        }
    }
}

/// What a case changes from a plain random network.
#[derive(Clone, Copy)]
struct Variant {
    /// Fraction of observation entries set to exactly 0.
    zero_obs: f64,
    /// The output gradient has one non-zero entry per row (the TD loss's shape).
    one_hot_grad: bool,
    /// Every other bias is −0.0, and the first sample's observation is all zeros (so a
    /// −0.0 bias is the whole sum of its output).
    negative_zero_biases: bool,
    /// One weight of the last layer is +∞.
    infinite_weight: bool,
}

const PLAIN: Variant = Variant {
    zero_obs: 0.0,
    one_hot_grad: false,
    negative_zero_biases: false,
    infinite_weight: false,
};

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Two forward + backward rounds (the second accumulating onto the first's gradient) of the
/// kernels and of the reference, compared bit for bit.
fn check(hidden: &[usize], d: usize, a: usize, batch: usize, v: Variant, seed: u64) {
    let name = format!("hidden {hidden:?}, D {d}, A {a}, batch {batch}, seed {seed}");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let config = MlpConfig {
        hidden: hidden.to_vec(),
        ..MlpConfig::default()
    };
    let mut p = MlpPolicy::new(config, d, a, &mut rng).expect("build");
    let sizes = p.sizes().to_vec();
    // random biases, so ReLU units sit on both sides of the kink
    let mut params: Vec<f64> = p
        .params()
        .iter()
        .map(|w| w + rng.random_range(-0.3..0.3))
        .collect();
    for l in 0..sizes.len() - 1 {
        let off: usize = (0..l).map(|k| sizes[k] * sizes[k + 1] + sizes[k + 1]).sum();
        let b_off = off + sizes[l] * sizes[l + 1];
        if v.negative_zero_biases {
            for j in (0..sizes[l + 1]).step_by(2) {
                params[b_off + j] = -0.0;
            }
        }
        if v.infinite_weight && l + 2 == sizes.len() {
            params[off + sizes[l + 1] + 1] = f64::INFINITY;
        }
    }
    p.set_params(&params).expect("set");
    let mut want_grads = vec![0.0; params.len()];
    for round in 0..2 {
        let obs: Vec<f64> = (0..batch * d)
            .map(|k| {
                if rng.random_bool(v.zero_obs) || (v.negative_zero_biases && k < d) {
                    0.0
                } else {
                    rng.random_range(-1.0..1.0)
                }
            })
            .collect();
        let d_values: Vec<f64> = (0..batch)
            .flat_map(|_| {
                let hot = rng.random_range(0..a);
                (0..a)
                    .map(|k| {
                        if v.one_hot_grad && k != hot {
                            0.0
                        } else {
                            rng.random_range(-1.0..1.0)
                        }
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        let acts = reference_forward(&params, &sizes, &obs, batch);
        let mut values = vec![0.0; batch * a];
        p.forward(&obs, batch, &mut values).expect("forward");
        assert_eq!(
            bits(&values),
            bits(&acts[sizes.len() - 1]),
            "{name}: values, round {round}"
        );
        reference_backward(&params, &sizes, &acts, &d_values, batch, &mut want_grads);
        p.backward(&d_values).expect("backward");
        assert_eq!(
            bits(p.grads()),
            bits(&want_grads),
            "{name}: gradients, round {round}"
        );
    }
}

#[test]
fn kernels_match_the_reference_bit_for_bit() {
    let shapes: [(&[usize], usize, usize); 7] = [
        (&[64, 64], 16, 5),
        (&[6], 16, 5),
        (&[], 6, 3),
        (&[7, 5, 9], 4, 2),
        (&[33, 65], 40, 31),
        (&[32], 32, 32),
        (&[100], 3, 70),
    ];
    let mut seed = 1;
    for (hidden, d, a) in shapes {
        for batch in [1, 2, 5, 32, 37] {
            check(hidden, d, a, batch, PLAIN, seed);
            check(
                hidden,
                d,
                a,
                batch,
                Variant {
                    zero_obs: 0.3,
                    one_hot_grad: true,
                    ..PLAIN
                },
                seed + 1,
            );
            seed += 2;
        }
    }
}

#[test]
fn kernels_match_the_reference_on_signed_zeros_and_infinities() {
    for (hidden, d, a) in [(&[64usize, 64][..], 16, 5), (&[9, 40][..], 5, 4)] {
        for batch in [1, 32] {
            let v = Variant {
                zero_obs: 0.5,
                one_hot_grad: true,
                negative_zero_biases: true,
                infinite_weight: false,
            };
            check(hidden, d, a, batch, v, 77);
            check(
                hidden,
                d,
                a,
                batch,
                Variant {
                    infinite_weight: true,
                    ..v
                },
                78,
            );
        }
    }
}

/// `x = 1 + 2⁻³⁰` squared is `1 + 2⁻²⁹ + 2⁻⁶⁰`, which needs 61 bits: rounded to a double it is
/// `1 + 2⁻²⁹`. So `x · x − 1` is `2⁻²⁹ + 2⁻⁶⁰` (exact: `2⁻²⁹ · (1 + 2⁻³¹)` fits in 53 bits)
/// when the product is accumulated with one rounding, and `2⁻²⁹` with two.
const X: f64 = 1.0 + 1.0 / (1u64 << 30) as f64;
const FUSED: f64 = 1.0 / (1u64 << 29) as f64 + 1.0 / (1u64 << 60) as f64;

#[test]
fn a_product_and_its_accumulator_are_rounded_once() {
    assert_ne!(
        FUSED,
        X * X - 1.0,
        "the case separates one rounding from two"
    );
    // 1 → 1 → 2: hidden h = relu(x · 1 + 0), values y_j = b_j + h · W1_j; with x = 1, h = 1
    // (exact), W1 = [1, X], b = [−1, −1]:
    //   y = [1 · 1 − 1, X · 1 − 1] = [0, 2⁻³⁰] (single products, exact either way);
    // with output gradient δ = [−1, X]:
    //   ∂h = W1_0 δ_0 + W1_1 δ_1 = −1 + X · X = FUSED (the first term starts from 0.0), so
    //   ∂W0 = ∂b0 = FUSED per sample (h > 0, x = 1), ∂W1 = h δ = δ, ∂b1 = δ.
    // Batch 1 takes the dot-product input deltas, batch 4 the transposed combinations; four
    // equal samples sum exactly (k · FUSED needs at most 34 bits for k ≤ 4).
    for batch in [1usize, 4] {
        let config = MlpConfig {
            hidden: vec![1],
            ..MlpConfig::default()
        };
        let mut p = MlpPolicy::zeros(config, 1, 2).expect("build");
        // layer 0: W0 = [1], b0 = [0]; layer 1: W1 = [1, X], b1 = [−1, −1]
        p.set_params(&[1.0, 0.0, 1.0, X, -1.0, -1.0]).expect("set");
        let mut values = vec![0.0; 2 * batch];
        p.forward(&vec![1.0; batch], batch, &mut values)
            .expect("forward");
        let want: Vec<f64> = (0..batch).flat_map(|_| [0.0, X - 1.0]).collect();
        assert_eq!(bits(&values), bits(&want), "values, batch {batch}");
        p.zero_grad();
        let d: Vec<f64> = (0..batch).flat_map(|_| [-1.0, X]).collect();
        p.backward(&d).expect("backward");
        let k = batch as f64;
        let want = [k * FUSED, k * FUSED, -k, k * X, -k, k * X];
        assert_eq!(bits(p.grads()), bits(&want), "gradients, batch {batch}");
    }
}
