//! Forward + backward of every policy kind at batch 1, 32 and 256, one thread.
//!
//! `cargo bench -p qpolicy --bench policies`. Divan reports time per call and, via the item
//! counter, samples per second; µs per sample = time / batch. The benchmark names carry the
//! parameter counts (`quantum_5q_130p`: 120 angles + 10 head).
//!
//! `faer_*` run the same MLP written with faer matrix products, to justify the plain-loop
//! kernels `MlpPolicy` keeps (see `qpolicy::mlp`). `*_forward` time forward alone (the
//! acting and target-network calls); `mlp_64x64_5573p_td_step` is the policy work of one
//! training step (target forward, actor forward and backward from a TD-shaped gradient).

use divan::Bencher;
use divan::counter::ItemsCount;
use faer::{Accum, MatMut, MatRef, Par};
use qpolicy::{MlpConfig, MlpPolicy, Policy, QuantumConfig, QuantumPolicy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const BATCHES: &[usize] = &[1, 32, 256];
const D: usize = 16;
const A: usize = 5;

fn main() {
    check_faer_matches_loops();
    divan::main();
}

fn rng() -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(7)
}

fn inputs(batch: usize, a: usize) -> (Vec<f64>, Vec<f64>) {
    let mut r = rng();
    let x = (0..batch * D).map(|_| r.random_range(-1.0..=1.0)).collect();
    let dv = (0..batch * a).map(|_| r.random_range(-1.0..=1.0)).collect();
    (x, dv)
}

fn run_fwd_bwd(bencher: Bencher, mut p: impl Policy, batch: usize) {
    let (x, dv) = inputs(batch, p.action_count());
    let mut v = vec![0.0; batch * p.action_count()];
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        p.forward(divan::black_box(&x), batch, &mut v)
            .expect("forward");
        p.backward(&dv).expect("backward");
    });
}

fn run_fwd(bencher: Bencher, mut p: impl Policy, batch: usize) {
    let (x, _) = inputs(batch, p.action_count());
    let mut v = vec![0.0; batch * p.action_count()];
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        p.forward(divan::black_box(&x), batch, &mut v)
            .expect("forward");
    });
}

fn quantum(q: usize) -> QuantumPolicy {
    QuantumPolicy::new(QuantumConfig::default(), D, q, &mut rng()).expect("quantum")
}

fn mlp_default() -> MlpPolicy {
    MlpPolicy::new(MlpConfig::default(), D, A, &mut rng()).expect("mlp")
}

fn mlp_matched() -> MlpPolicy {
    let c = MlpConfig::param_matched(D, A, 130).expect("matched");
    MlpPolicy::new(c, D, A, &mut rng()).expect("mlp")
}

#[divan::bench(args = BATCHES)]
fn quantum_5q_130p(bencher: Bencher, batch: usize) {
    run_fwd_bwd(bencher, quantum(5), batch);
}

#[divan::bench(args = BATCHES)]
fn quantum_4q_104p(bencher: Bencher, batch: usize) {
    run_fwd_bwd(bencher, quantum(4), batch);
}

#[divan::bench(args = BATCHES)]
fn mlp_64x64_5573p(bencher: Bencher, batch: usize) {
    run_fwd_bwd(bencher, mlp_default(), batch);
}

#[divan::bench(args = BATCHES)]
fn mlp_matched_137p(bencher: Bencher, batch: usize) {
    run_fwd_bwd(bencher, mlp_matched(), batch);
}

/// The policy work of one training step at batch 32 (TRAINING.md): the target network's
/// forward on the next observations, the actor's forward and its backward from the TD loss's
/// gradient, which is non-zero only at the taken action of each row.
#[divan::bench]
fn mlp_64x64_5573p_td_step(bencher: Bencher) {
    let batch = 32;
    let (mut actor, mut target) = (mlp_default(), mlp_default());
    let obs = inputs(batch, A).0;
    let mut dv = vec![0.0; batch * A];
    for (k, row) in dv.chunks_exact_mut(A).enumerate() {
        row[k % A] = 0.01 * (k as f64 - 16.0);
    }
    let mut v = vec![0.0; batch * A];
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        target
            .forward(divan::black_box(&obs), batch, &mut v)
            .expect("forward");
        actor
            .forward(divan::black_box(&obs), batch, &mut v)
            .expect("forward");
        actor.zero_grad();
        actor.backward(&dv).expect("backward");
    });
}

#[divan::bench(args = BATCHES)]
fn faer_mlp_64x64_5573p(bencher: Bencher, batch: usize) {
    let mut f = FaerMlp::new(&mlp_default());
    let (x, dv) = inputs(batch, A);
    let mut v = vec![0.0; batch * A];
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        f.forward(divan::black_box(&x), batch, &mut v);
        f.backward(&dv, batch);
    });
}

#[divan::bench(args = BATCHES)]
fn faer_mlp_matched_137p(bencher: Bencher, batch: usize) {
    let mut f = FaerMlp::new(&mlp_matched());
    let (x, dv) = inputs(batch, A);
    let mut v = vec![0.0; batch * A];
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        f.forward(divan::black_box(&x), batch, &mut v);
        f.backward(&dv, batch);
    });
}

#[divan::bench(args = BATCHES)]
fn quantum_5q_130p_forward(bencher: Bencher, batch: usize) {
    run_fwd(bencher, quantum(5), batch);
}

#[divan::bench(args = BATCHES)]
fn mlp_64x64_5573p_forward(bencher: Bencher, batch: usize) {
    run_fwd(bencher, mlp_default(), batch);
}

/// The MLP of `MlpPolicy` (same parameter layout) with faer matrix products: a layer is
/// `Y = X · W + 1 bᵀ` with `X` batch × n_in and `W` n_in × n_out, both row-major.
struct FaerMlp {
    sizes: Vec<usize>,
    offsets: Vec<usize>,
    params: Vec<f64>,
    grads: Vec<f64>,
    acts: Vec<Vec<f64>>,
    delta: Vec<f64>,
    delta_prev: Vec<f64>,
}

impl FaerMlp {
    fn new(p: &MlpPolicy) -> FaerMlp {
        let sizes = p.sizes().to_vec();
        let mut offsets = Vec::new();
        let mut n = 0;
        for l in 0..sizes.len() - 1 {
            offsets.push(n);
            n += sizes[l] * sizes[l + 1] + sizes[l + 1];
        }
        let max_b = 256;
        let w = sizes.iter().copied().max().unwrap_or(0);
        FaerMlp {
            acts: sizes.iter().map(|&s| vec![0.0; max_b * s]).collect(),
            sizes,
            offsets,
            params: p.params().to_vec(),
            grads: vec![0.0; n],
            delta: vec![0.0; max_b * w],
            delta_prev: vec![0.0; max_b * w],
        }
    }

    fn forward(&mut self, obs: &[f64], batch: usize, values: &mut [f64]) {
        let nl = self.sizes.len() - 1;
        self.acts[0][..obs.len()].copy_from_slice(obs);
        for l in 0..nl {
            let (ni, no) = (self.sizes[l], self.sizes[l + 1]);
            let off = self.offsets[l];
            let w = MatRef::from_row_major_slice(&self.params[off..off + ni * no], ni, no);
            let b = &self.params[off + ni * no..off + ni * no + no];
            let (lo, hi) = self.acts.split_at_mut(l + 1);
            let y = &mut hi[0][..batch * no];
            for row in y.chunks_exact_mut(no) {
                row.copy_from_slice(b);
            }
            let x = MatRef::from_row_major_slice(&lo[l][..batch * ni], batch, ni);
            let ym = MatMut::from_row_major_slice_mut(y, batch, no);
            faer::linalg::matmul::matmul(ym, Accum::Add, x, w, 1.0, Par::Seq);
            if l + 1 < nl {
                for v in y.iter_mut() {
                    *v = v.max(0.0);
                }
            }
        }
        values.copy_from_slice(&self.acts[nl][..batch * self.sizes[nl]]);
    }

    fn backward(&mut self, dv: &[f64], batch: usize) {
        let nl = self.sizes.len() - 1;
        self.delta[..dv.len()].copy_from_slice(dv);
        for l in (0..nl).rev() {
            let (ni, no) = (self.sizes[l], self.sizes[l + 1]);
            let off = self.offsets[l];
            let x = MatRef::from_row_major_slice(&self.acts[l][..batch * ni], batch, ni);
            let d = MatRef::from_row_major_slice(&self.delta[..batch * no], batch, no);
            let (gw, gb) = self.grads[off..off + ni * no + no].split_at_mut(ni * no);
            let gwm = MatMut::from_row_major_slice_mut(gw, ni, no);
            faer::linalg::matmul::matmul(gwm, Accum::Add, x.transpose(), d, 1.0, Par::Seq);
            for row in self.delta[..batch * no].chunks_exact(no) {
                for (g, &r) in gb.iter_mut().zip(row) {
                    *g += r;
                }
            }
            if l > 0 {
                let w = MatRef::from_row_major_slice(&self.params[off..off + ni * no], ni, no);
                let dp =
                    MatMut::from_row_major_slice_mut(&mut self.delta_prev[..batch * ni], batch, ni);
                faer::linalg::matmul::matmul(dp, Accum::Replace, d, w.transpose(), 1.0, Par::Seq);
                for (g, &a) in self.delta_prev[..batch * ni]
                    .iter_mut()
                    .zip(&self.acts[l][..batch * ni])
                {
                    if a <= 0.0 {
                        *g = 0.0;
                    }
                }
                std::mem::swap(&mut self.delta, &mut self.delta_prev);
            }
        }
    }
}

/// The faer version computes what `MlpPolicy` computes (to rounding), so the timings
/// compare like with like.
fn check_faer_matches_loops() {
    for mut p in [mlp_default(), mlp_matched()] {
        let batch = 32;
        let (x, dv) = inputs(batch, A);
        let mut f = FaerMlp::new(&p);
        let (mut v1, mut v2) = (vec![0.0; batch * A], vec![0.0; batch * A]);
        p.forward(&x, batch, &mut v1).expect("forward");
        p.backward(&dv).expect("backward");
        f.forward(&x, batch, &mut v2);
        f.backward(&dv, batch);
        let close = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= 1e-10 * (1.0 + x.abs()))
        };
        assert!(close(&v1, &v2), "faer MLP values differ");
        assert!(close(p.grads(), &f.grads), "faer MLP gradients differ");
    }
}
