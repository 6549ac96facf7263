//! [`QuantumPolicy`]: the paper's Q-policy — a data re-uploading circuit on `q = A` qubits,
//! simulated with `qsim`, read out as `⟨Z_k⟩` and scaled by a classical head.
//!
//! # The circuit
//!
//! All qubits start in `|0…0⟩` (qubit 0 is the most significant bit, as in `qsim`). The
//! observation `x` (length `D`) is cut into `reps = ceil(D / q)` chunks of `q`, the last
//! possibly shorter. For re-upload `r = 0 … reps−1`:
//!
//! 1. **encoder**: for `k = 0 … len(chunk r) − 1`, gate `G_r(π · x[r·q + k])` on qubit `k`,
//!    where `G_r = encoder[r % encoder.len()]` ∈ {RX, RY, RZ} (default RY on every
//!    re-upload); qubits beyond a short last chunk are not rotated;
//! 2. **Q-layer**: `n_blocks × n_layers_per_block` layers, each
//!    - `u3cu3`: `U3(θ, φ, λ)` on qubits `0 … q−1`, then `CU3(θ, φ, λ)` on the ring pairs
//!      `(0,1), (1,2), …, (q−2,q−1), (q−1,0)` (control first; for `q = 2` the pairs are
//!      `(0,1), (1,0)`; for `q = 1` there is no ring);
//!    - `cu3`: the CU3 ring only.
//!
//! Then `z_k = ⟨Z_k⟩` and the values are `Q(a) = w_a · z_a + b_a` (trainable head) or
//! `Q(a) = s · z_a` (fixed head of scale `s`).
//!
//! # Parameter order
//!
//! The flat vector is the gate angles in circuit order, then the head:
//!
//! ```text
//! for r in 0..reps, for block in 0..n_blocks, for layer in 0..n_layers_per_block:
//!     u3cu3: U3 of qubit 0 (θ, φ, λ), …, U3 of qubit q−1 (θ, φ, λ),
//!            CU3 of pair (0,1) (θ, φ, λ), …, CU3 of pair (q−1,0) (θ, φ, λ)
//!     cu3:   CU3 of pair (0,1) (θ, φ, λ), …, CU3 of pair (q−1,0) (θ, φ, λ)
//! then (trainable head only) w_0 … w_{A−1}, b_0 … b_{A−1}
//! ```
//!
//! # Noise and shots
//!
//! With `noise` channel probabilities above 0 the circuit carries channels (after every gate
//! on each wire it touches, or on every wire after each re-upload block; depolarizing, then
//! amplitude damping, then phase damping) and runs on `qsim`'s density-matrix simulator;
//! otherwise on the state-vector one, exactly as without the keys. Readout error scales
//! `⟨Z⟩` by `1 − 2r`. With `shots = N` the values are `N`-shot estimates drawn from the
//! policy's shot stream ([`QuantumPolicy::set_shot_rng`]); see [`QuantumConfig::shots`] for
//! the gradients.
//!
//! Default (5 qubits, `D = 16`, one `u3cu3` layer): 4 × (15 + 15) = 120 angles + 10 head =
//! 130 parameters. [`QuantumPolicy::circuit`] returns the `qsim` circuit itself, whose
//! `Angle::Param(i)` slots index this vector and whose `Angle::Input { index, scale: π }`
//! slots index the observation.

use serde::{Deserialize, Serialize};

use qsim::{Angle, Batch, Circuit, GateKind, Vjp};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::{
    AngleInit, EncoderGate, GradientMethod, Head, LayerKind, NoiseAfter, QuantumConfig,
};
use crate::engine::Engine;
use crate::mlp::check_inputs;
use crate::{ParamCount, Policy, PolicyError};

/// The quantum Q-policy. See the module docs for the circuit and the parameter order.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(into = "QuantumState", try_from = "QuantumState")]
pub struct QuantumPolicy {
    config: QuantumConfig,
    obs_dim: usize,
    q: usize,
    n_angles: usize,
    circuit: Circuit,
    /// Sized for batch 1 at construction, rebuilt only when a larger batch arrives.
    sim: Engine,
    /// The stream shot estimates are drawn from (set by the trainer; not serialised).
    shot_rng: ChaCha8Rng,
    params: Vec<f64>,
    grads: Vec<f64>,
    /// `⟨Z⟩` of the last forward, `batch × q`.
    z: Vec<f64>,
    /// Observations of the last forward (parameter shift and finite differences rerun the
    /// circuit in `backward`).
    obs: Vec<f64>,
    /// `∂L/∂⟨Z⟩` scratch, and `⟨Z⟩` scratch for `vjp`.
    dz: Vec<f64>,
    z_tmp: Vec<f64>,
    /// Batch of the last successful forward (0: none).
    last_batch: usize,
    /// Rows of `z` that [`Policy::last_readout`] reports: the last forward's batch, or what
    /// `forward_rows` / `forward_each` left (which allow no backward, so `last_batch` is 0).
    readout_rows: usize,
    /// The acting path's parameter sets, one row of angles per lane (`forward_each`).
    lane_params: Vec<f64>,
}

/// What is serialised of a [`QuantumPolicy`]: configuration, shape and parameters (the
/// circuit and simulator are rebuilt from them).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuantumState {
    /// Configuration.
    pub config: QuantumConfig,
    /// Observation dimension.
    pub obs_dim: usize,
    /// Action count (= qubits).
    pub action_count: usize,
    /// Flat parameters.
    pub params: Vec<f64>,
}

impl From<QuantumPolicy> for QuantumState {
    fn from(p: QuantumPolicy) -> Self {
        QuantumState {
            obs_dim: p.obs_dim,
            action_count: p.q,
            config: p.config,
            params: p.params,
        }
    }
}

impl TryFrom<QuantumState> for QuantumPolicy {
    type Error = PolicyError;
    fn try_from(s: QuantumState) -> Result<Self, Self::Error> {
        let mut p = QuantumPolicy::with_params_zero(s.config, s.obs_dim, s.action_count)?;
        p.set_params(&s.params)?;
        Ok(p)
    }
}

/// Appends the configured channels on `wires` (none when the noise has no channels).
fn add_noise(
    c: &mut Circuit,
    channels: &[qsim::Channel],
    wires: &[usize],
) -> Result<(), PolicyError> {
    for &w in wires {
        for &ch in channels {
            c.channel(w, ch)?;
        }
    }
    Ok(())
}

/// The circuit of the module docs for `obs_dim` inputs on `q` qubits (with a device: the
/// logical circuit, which the device model compiles).
pub fn build_circuit(
    config: &QuantumConfig,
    obs_dim: usize,
    q: usize,
) -> Result<Circuit, PolicyError> {
    config.validate(obs_dim, q)?;
    logical_circuit(config, obs_dim, q)
}

/// [`build_circuit`] without the validation (which compiles a fixed device layout with it).
pub(crate) fn logical_circuit(
    config: &QuantumConfig,
    obs_dim: usize,
    q: usize,
) -> Result<Circuit, PolicyError> {
    let n_angles = config.param_count(obs_dim, q).quantum;
    let mut c = Circuit::with_slots(q, n_angles, obs_dim)?;
    let reps = QuantumConfig::reps(obs_dim, q);
    let channels = config.noise.channels();
    let every_gate = config.noise.after == NoiseAfter::EveryGate;
    let gate_noise: &[qsim::Channel] = if every_gate { &channels } else { &[] };
    let mut p = 0;
    let mut next3 = || {
        let a = [Angle::Param(p), Angle::Param(p + 1), Angle::Param(p + 2)];
        p += 3;
        a
    };
    for r in 0..reps {
        let gate = match config.encoder[r % config.encoder.len()] {
            EncoderGate::Rx => GateKind::RX,
            EncoderGate::Ry => GateKind::RY,
            EncoderGate::Rz => GateKind::RZ,
        };
        for k in 0..q.min(obs_dim - r * q) {
            c.push(gate, &[k], &[Angle::input(r * q + k, std::f64::consts::PI)])?;
            add_noise(&mut c, gate_noise, &[k])?;
        }
        for _ in 0..config.n_blocks * config.n_layers_per_block {
            if config.layer == LayerKind::U3Cu3 {
                for k in 0..q {
                    let [t, f, l] = next3();
                    c.u3(k, t, f, l)?;
                    add_noise(&mut c, gate_noise, &[k])?;
                }
            }
            if q >= 2 {
                for k in 0..q {
                    let [t, f, l] = next3();
                    c.cu3(k, (k + 1) % q, t, f, l)?;
                    add_noise(&mut c, gate_noise, &[k, (k + 1) % q])?;
                }
            }
        }
        if !every_gate {
            let all: Vec<usize> = (0..q).collect();
            add_noise(&mut c, &channels, &all)?;
        }
    }
    Ok(c)
}

impl QuantumPolicy {
    /// Builds the policy: angles drawn from `rng` by `config.init`, head `w = 1`, `b = 0`.
    pub fn new<R: rand::Rng + ?Sized>(
        config: QuantumConfig,
        obs_dim: usize,
        action_count: usize,
        rng: &mut R,
    ) -> Result<Self, PolicyError> {
        let mut p = Self::with_params_zero(config, obs_dim, action_count)?;
        let half = match p.config.init {
            AngleInit::Uniform => std::f64::consts::PI,
            AngleInit::SmallAngle { half_width } => half_width,
        };
        for v in &mut p.params[..p.n_angles] {
            *v = rng.random_range(-half..=half);
        }
        Ok(p)
    }

    /// Builds the policy with every angle 0 and the head at `w = 1`, `b = 0`.
    pub fn with_params_zero(
        config: QuantumConfig,
        obs_dim: usize,
        action_count: usize,
    ) -> Result<Self, PolicyError> {
        let circuit = build_circuit(&config, obs_dim, action_count)?;
        let count = config.param_count(obs_dim, action_count);
        let n_angles = count.quantum;
        let mut params = vec![0.0; count.total()];
        if matches!(config.head, Head::Trainable) {
            params[n_angles..n_angles + action_count].fill(1.0);
        }
        let sim = Engine::new(&config, &circuit, 1)?;
        Ok(QuantumPolicy {
            sim,
            shot_rng: default_shot_rng(),
            config,
            obs_dim,
            q: action_count,
            n_angles,
            circuit,
            grads: vec![0.0; params.len()],
            params,
            z: Vec::new(),
            obs: Vec::new(),
            dz: Vec::new(),
            z_tmp: Vec::new(),
            last_batch: 0,
            readout_rows: 0,
            lane_params: Vec::new(),
        })
    }

    /// The configuration this policy was built from.
    pub fn config(&self) -> &QuantumConfig {
        &self.config
    }

    /// The `qsim` circuit (parameter slots index [`Policy::params`], inputs the observation).
    pub fn circuit(&self) -> &Circuit {
        &self.circuit
    }

    /// Sets the stream shot estimates are drawn from (the trainer passes stream 400 + i in
    /// training and 500 + i in evaluation for drone `i`). Without it, a fixed default stream
    /// (seed 0, stream 400) is used. Only drawn from when `shots > 0`.
    pub fn set_shot_rng(&mut self, rng: ChaCha8Rng) {
        self.shot_rng = rng;
    }

    /// The shot stream in its current state (to checkpoint it, or to hand it to another
    /// network that shares it, such as a target network).
    pub fn shot_rng(&self) -> &ChaCha8Rng {
        &self.shot_rng
    }

    /// Whether the circuit carries noise channels or runs on a device model (a
    /// density-matrix simulator runs).
    pub fn is_noisy(&self) -> bool {
        self.circuit.is_noisy() || matches!(self.sim, Engine::Device(_))
    }

    /// The device model the policy runs on (`[policy.quantum.device]`), if any: the native
    /// circuit, its layout and its noise.
    pub fn device_circuit(&self) -> Option<&qdevice::DeviceCircuit> {
        match &self.sim {
            Engine::Device(d) => Some(d.circuit()),
            _ => None,
        }
    }

    /// Number of qubits (= actions).
    pub fn n_qubits(&self) -> usize {
        self.q
    }

    /// Number of re-uploads `ceil(D / q)`.
    pub fn reps(&self) -> usize {
        QuantumConfig::reps(self.obs_dim, self.q)
    }

    /// `⟨Z_k⟩` of the last forward pass (`batch × q`), before the head: after
    /// `forward_rows` every row, after `forward_each` this network's own row.
    pub fn last_expval(&self) -> &[f64] {
        &self.z[..self.readout_rows * self.q]
    }

    /// The head applied to `batch` readouts `z` (`batch × q`, e.g. `⟨Z⟩` computed by another
    /// simulator): the values `forward` returns for them.
    pub fn values_from_expval(&self, z: &[f64], batch: usize) -> Result<Vec<f64>, PolicyError> {
        if z.len() != batch * self.q {
            return Err(PolicyError::ValuesLength {
                expected: batch * self.q,
                got: z.len(),
            });
        }
        let mut values = vec![0.0; z.len()];
        self.head(z, &mut values);
        Ok(values)
    }

    /// Sizes every buffer for `batch` samples (a no-op when already large enough); called by
    /// `forward`, or up front to keep the first training step allocation-free.
    pub fn reserve(&mut self, batch: usize) -> Result<(), PolicyError> {
        if batch > self.sim.max_batch() {
            self.sim = self.sim.resized(&self.config, &self.circuit, batch)?;
            self.last_batch = 0;
            self.readout_rows = 0;
        }
        let need_z = batch * self.q;
        for buf in [&mut self.z, &mut self.dz, &mut self.z_tmp] {
            if buf.len() < need_z {
                buf.resize(need_z, 0.0);
            }
        }
        if self.obs.len() < batch * self.obs_dim {
            self.obs.resize(batch * self.obs_dim, 0.0);
        }
        Ok(())
    }
}

impl QuantumPolicy {
    /// `Q(a) = w_a z_a + b_a` (or `s · z_a`) for every row of `z` into `values`.
    fn head(&self, z: &[f64], values: &mut [f64]) {
        let q = self.q;
        match self.config.head {
            Head::Trainable => {
                let (w, b) = self.params[self.n_angles..].split_at(q);
                for (v, zr) in values.chunks_exact_mut(q).zip(z.chunks_exact(q)) {
                    for a in 0..q {
                        v[a] = w[a] * zr[a] + b[a];
                    }
                }
            }
            Head::Fixed { scale } => {
                for (v, &za) in values.iter_mut().zip(z.iter()) {
                    *v = scale * za;
                }
            }
        }
    }

    /// Exact `⟨Z⟩` of `k` samples into `z`, sample `i` with angle row `i` of `lane_params`, in
    /// one simulator call (readout applied, no shots); no backward may follow.
    fn expval_lanes(&mut self, obs: &[f64], k: usize) -> Result<(), PolicyError> {
        self.last_batch = 0;
        self.readout_rows = 0;
        let b = qsim::Batch::new(&self.lane_params[..k * self.n_angles], obs, k);
        self.sim.forward_each(b, &mut self.z[..k * self.q])?;
        Ok(())
    }

    /// Keep `z` (one row, from a batched call on another network) as this network's readout.
    fn keep_readout(&mut self, z: &[f64]) {
        grow(&mut self.z, z.len());
        self.z[..z.len()].copy_from_slice(z);
        self.readout_rows = 1;
    }
}

/// `buf` grown to at least `len` (never shrunk).
fn grow(buf: &mut Vec<f64>, len: usize) {
    if buf.len() < len {
        buf.resize(len, 0.0);
    }
}

impl Policy for QuantumPolicy {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn action_count(&self) -> usize {
        self.q
    }

    fn param_count(&self) -> ParamCount {
        ParamCount {
            quantum: self.n_angles,
            classical: self.params.len() - self.n_angles,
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
        self.readout_rows = 0;
        let (q, d) = (self.q, self.obs_dim);
        check_inputs(obs, batch, d, values.len(), q)?;
        self.reserve(batch)?;
        let sim = &mut self.sim;
        let z = &mut self.z[..batch * q];
        sim.forward(Batch::new(&self.params[..self.n_angles], obs, batch), z)?;
        if self.config.shots > 0 {
            sim.sample(self.config.shots, &mut self.shot_rng, z)?;
        }
        if !matches!(self.config.gradient, GradientMethod::Adjoint) {
            self.obs[..batch * d].copy_from_slice(obs);
        }
        self.head(&self.z[..batch * q], values);
        self.last_batch = batch;
        self.readout_rows = batch;
        Ok(())
    }

    fn forward_rows(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.last_batch = 0;
        self.readout_rows = 0;
        check_inputs(obs, batch, self.obs_dim, values.len(), self.q)?;
        self.reserve(batch)?;
        let na = self.n_angles;
        grow(&mut self.lane_params, batch * na);
        for row in self.lane_params[..batch * na].chunks_exact_mut(na.max(1)) {
            row.copy_from_slice(&self.params[..na]);
        }
        self.expval_lanes(obs, batch)?;
        let (q, shots) = (self.q, self.config.shots);
        if shots > 0 {
            let sim = &mut self.sim;
            for (i, row) in self.z[..batch * q].chunks_exact_mut(q).enumerate() {
                sim.sample_of(i, shots, &mut self.shot_rng, row)?;
            }
        }
        self.head(&self.z[..batch * q], values);
        self.readout_rows = batch;
        Ok(())
    }

    fn forward_each(
        nets: &mut [&mut Self],
        obs: &[f64],
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        let Some((first, rest)) = nets.split_first_mut() else {
            return Ok(());
        };
        if rest
            .iter()
            .any(|p| p.config != first.config || p.obs_dim != first.obs_dim || p.q != first.q)
        {
            return crate::policy::forward_each_loop(nets, obs, values);
        }
        let (k, q, na) = (rest.len() + 1, first.q, first.n_angles);
        check_inputs(obs, k, first.obs_dim, values.len(), q)?;
        first.reserve(k)?;
        grow(&mut first.lane_params, k * na);
        let rows = first.lane_params[..k * na].chunks_exact_mut(na.max(1));
        for (row, params) in
            rows.zip(std::iter::once(&first.params).chain(rest.iter().map(|p| &p.params)))
        {
            row.copy_from_slice(&params[..na]);
        }
        for p in rest.iter_mut() {
            p.last_batch = 0;
            p.readout_rows = 0;
        }
        first.expval_lanes(obs, k)?;
        let shots = first.config.shots;
        let z = &mut first.z[..k * q];
        if shots > 0 {
            let sim = &mut first.sim;
            let (z0, zr) = z.split_at_mut(q);
            sim.sample_of(0, shots, &mut first.shot_rng, z0)?;
            for (i, (p, row)) in rest.iter_mut().zip(zr.chunks_exact_mut(q)).enumerate() {
                sim.sample_of(i + 1, shots, &mut p.shot_rng, row)?;
            }
        }
        let (z0, zr) = first.z[..k * q].split_at(q);
        let (v0, vr) = values.split_at_mut(q);
        first.head(z0, v0);
        for ((p, zi), vi) in rest
            .iter_mut()
            .zip(zr.chunks_exact(q))
            .zip(vr.chunks_exact_mut(q))
        {
            p.head(zi, vi);
            p.keep_readout(zi);
        }
        first.readout_rows = 1;
        Ok(())
    }

    fn backward(&mut self, d_values: &[f64]) -> Result<(), PolicyError> {
        self.backward_impl(d_values, None)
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

    fn last_readout(&self) -> &[f64] {
        self.last_expval()
    }
    fn rng_state(&self) -> Option<ChaCha8Rng> {
        (self.config.shots > 0).then(|| self.shot_rng.clone())
    }

    fn set_rng_state(&mut self, rng: ChaCha8Rng) {
        self.shot_rng = rng;
    }
}

impl QuantumPolicy {
    /// [`Policy::backward`] that also **overwrites** `grad_obs` (`batch × D`, the last
    /// forward's batch) with `∂L/∂obs`, for callers that differentiate through the
    /// observations (a PyTorch layer with inputs that require gradients).
    pub fn backward_with_obs_grad(
        &mut self,
        d_values: &[f64],
        grad_obs: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.backward_impl(d_values, Some(grad_obs))
    }

    fn backward_impl(
        &mut self,
        d_values: &[f64],
        grad_obs: Option<&mut [f64]>,
    ) -> Result<(), PolicyError> {
        let batch = self.last_batch;
        if batch == 0 {
            return Err(PolicyError::BackwardWithoutForward);
        }
        let q = self.q;
        if d_values.len() != batch * q {
            return Err(PolicyError::GradLength {
                expected: batch * q,
                got: d_values.len(),
            });
        }
        let sim = &mut self.sim;
        let z = &self.z[..batch * q];
        let dz = &mut self.dz[..batch * q];
        let (grad_angles, grad_head) = self.grads.split_at_mut(self.n_angles);
        match self.config.head {
            Head::Trainable => {
                let w = &self.params[self.n_angles..self.n_angles + q];
                let (gw, gb) = grad_head.split_at_mut(q);
                for ((dzr, dvr), zr) in dz
                    .chunks_exact_mut(q)
                    .zip(d_values.chunks_exact(q))
                    .zip(z.chunks_exact(q))
                {
                    for a in 0..q {
                        dzr[a] = dvr[a] * w[a];
                        gw[a] += dvr[a] * zr[a];
                        gb[a] += dvr[a];
                    }
                }
            }
            Head::Fixed { scale } => {
                for (g, &dv) in dz.iter_mut().zip(d_values) {
                    *g = scale * dv;
                }
            }
        }
        let angles = &self.params[..self.n_angles];
        match self.config.gradient {
            GradientMethod::Adjoint => sim.backward(dz, grad_angles, grad_obs)?,
            GradientMethod::ParameterShift if self.config.shots > 0 => {
                let b = Batch::new(angles, &self.obs[..batch * self.obs_dim], batch);
                let out = Vjp {
                    d_expval: dz,
                    expval: &mut self.z_tmp[..batch * q],
                    grad_params: grad_angles,
                    grad_inputs: grad_obs,
                };
                sim.vjp_shift_shots(self.config.shots, &mut self.shot_rng, b, out)?;
            }
            method => {
                let m = match method {
                    GradientMethod::ParameterShift => qsim::GradMethod::ParameterShift,
                    GradientMethod::FiniteDifference { step } => {
                        qsim::GradMethod::FiniteDifference { step }
                    }
                    GradientMethod::Adjoint => qsim::GradMethod::Adjoint,
                };
                let b = Batch::new(angles, &self.obs[..batch * self.obs_dim], batch);
                let out = Vjp {
                    d_expval: dz,
                    expval: &mut self.z_tmp[..batch * q],
                    grad_params: grad_angles,
                    grad_inputs: grad_obs,
                };
                sim.vjp(m, b, out)?;
            }
        }
        Ok(())
    }
}

/// The shot stream of a policy whose trainer set none: seed 0, stream 400.
fn default_shot_rng() -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(0);
    r.set_stream(400);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The readout the trait exposes is the circuit's `⟨Z_k⟩` (the dense reference simulator
    /// on the same circuit), and the head maps it to the values: `Q(a) = w_a · z_a + b_a`
    /// with the head set to non-trivial weights; the MLP has no readout.
    #[test]
    fn last_readout_is_the_measured_z_that_the_head_maps_to_the_values() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (d, a, batch) = (16, 5, 2);
        let mut p = QuantumPolicy::new(QuantumConfig::default(), d, a, &mut rng).expect("policy");
        let n = p.params().len();
        for (k, w) in p.params_mut()[n - 2 * a..].iter_mut().enumerate() {
            *w = 0.5 + 0.25 * k as f64;
        }
        let obs: Vec<f64> = (0..batch * d)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mut values = vec![0.0; batch * a];
        let mut any = crate::AnyPolicy::Quantum(p.clone());
        any.forward(&obs, batch, &mut values).expect("forward");
        let z = any.last_readout().to_vec();
        assert_eq!(z.len(), batch * a);
        for s in 0..batch {
            let state = qsim::reference::run(
                p.circuit(),
                &p.params()[..n - 2 * a],
                &obs[s * d..(s + 1) * d],
            )
            .expect("dense reference");
            let dense = qsim::reference::expval_z(&state);
            for k in 0..a {
                assert!(
                    (z[s * a + k] - dense[k]).abs() < 1e-12,
                    "sample {s}, qubit {k}"
                );
                let (w, b) = (p.params()[n - 2 * a + k], p.params()[n - a + k]);
                assert_eq!(
                    values[s * a + k].to_bits(),
                    (w * z[s * a + k] + b).to_bits()
                );
            }
        }
        let mlp = crate::MlpPolicy::new(crate::MlpConfig::default(), d, a, &mut rng).expect("mlp");
        assert!(mlp.last_readout().is_empty());
    }

    /// `∂L/∂obs` of `L = Σ g · Q(obs)` against the central difference quotient
    /// `(L(x + h) − L(x − h)) / 2h` (error O(h²) ≈ 1e-12 for h = 1e-6; rounding ≈ 1e-10).
    #[test]
    fn obs_gradient_matches_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (d, a, batch) = (16, 5, 3);
        let mut p = QuantumPolicy::new(QuantumConfig::default(), d, a, &mut rng).expect("policy");
        let obs: Vec<f64> = (0..batch * d)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let g: Vec<f64> = (0..batch * a)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mut values = vec![0.0; batch * a];
        let mut loss = |p: &mut QuantumPolicy, x: &[f64]| {
            p.forward(x, batch, &mut values).expect("forward");
            values.iter().zip(&g).map(|(v, g)| v * g).sum::<f64>()
        };
        loss(&mut p, &obs);
        let mut grad_obs = vec![f64::NAN; batch * d];
        p.backward_with_obs_grad(&g, &mut grad_obs)
            .expect("backward");
        let h = 1e-6;
        for i in 0..batch * d {
            let (mut up, mut down) = (obs.clone(), obs.clone());
            up[i] += h;
            down[i] -= h;
            let fd = (loss(&mut p, &up) - loss(&mut p, &down)) / (2.0 * h);
            assert!(
                (grad_obs[i] - fd).abs() < 1e-8,
                "entry {i}: adjoint {} vs central difference {fd}",
                grad_obs[i]
            );
        }
    }
}
