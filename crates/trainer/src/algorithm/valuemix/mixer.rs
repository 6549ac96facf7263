//! How the agents' values `Q_i` become the team's `Q_tot`: VDN's sum, or QMIX's monotonic
//! mixing network whose weights come from hypernetworks on the global state.
//!
//! QMIX (Rashid et al. 2018, with PyMARL's layer shapes), for `n` agents, embedding `E`,
//! state `s`:
//!
//! ```text
//! W₁ = |H₁(s)|  (n × E)     b₁ = B₁(s)  (E, linear)
//! W₂ = |H₂(s)|  (E)         v  = V(s)   (S → E → 1, ReLU)
//! h  = elu(Q W₁ + b₁)       Q_tot = h · W₂ + v
//! ```
//!
//! `H₁` and `H₂` are ReLU MLPs with `[qmix] hypernet_hidden`. Since `W₁, W₂ ≥ 0` and
//! `elu' > 0`, `∂Q_tot/∂Q_i = Σ_e W₁[i,e] elu'(z_e) W₂[e] ≥ 0`: the arg-max of `Q_tot` is
//! the agents' own arg-maxes. `exp` is `libm`'s, so the bits do not depend on the CPU.

use qpolicy::{MlpConfig, MlpPolicy, Policy, PolicyError};
use rand_chacha::ChaCha8Rng;

use crate::config::QmixConfig;

/// The mixer of a value-decomposition learner.
#[derive(Debug, Clone)]
pub enum Mixer {
    /// VDN: `Q_tot = Σ_i Q_i`, no parameters.
    Sum,
    /// QMIX's monotonic mixing network.
    Monotonic(Box<Hypernet>),
}

impl Mixer {
    /// `Q_tot` of `rows` rows: `q` is `rows × n` (the values of agents that did not act are
    /// 0), `states` `rows × S`; `out` gets `rows` values.
    pub fn forward(
        &mut self,
        q: &[f64],
        states: &[f64],
        rows: usize,
        out: &mut [f64],
    ) -> Result<(), PolicyError> {
        match self {
            Mixer::Sum => {
                let n = q.len() / rows.max(1);
                for (o, row) in out.iter_mut().zip(q.chunks_exact(n.max(1))) {
                    *o = row.iter().sum();
                }
                Ok(())
            }
            Mixer::Monotonic(h) => h.forward(q, states, rows, out),
        }
    }

    /// For `d_tot = ∂L/∂Q_tot` of the last forward's rows: `∂L/∂Q` into `d_q` (`rows × n`)
    /// and, for QMIX, `∂L/∂θ` added into the hypernetworks' gradients.
    pub fn backward(&mut self, d_tot: &[f64], d_q: &mut [f64]) -> Result<(), PolicyError> {
        match self {
            Mixer::Sum => {
                let n = d_q.len() / d_tot.len().max(1);
                for (row, &g) in d_q.chunks_exact_mut(n.max(1)).zip(d_tot) {
                    row.iter_mut().for_each(|d| *d = g);
                }
                Ok(())
            }
            Mixer::Monotonic(h) => h.backward(d_tot, d_q),
        }
    }

    /// The hypernetworks (`None` for VDN).
    pub fn hypernet(&self) -> Option<&Hypernet> {
        match self {
            Mixer::Sum => None,
            Mixer::Monotonic(h) => Some(h),
        }
    }

    /// The hypernetworks, writable (`None` for VDN).
    pub fn hypernet_mut(&mut self) -> Option<&mut Hypernet> {
        match self {
            Mixer::Sum => None,
            Mixer::Monotonic(h) => Some(h),
        }
    }
}

/// QMIX's four hypernetworks on the state and the caches of their last forward pass.
#[derive(Debug, Clone)]
pub struct Hypernet {
    n: usize,
    embed: usize,
    /// `H₁`, `B₁`, `H₂`, `V`, in the order of the flat parameter vector.
    nets: [MlpPolicy; 4],
    /// The outputs of the last forward, per net (batch-major).
    outs: [Vec<f64>; 4],
    /// The agents' values of the last forward (`rows × n`).
    q: Vec<f64>,
    /// Pre-activations `z = Q W₁ + b₁` (`rows × E`).
    z: Vec<f64>,
    /// Scratch of the backward pass, per net.
    d_outs: [Vec<f64>; 4],
}

/// `elu(z)` and `elu'(z)` (α = 1).
fn elu(z: f64) -> (f64, f64) {
    if z > 0.0 {
        (z, 1.0)
    } else {
        let e = libm::exp(z);
        (e - 1.0, e)
    }
}

/// `d|x|/dx`, 0 at 0.
fn abs_slope(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

impl Hypernet {
    /// The mixer of `n` agents on states of dimension `state_dim`, initialised from `rng`
    /// (PyTorch's default uniform layers, as every MLP here).
    pub fn new(
        config: &QmixConfig,
        n: usize,
        state_dim: usize,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, PolicyError> {
        let e = config.embed_dim;
        let lr = config.learning_rate;
        let mlp = |hidden: Vec<usize>, out: usize, rng: &mut ChaCha8Rng| {
            MlpPolicy::new(
                MlpConfig {
                    hidden,
                    learning_rate: lr,
                },
                state_dim,
                out,
                rng,
            )
        };
        let h = &config.hypernet_hidden;
        let nets = [
            mlp(h.clone(), n * e, rng)?,
            mlp(Vec::new(), e, rng)?,
            mlp(h.clone(), e, rng)?,
            mlp(vec![e], 1, rng)?,
        ];
        Ok(Self {
            n,
            embed: e,
            nets,
            outs: Default::default(),
            q: Vec::new(),
            z: Vec::new(),
            d_outs: Default::default(),
        })
    }

    /// Number of parameters of the four hypernetworks.
    pub fn param_len(&self) -> usize {
        self.nets.iter().map(|m| m.params().len()).sum()
    }

    /// The flat parameter vector (`H₁`, `B₁`, `H₂`, `V`) into `out`.
    pub fn params_into(&self, out: &mut Vec<f64>) {
        out.clear();
        self.nets
            .iter()
            .for_each(|m| out.extend_from_slice(m.params()));
    }

    /// The flat gradient, in [`Hypernet::params_into`]'s order, into `out`.
    pub fn grads_into(&self, out: &mut Vec<f64>) {
        out.clear();
        self.nets
            .iter()
            .for_each(|m| out.extend_from_slice(m.grads()));
    }

    /// Overwrite the parameters with a flat vector of [`Hypernet::param_len`] entries.
    pub fn set_params(&mut self, flat: &[f64]) -> Result<(), PolicyError> {
        if flat.len() != self.param_len() {
            return Err(PolicyError::ParamLength {
                expected: self.param_len(),
                got: flat.len(),
            });
        }
        let mut at = 0;
        for m in &mut self.nets {
            let k = m.params().len();
            m.set_params(&flat[at..at + k])?;
            at += k;
        }
        Ok(())
    }

    /// Zero every hypernetwork's gradient.
    pub fn zero_grad(&mut self) {
        self.nets.iter_mut().for_each(Policy::zero_grad);
    }

    /// `W₁` of row `r` of the last forward, agent `i`, unit `e` (for tests).
    fn w1(&self, r: usize, i: usize, e: usize) -> f64 {
        self.outs[0][r * self.n * self.embed + i * self.embed + e].abs()
    }

    /// See [`Mixer::forward`].
    fn forward(
        &mut self,
        q: &[f64],
        states: &[f64],
        rows: usize,
        out: &mut [f64],
    ) -> Result<(), PolicyError> {
        let (n, e) = (self.n, self.embed);
        for (net, o) in self.nets.iter_mut().zip(&mut self.outs) {
            o.resize(rows * net.action_count(), 0.0);
            net.forward(states, rows, o)?;
        }
        self.q.clear();
        self.q.extend_from_slice(&q[..rows * n]);
        self.z.resize(rows * e, 0.0);
        for (r, total) in out.iter_mut().enumerate().take(rows) {
            let mut tot = self.outs[3][r];
            for k in 0..e {
                let mut z = self.outs[1][r * e + k];
                for i in 0..n {
                    z = self.q[r * n + i].mul_add(self.w1(r, i, k), z);
                }
                self.z[r * e + k] = z;
                tot = elu(z).0.mul_add(self.outs[2][r * e + k].abs(), tot);
            }
            *total = tot;
        }
        Ok(())
    }

    /// See [`Mixer::backward`].
    fn backward(&mut self, d_tot: &[f64], d_q: &mut [f64]) -> Result<(), PolicyError> {
        let (n, e) = (self.n, self.embed);
        let rows = d_tot.len();
        for (d, o) in self.d_outs.iter_mut().zip(&self.outs) {
            d.clear();
            d.resize(o.len(), 0.0);
        }
        for r in 0..rows {
            let g = d_tot[r];
            self.d_outs[3][r] = g;
            for i in 0..n {
                d_q[r * n + i] = 0.0;
            }
            for k in 0..e {
                let (h, slope) = elu(self.z[r * e + k]);
                let w2 = self.outs[2][r * e + k];
                self.d_outs[2][r * e + k] = g * h * abs_slope(w2);
                let dz = g * w2.abs() * slope;
                self.d_outs[1][r * e + k] = dz;
                for i in 0..n {
                    let at = r * n * e + i * e + k;
                    self.d_outs[0][at] = dz * self.q[r * n + i] * abs_slope(self.outs[0][at]);
                    d_q[r * n + i] = dz.mul_add(self.outs[0][at].abs(), d_q[r * n + i]);
                }
            }
        }
        for (net, d) in self.nets.iter_mut().zip(&self.d_outs) {
            net.backward(d)?;
        }
        Ok(())
    }
}
