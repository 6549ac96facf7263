//! QMACN (QMACN.md) as an [`Algorithm`]: per-drone actors `f_i(o_i; θ_i)` read as logits,
//! `π_i(a | o_i) = softmax(β · f_i(o_i))_a`, trained on-policy against one centralised critic
//! `V(s; φ)` of the environment's global `state()`, with a target critic `V⁻` hard-copied every
//! `target_every_epochs` epochs.
//!
//! After every training episode (`t = 0..T−1`; `s_t` the state before step `t + 1`, `r_t` the
//! mean reward of the agents alive after it, `done_{t+1}`: every agent terminated),
//! `qmacn.updates_per_epoch` times:
//!
//! 1. `δ_t = r_t + γ (1 − done_{t+1}) V⁻(s_{t+1}) − V(s_t)` with the critic before this update;
//! 2. critic: one Adam step on `mean_t δ_t²`;
//! 3. actor `i`: one Adam step on
//!    `− mean_t [δ_t · log π_i(a_{i,t} | o_{i,t})] − c_H · mean_t H(π_i(· | o_{i,t}))` over the
//!    steps agent `i` acted in (δ held fixed);
//!
//! every gradient clipped to global L2 norm `train.max_grad_norm` per network. Training samples
//! `a ~ π_i` (one `f64` per alive agent and step from stream `200 + i`); evaluation is greedy.
//! Actors update in parallel; results do not depend on the thread count.
//!
//! The quantum critic is [`QuantumCritic`]: the actor's re-uploading circuit on
//! `qmacn.critic.qubits` qubits over `state()`, exact (adjoint gradients, f64), with the readout
//! `V = w · ⟨Z⟩ + b`; the classical critic is an [`MlpPolicy`] with one output.

use std::time::{Duration, Instant};

use marl_env::TrainEnv;
use mdrl::{Exploration, stream_rng, streams};
use qpolicy::{
    GradientMethod, Head, MlpConfig, MlpPolicy, NoiseConfig, ParamCount, Policy, PolicyError,
    QuantumConfig, QuantumPolicy, greedy_action,
};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{
    Algorithm, EpisodeStart, Experience, Mode, Statistic, Threads, decode, encode, encode_into,
};
use crate::TrainError;
use crate::checkpoint::CheckpointError;
use crate::config::{QmacnConfig, TrainConfig};
use crate::optim::{Adam, AdamConfig, clip_grad_norm};

/// Random stream of the critic's initialisation (QMACN.md); actors use TRAINING.md's
/// `100 + i`, action sampling `200 + i`.
pub const CRITIC_STREAM: u64 = 2;
/// Random streams of the critic's and the target critic's shots (a critic with finite shots);
/// actor i samples from `mdrl::streams::SHOTS + i`, as in the paper's loop.
pub const CRITIC_SHOTS_STREAM: u64 = 3;
/// See [`CRITIC_SHOTS_STREAM`].
pub const TARGET_CRITIC_SHOTS_STREAM: u64 = 4;

/// The statistics of [`Qmacn`], means over the epoch's updates (NaN when none).
const STATISTICS: [Statistic; 5] = [
    Statistic {
        name: "critic_loss",
        tag: "losses/critic",
    },
    Statistic {
        name: "actor_loss",
        tag: "losses/actor",
    },
    Statistic {
        name: "entropy",
        tag: "losses/entropy",
    },
    Statistic {
        name: "mean_abs_td",
        tag: "losses/mean_abs_td",
    },
    Statistic {
        name: "initial_value",
        tag: "charts/initial_value",
    },
];

/// What [`Qmacn`] takes from a run configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct QmacnSettings {
    /// Discount γ (`train.gamma`).
    pub gamma: f64,
    /// Global L2 gradient-norm clip per network (`train.max_grad_norm`).
    pub max_grad_norm: f64,
    /// Adam constants (`train.adam`).
    pub adam: AdamConfig,
    /// The `[qmacn]` section.
    pub qmacn: QmacnConfig,
}

impl QmacnSettings {
    /// The settings of a run's `[train]` and `[qmacn]` sections.
    pub fn of(train: &TrainConfig, qmacn: &QmacnConfig) -> Self {
        Self {
            gamma: train.gamma,
            max_grad_norm: train.max_grad_norm,
            adam: train.adam,
            qmacn: qmacn.clone(),
        }
    }
}

/// The quantum critic: a re-uploading circuit (QPOLICY.md's layers, `q` qubits, a fixed unit
/// head so that its values are `⟨Z_k⟩`) and the affine readout `V = Σ_k w_k ⟨Z_k⟩ + b`.
///
/// Parameter order: the circuit's angles (as [`QuantumPolicy`]), then `w_0 … w_{q−1}`, then
/// `b`. Always differentiated with the adjoint method, noiseless, in f64.
#[derive(Debug, Clone)]
pub struct QuantumCritic {
    circuit: QuantumPolicy,
    q: usize,
    n_angles: usize,
    learning_rate: f64,
    params: Vec<f64>,
    grads: Vec<f64>,
    z: Vec<f64>,
    dz: Vec<f64>,
    last_batch: usize,
}

impl QuantumCritic {
    /// The critic on `state_dim` inputs and `qubits` qubits with the layers, encoder and
    /// angle initialisation of `layers` (angles drawn from `rng`), `w = scale` on every
    /// qubit and `b = 0`.
    pub fn new<R: rand::Rng + ?Sized>(
        layers: &QuantumConfig,
        state_dim: usize,
        qubits: usize,
        scale: f64,
        learning_rate: f64,
        rng: &mut R,
    ) -> Result<Self, PolicyError> {
        // a training-time device: exact expectation values and gradients, whatever noise or
        // shots the actors' configuration sets (QMACN.md)
        let config = QuantumConfig {
            head: Head::Fixed { scale: 1.0 },
            gradient: GradientMethod::Adjoint,
            learning_rate,
            noise: NoiseConfig::default(),
            shots: 0,
            ..layers.clone()
        };
        let circuit = QuantumPolicy::new(config, state_dim, qubits, rng)?;
        let n_angles = circuit.params().len();
        let mut params = circuit.params().to_vec();
        params.extend(std::iter::repeat_n(scale, qubits));
        params.push(0.0);
        Ok(Self {
            circuit,
            q: qubits,
            n_angles,
            learning_rate,
            grads: vec![0.0; params.len()],
            params,
            z: Vec::new(),
            dz: Vec::new(),
            last_batch: 0,
        })
    }
}

impl Policy for QuantumCritic {
    fn obs_dim(&self) -> usize {
        self.circuit.obs_dim()
    }

    fn action_count(&self) -> usize {
        1
    }

    fn param_count(&self) -> ParamCount {
        ParamCount {
            quantum: self.n_angles,
            classical: self.q + 1,
        }
    }

    fn learning_rate(&self) -> f64 {
        self.learning_rate
    }

    fn forward(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.last_batch = 0;
        if values.len() != batch {
            return Err(PolicyError::ValuesLength {
                expected: batch,
                got: values.len(),
            });
        }
        self.circuit
            .params_mut()
            .copy_from_slice(&self.params[..self.n_angles]);
        self.z.resize(batch * self.q, 0.0);
        self.circuit.forward(obs, batch, &mut self.z)?;
        let (w, b) = self.params[self.n_angles..].split_at(self.q);
        for (v, z) in values.iter_mut().zip(self.z.chunks_exact(self.q)) {
            *v = w.iter().zip(z).map(|(w, z)| w * z).sum::<f64>() + b[0];
        }
        self.last_batch = batch;
        Ok(())
    }

    fn backward(&mut self, d_values: &[f64]) -> Result<(), PolicyError> {
        if self.last_batch == 0 {
            return Err(PolicyError::BackwardWithoutForward);
        }
        if d_values.len() != self.last_batch {
            return Err(PolicyError::GradLength {
                expected: self.last_batch,
                got: d_values.len(),
            });
        }
        let (n, q) = (self.n_angles, self.q);
        self.dz.resize(self.last_batch * q, 0.0);
        for ((dz, z), &dv) in self
            .dz
            .chunks_exact_mut(q)
            .zip(self.z.chunks_exact(q))
            .zip(d_values)
        {
            for k in 0..q {
                dz[k] = dv * self.params[n + k];
                self.grads[n + k] += dv * z[k];
            }
            self.grads[n + q] += dv;
        }
        self.circuit.zero_grad();
        self.circuit.backward(&self.dz)?;
        for (g, c) in self.grads[..n].iter_mut().zip(self.circuit.grads()) {
            *g += c;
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

/// The MLP critic `state() → hidden… → 1` (ReLU), weights from `rng`.
pub fn mlp_critic<R: rand::Rng + ?Sized>(
    hidden: &[usize],
    state_dim: usize,
    learning_rate: f64,
    rng: &mut R,
) -> Result<MlpPolicy, PolicyError> {
    MlpPolicy::new(
        MlpConfig {
            hidden: hidden.to_vec(),
            learning_rate,
        },
        state_dim,
        1,
        rng,
    )
}

/// One agent's steps of an episode: its observations (row-major), actions, and the episode
/// step index `t` of each.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AgentSteps {
    /// Observations before each step, `rows × obs_dim`.
    pub obs: Vec<f64>,
    /// The actions taken.
    pub actions: Vec<usize>,
    /// Which step `t` of the episode each row is.
    pub steps: Vec<usize>,
}

impl AgentSteps {
    fn clear(&mut self) {
        self.obs.clear();
        self.actions.clear();
        self.steps.clear();
    }
}

/// One episode as the update sees it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rollout {
    /// Global states `s_0 … s_T`, `(T + 1) × state_dim`.
    pub states: Vec<f64>,
    /// Team rewards `r_0 … r_{T−1}`.
    pub rewards: Vec<f64>,
    /// `1 − done_{t+1}` for every step (0 when the step terminated every agent).
    pub not_done: Vec<f64>,
    /// Per agent, the steps it acted in.
    pub agents: Vec<AgentSteps>,
}

impl Rollout {
    /// Steps `T`.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether no step was recorded.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    fn clear(&mut self, n_agents: usize) {
        self.states.clear();
        self.rewards.clear();
        self.not_done.clear();
        self.agents.resize_with(n_agents, AgentSteps::default);
        self.agents.iter_mut().for_each(AgentSteps::clear);
    }
}

/// The team reward of a step: the mean reward of the agents alive after it (0 when none is).
pub fn team_reward(rewards: &[f64], terminated: &[bool]) -> f64 {
    let (sum, n) = rewards
        .iter()
        .zip(terminated)
        .filter(|(_, t)| !**t)
        .fold((0.0, 0usize), |(s, n), (r, _)| (s + r, n + 1));
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// Critic-side working memory.
#[derive(Debug, Clone, Default)]
pub struct CriticWork {
    /// `V(s_t)`.
    pub values: Vec<f64>,
    /// `V⁻(s_{t+1})`.
    pub next_values: Vec<f64>,
    /// `δ_t`.
    pub deltas: Vec<f64>,
    d_values: Vec<f64>,
}

/// `V⁻(s_1 … s_T)` into `w.next_values`.
pub fn target_values(
    target: &mut dyn Policy,
    r: &Rollout,
    w: &mut CriticWork,
) -> Result<(), PolicyError> {
    let (t, s) = (r.len(), target.obs_dim());
    w.next_values.resize(t, 0.0);
    target.forward(&r.states[s..(t + 1) * s], t, &mut w.next_values)
}

/// The critic's forward pass on `s_0 … s_{T−1}` and the TD errors
/// `δ_t = r_t + γ (1 − done_{t+1}) V⁻(s_{t+1}) − V(s_t)` (needs [`target_values`] first);
/// returns the critic loss `mean_t δ_t²`. The critic's forward state is kept for
/// [`critic_backward`].
pub fn td_errors(
    critic: &mut dyn Policy,
    r: &Rollout,
    gamma: f64,
    w: &mut CriticWork,
) -> Result<f64, PolicyError> {
    let (t, s) = (r.len(), critic.obs_dim());
    w.values.resize(t, 0.0);
    critic.forward(&r.states[..t * s], t, &mut w.values)?;
    w.deltas.clear();
    for i in 0..t {
        let y = r.rewards[i] + gamma * r.not_done[i] * w.next_values[i];
        w.deltas.push(y - w.values[i]);
    }
    Ok(w.deltas.iter().map(|d| d * d).sum::<f64>() / t as f64)
}

/// `∂ mean_t δ_t² / ∂φ` into the critic's (zeroed) gradient buffer, after [`td_errors`].
pub fn critic_backward(critic: &mut dyn Policy, w: &mut CriticWork) -> Result<(), PolicyError> {
    let t = w.deltas.len() as f64;
    w.d_values.clear();
    w.d_values.extend(w.deltas.iter().map(|d| -2.0 * d / t));
    critic.zero_grad();
    critic.backward(&w.d_values)
}

/// An actor's loss terms on its steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActorLoss {
    /// `− mean [δ · log π(a)] − c_H · mean H`.
    pub loss: f64,
    /// `mean H(π)`.
    pub entropy: f64,
}

/// Actor-side working memory.
#[derive(Debug, Clone, Default)]
pub struct ActorWork {
    values: Vec<f64>,
    d_values: Vec<f64>,
    probs: Vec<f64>,
    log_probs: Vec<f64>,
}

/// The actor loss of `steps` given the TD errors `deltas` (indexed by step, held fixed),
/// inverse temperature `beta` and entropy coefficient `entropy_coef`; with `grad`, its gradient
/// is written into the actor's (zeroed) gradient buffer. `None` when the agent has no steps.
pub fn actor_loss<P: Policy + ?Sized>(
    actor: &mut P,
    steps: &AgentSteps,
    deltas: &[f64],
    beta: f64,
    entropy_coef: f64,
    w: &mut ActorWork,
    grad: bool,
) -> Result<Option<ActorLoss>, PolicyError> {
    let rows = steps.actions.len();
    if rows == 0 {
        return Ok(None);
    }
    let a = actor.action_count();
    w.values.resize(rows * a, 0.0);
    w.d_values.resize(rows * a, 0.0);
    w.probs.resize(a, 0.0);
    w.log_probs.resize(a, 0.0);
    actor.forward(&steps.obs, rows, &mut w.values)?;
    let n = rows as f64;
    let (mut loss, mut entropy) = (0.0, 0.0);
    for j in 0..rows {
        let logits = &mut w.values[j * a..(j + 1) * a];
        logits.iter_mut().for_each(|v| *v *= beta);
        log_softmax(logits, &mut w.probs, &mut w.log_probs);
        let h = -w
            .probs
            .iter()
            .zip(&w.log_probs)
            .map(|(p, l)| p * l)
            .sum::<f64>();
        let (delta, act) = (deltas[steps.steps[j]], steps.actions[j]);
        loss += -delta * w.log_probs[act] - entropy_coef * h;
        entropy += h;
        // ∂/∂z_k of −δ log π_a − c_H H, with z = β f: −δ(1[k=a] − π_k) + c_H π_k (log π_k + H)
        let d = &mut w.d_values[j * a..(j + 1) * a];
        let terms = w.probs.iter().zip(&w.log_probs);
        for (k, (dk, (&p, &l))) in d.iter_mut().zip(terms).enumerate() {
            let onehot = if k == act { 1.0 } else { 0.0 };
            *dk = beta * (-delta * (onehot - p) + entropy_coef * p * (l + h)) / n;
        }
    }
    if grad {
        actor.zero_grad();
        actor.backward(&w.d_values)?;
    }
    Ok(Some(ActorLoss {
        loss: loss / n,
        entropy: entropy / n,
    }))
}

/// Stable `π = softmax(z)` and `log π` (libm's `exp` and `log`).
fn log_softmax(z: &[f64], probs: &mut [f64], log_probs: &mut [f64]) {
    let max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut sum = 0.0;
    for (p, &v) in probs.iter_mut().zip(z) {
        *p = libm::exp(v - max);
        sum += *p;
    }
    let log_sum = libm::log(sum);
    for ((p, l), &v) in probs.iter_mut().zip(log_probs.iter_mut()).zip(z) {
        *p /= sum;
        *l = v - max - log_sum;
    }
}

/// One actor, its optimiser, sampling generator and update memory.
struct Actor<P> {
    net: P,
    /// Time in the update's forward/loss pass and in its backward pass and step.
    time: (Duration, Duration),
    adam: Adam,
    rng: ChaCha8Rng,
    work: ActorWork,
    grads: Vec<f64>,
    sums: Sums,
    error: Option<(&'static str, f64)>,
}

/// Running sums of an epoch's actor statistics.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    loss: f64,
    entropy: f64,
    n: u64,
}

/// One Adam step of one actor on its steps of `rollout`.
fn update_actor<P: Policy>(
    actor: &mut Actor<P>,
    steps: &AgentSteps,
    deltas: &[f64],
    s: &QmacnSettings,
) -> Result<(), PolicyError> {
    let q = &s.qmacn;
    let t0 = Instant::now();
    // the loss pass leaves ∂L/∂values in the work buffer; the backward pass is timed apart
    let Some(l) = actor_loss(
        &mut actor.net,
        steps,
        deltas,
        q.beta,
        q.entropy_coef,
        &mut actor.work,
        false,
    )?
    else {
        return Ok(());
    };
    let t1 = Instant::now();
    actor.net.zero_grad();
    actor.net.backward(&actor.work.d_values)?;
    actor.time.0 += t1 - t0;
    if !l.loss.is_finite() {
        actor.error = Some(("actor loss", l.loss));
        return Ok(());
    }
    actor.grads.copy_from_slice(actor.net.grads());
    let norm = clip_grad_norm(&mut actor.grads, Some(s.max_grad_norm));
    if !norm.is_finite() {
        actor.error = Some(("actor gradient norm", norm));
        return Ok(());
    }
    actor.adam.step(actor.net.params_mut(), &actor.grads);
    actor.time.1 += t1.elapsed();
    if let Some(&p) = actor.net.params().iter().find(|p| !p.is_finite()) {
        actor.error = Some(("actor parameter", p));
        return Ok(());
    }
    actor.sums.loss += l.loss;
    actor.sums.entropy += l.entropy;
    actor.sums.n += 1;
    Ok(())
}

/// Running sums of an epoch's critic statistics.
#[derive(Debug, Clone, Copy, Default)]
struct CriticSums {
    loss: f64,
    abs_td: f64,
    n: u64,
    initial_value: f64,
}

/// Wall-clock seconds spent in each part of the algorithm (informative only; never written
/// to a run's deterministic files).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Profile {
    /// Actors' forward passes and sampling while acting (training and evaluation).
    pub acting: Duration,
    /// Target and critic forward passes, TD errors, critic backward pass and step.
    pub critic: Duration,
    /// Actors' update, forward pass on the episode's rows and the loss (summed over actors:
    /// CPU time when they update in parallel).
    pub actor_forward: Duration,
    /// Actors' update, backward pass, clipping and Adam step (summed over actors).
    pub actor_backward: Duration,
}

/// QMACN over actors of any [`Policy`] `P` and a critic of any [`Policy`] with one output.
pub struct Qmacn<P> {
    settings: QmacnSettings,
    actors: Vec<Actor<P>>,
    critic: Box<dyn Policy>,
    target: Box<dyn Policy>,
    critic_adam: Adam,
    critic_grads: Vec<f64>,
    critic_work: CriticWork,
    critic_sums: CriticSums,
    rollout: Rollout,
    threads: Threads,
    values: Vec<f64>,
    scratch: Vec<f64>,
    profile: Profile,
}

/// [`Qmacn`]'s checkpointed state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QmacnState {
    /// Actor parameters, per agent.
    pub actors: Vec<Vec<f64>>,
    /// Actor optimisers, per agent.
    pub actor_adams: Vec<Adam>,
    /// Action-sampling generators, per agent.
    pub rngs: Vec<ChaCha8Rng>,
    /// Critic parameters.
    pub critic: Vec<f64>,
    /// Target critic parameters.
    pub target: Vec<f64>,
    /// Critic optimiser.
    pub critic_adam: Adam,
    /// Shot generators of networks with finite shots: each actor's, then the critic's and the
    /// target critic's (`None` for a network without shots).
    #[serde(default)]
    pub shot_rngs: Vec<Option<ChaCha8Rng>>,
}

impl<P: Policy + Send> Qmacn<P> {
    /// `n_agents` actors made by `make_actor` from streams `100 + i` of `seed`, and the critic
    /// (and its target, an exact copy) made by `make_critic` from stream [`CRITIC_STREAM`];
    /// learning rates come from the networks.
    pub fn new(
        settings: QmacnSettings,
        n_agents: usize,
        seed: u64,
        threads: Threads,
        mut make_actor: impl FnMut(&mut ChaCha8Rng) -> Result<P, TrainError>,
        mut make_critic: impl FnMut(&mut ChaCha8Rng) -> Result<Box<dyn Policy>, TrainError>,
    ) -> Result<Self, TrainError> {
        let mut actors = Vec::with_capacity(n_agents);
        for i in 0..n_agents as u64 {
            let mut net = make_actor(&mut stream_rng(seed, streams::INIT + i))?;
            seed_shots(&mut net, seed, streams::SHOTS + i);
            let n = net.params().len();
            actors.push(Actor {
                adam: Adam::new(n, net.learning_rate(), settings.adam),
                net,
                rng: stream_rng(seed, streams::EXPLORE + i),
                work: ActorWork::default(),
                grads: vec![0.0; n],
                sums: Sums::default(),
                error: None,
                time: (Duration::ZERO, Duration::ZERO),
            });
        }
        let mut critic = make_critic(&mut stream_rng(seed, CRITIC_STREAM))?;
        let mut target = make_critic(&mut stream_rng(seed, CRITIC_STREAM))?;
        target.set_params(critic.params())?;
        seed_shots(critic.as_mut(), seed, CRITIC_SHOTS_STREAM);
        seed_shots(target.as_mut(), seed, TARGET_CRITIC_SHOTS_STREAM);
        let n = critic.params().len();
        Ok(Self {
            critic_adam: Adam::new(n, critic.learning_rate(), settings.adam),
            critic_grads: vec![0.0; n],
            settings,
            actors,
            critic,
            target,
            critic_work: CriticWork::default(),
            critic_sums: CriticSums::default(),
            rollout: Rollout::default(),
            threads,
            values: Vec::new(),
            scratch: Vec::new(),
            profile: Profile::default(),
        })
    }

    /// The actor of agent `i`.
    pub fn actor(&self, i: usize) -> &P {
        &self.actors[i].net
    }

    /// The critic.
    pub fn critic(&self) -> &dyn Policy {
        self.critic.as_ref()
    }

    /// The target critic.
    pub fn target(&self) -> &dyn Policy {
        self.target.as_ref()
    }

    /// The episode recorded so far.
    pub fn rollout(&self) -> &Rollout {
        &self.rollout
    }

    /// Time spent so far in acting, the critic and the actors' updates.
    pub fn profile(&self) -> Profile {
        let mut p = self.profile;
        for a in &self.actors {
            p.actor_forward += a.time.0;
            p.actor_backward += a.time.1;
        }
        p
    }

    /// Append one training step to the episode (state after it, team reward, done flag, the
    /// acting agents' observations and actions).
    pub fn record<I>(&mut self, next_state: &[f64], e: &Experience<'_, I>) {
        let t = self.rollout.len();
        let step = e.step;
        self.rollout.states.extend_from_slice(next_state);
        self.rollout
            .rewards
            .push(team_reward(&step.rewards, &step.terminated));
        let all_done = step.terminated.iter().all(|&x| x);
        self.rollout.not_done.push(if all_done { 0.0 } else { 1.0 });
        let d = if e.actions.is_empty() {
            0
        } else {
            e.obs.len() / e.actions.len()
        };
        for (i, steps) in self.rollout.agents.iter_mut().enumerate() {
            let acted = e.alive_before[i] && (e.store_terminal || !step.terminated[i]);
            if acted {
                steps.obs.extend_from_slice(&e.obs[i * d..(i + 1) * d]);
                steps.actions.push(e.actions[i]);
                steps.steps.push(t);
            }
        }
    }

    /// Start recording an episode from the global state `s_0`.
    pub fn start_rollout(&mut self, initial_state: &[f64]) {
        let n = self.actors.len();
        self.rollout.clear(n);
        self.rollout.states.extend_from_slice(initial_state);
    }

    /// The update of the recorded episode (`updates_per_epoch` Adam steps of the critic and
    /// of every actor), then the target copy when epoch `epoch` is due.
    pub fn learn(&mut self, epoch: usize) -> Result<(), TrainError> {
        if self.rollout.is_empty() {
            return Ok(());
        }
        let t0 = Instant::now();
        target_values(self.target.as_mut(), &self.rollout, &mut self.critic_work)?;
        self.profile.critic += t0.elapsed();
        for u in 0..self.settings.qmacn.updates_per_epoch {
            let t0 = Instant::now();
            self.update_critic(epoch, u == 0)?;
            self.profile.critic += t0.elapsed();
            self.update_actors(epoch)?;
        }
        if (epoch + 1).is_multiple_of(self.settings.qmacn.target_every_epochs) {
            self.target.set_params(self.critic.params())?;
        }
        Ok(())
    }

    /// δ with the critic before this update, then one clipped Adam step of the critic.
    fn update_critic(&mut self, epoch: usize, first: bool) -> Result<(), TrainError> {
        let non_finite = |what, value| TrainError::NonFinite {
            epoch,
            agent: 0,
            what,
            value,
        };
        let w = &mut self.critic_work;
        let loss = td_errors(self.critic.as_mut(), &self.rollout, self.settings.gamma, w)?;
        if !loss.is_finite() {
            return Err(non_finite("critic loss", loss));
        }
        let abs_td = w.deltas.iter().map(|d| d.abs()).sum::<f64>() / w.deltas.len() as f64;
        if first {
            self.critic_sums.initial_value = w.values[0];
        }
        critic_backward(self.critic.as_mut(), w)?;
        self.critic_grads.copy_from_slice(self.critic.grads());
        let norm = clip_grad_norm(&mut self.critic_grads, Some(self.settings.max_grad_norm));
        if !norm.is_finite() {
            return Err(non_finite("critic gradient norm", norm));
        }
        self.critic_adam
            .step(self.critic.params_mut(), &self.critic_grads);
        if let Some(&p) = self.critic.params().iter().find(|p| !p.is_finite()) {
            return Err(non_finite("critic parameter", p));
        }
        self.critic_sums.loss += loss;
        self.critic_sums.abs_td += abs_td;
        self.critic_sums.n += 1;
        Ok(())
    }

    /// One clipped Adam step of every actor (in parallel unless serial).
    fn update_actors(&mut self, epoch: usize) -> Result<(), TrainError> {
        let (actors, rollout, s) = (&mut self.actors, &self.rollout, &self.settings);
        let deltas = &self.critic_work.deltas;
        let parallel = |actors: &mut Vec<Actor<P>>| -> Vec<Result<(), PolicyError>> {
            actors
                .par_iter_mut()
                .zip(rollout.agents.par_iter())
                .map(|(a, st)| update_actor(a, st, deltas, s))
                .collect()
        };
        let results: Vec<Result<(), PolicyError>> = match &self.threads {
            Threads::Serial => actors
                .iter_mut()
                .zip(&rollout.agents)
                .map(|(a, st)| update_actor(a, st, deltas, s))
                .collect(),
            Threads::Global => parallel(actors),
            Threads::Pool(pool) => pool.install(|| parallel(actors)),
        };
        for (i, r) in results.into_iter().enumerate() {
            r?;
            if let Some((what, value)) = self.actors[i].error {
                return Err(TrainError::NonFinite {
                    epoch,
                    agent: i,
                    what,
                    value,
                });
            }
        }
        Ok(())
    }

    fn take_statistics(&mut self) -> Vec<f64> {
        let c = std::mem::take(&mut self.critic_sums);
        let (mut loss, mut entropy, mut n) = (0.0, 0.0, 0u64);
        for a in &mut self.actors {
            let s = std::mem::take(&mut a.sums);
            loss += s.loss;
            entropy += s.entropy;
            n += s.n;
        }
        let mean = |x: f64, n: u64| if n == 0 { f64::NAN } else { x / n as f64 };
        vec![
            mean(c.loss, c.n),
            mean(loss, n),
            mean(entropy, n),
            mean(c.abs_td, c.n),
            if c.n == 0 { f64::NAN } else { c.initial_value },
        ]
    }

    fn state(&self) -> QmacnState {
        QmacnState {
            actors: self
                .actors
                .iter()
                .map(|a| a.net.params().to_vec())
                .collect(),
            actor_adams: self.actors.iter().map(|a| a.adam.clone()).collect(),
            rngs: self.actors.iter().map(|a| a.rng.clone()).collect(),
            critic: self.critic.params().to_vec(),
            target: self.target.params().to_vec(),
            critic_adam: self.critic_adam.clone(),
            shot_rngs: self.shot_networks().map(|n| n.rng_state()).collect(),
        }
    }

    /// Every network that may sample shots: the actors, the critic, the target critic.
    fn shot_networks(&self) -> impl Iterator<Item = &dyn Policy> {
        self.actors
            .iter()
            .map(|a| &a.net as &dyn Policy)
            .chain([self.critic.as_ref(), self.target.as_ref()])
    }

    /// Restore the shot generators of [`QmacnState::shot_rngs`].
    fn set_shot_rngs(&mut self, rngs: Vec<Option<ChaCha8Rng>>) -> Result<(), TrainError> {
        let mut nets: Vec<&mut dyn Policy> = self
            .actors
            .iter_mut()
            .map(|a| &mut a.net as &mut dyn Policy)
            .collect();
        nets.push(self.critic.as_mut());
        nets.push(self.target.as_mut());
        if rngs.is_empty() && nets.iter().all(|n| n.rng_state().is_none()) {
            return Ok(()); // nothing samples
        }
        if rngs.len() != nets.len() {
            return Err(CheckpointError::Shape(format!(
                "{} shot generators, expected {}",
                rngs.len(),
                nets.len()
            ))
            .into());
        }
        for (net, rng) in nets.into_iter().zip(rngs) {
            match (rng, net.rng_state().is_some()) {
                (Some(r), true) => net.set_rng_state(r),
                (None, false) => {}
                _ => {
                    return Err(CheckpointError::Shape(
                        "the checkpoint's shot generators do not fit the networks (shots)".into(),
                    )
                    .into());
                }
            }
        }
        Ok(())
    }

    fn set_actor_params(&mut self, actors: &[Vec<f64>]) -> Result<(), TrainError> {
        if actors.len() != self.actors.len() {
            return Err(CheckpointError::Shape(format!(
                "{} actors, expected {}",
                actors.len(),
                self.actors.len()
            ))
            .into());
        }
        for (a, p) in self.actors.iter_mut().zip(actors) {
            a.net
                .set_params(p)
                .map_err(|e| CheckpointError::Shape(e.to_string()))?;
        }
        Ok(())
    }

    fn set_state(&mut self, s: QmacnState) -> Result<(), TrainError> {
        let n = self.actors.len();
        if s.actor_adams.len() != n || s.rngs.len() != n {
            return Err(CheckpointError::Shape("per-agent state count".into()).into());
        }
        let shape = |e: PolicyError| CheckpointError::Shape(e.to_string());
        self.set_actor_params(&s.actors)?;
        self.critic.set_params(&s.critic).map_err(shape)?;
        self.target.set_params(&s.target).map_err(shape)?;
        let adam_fits = |a: &Adam, len: usize| a.m.len() == len && a.v.len() == len;
        if !adam_fits(&s.critic_adam, s.critic.len())
            || s.actor_adams
                .iter()
                .zip(&s.actors)
                .any(|(a, p)| !adam_fits(a, p.len()))
        {
            return Err(CheckpointError::Shape("optimiser state length".into()).into());
        }
        self.critic_adam = s.critic_adam;
        for ((a, adam), rng) in self.actors.iter_mut().zip(s.actor_adams).zip(s.rngs) {
            a.adam = adam;
            a.rng = rng;
        }
        self.set_shot_rngs(s.shot_rngs)
    }
}

/// A network with finite shots draws them from stream `stream` of `seed` (others ignore it).
fn seed_shots(net: &mut (impl Policy + ?Sized), seed: u64, stream: u64) {
    if net.rng_state().is_some() {
        net.set_rng_state(stream_rng(seed, stream));
    }
}

impl<E: TrainEnv, P: Policy + Send> Algorithm<E> for Qmacn<P> {
    fn name(&self) -> &str {
        "qmacn"
    }

    fn statistics(&self) -> &'static [Statistic] {
        &STATISTICS
    }

    fn learns(&self) -> bool {
        true
    }

    fn deterministic_evaluation(&self) -> bool {
        // greedy actions: the arg-max of the logits, no sampling
        true
    }

    fn param_counts(&self) -> Vec<(String, ParamCount)> {
        vec![
            ("actor".into(), self.actors[0].net.param_count()),
            ("critic".into(), self.critic.param_count()),
        ]
    }

    fn networks(&self) -> usize {
        self.actors.len()
    }

    fn begin_episode(&mut self, env: &E, start: EpisodeStart) {
        if let EpisodeStart::Training { .. } = start {
            self.start_rollout(&env.state());
        }
    }

    fn act(
        &mut self,
        env: &E,
        obs: &[f64],
        mode: Mode,
        actions: &mut Vec<usize>,
    ) -> Result<(), TrainError> {
        let t0 = Instant::now();
        let n = env.n_agents();
        let d = env.observation_dim();
        let beta = self.settings.qmacn.beta;
        actions.resize(n, 0);
        for (i, actor) in self.actors.iter_mut().enumerate() {
            if !env.alive()[i] {
                actions[i] = 0;
                continue;
            }
            let a = actor.net.action_count();
            self.values.resize(a, 0.0);
            self.scratch.resize(a, 0.0);
            actor
                .net
                .forward(&obs[i * d..(i + 1) * d], 1, &mut self.values)?;
            self.values.iter_mut().for_each(|v| *v *= beta);
            actions[i] = match mode {
                Mode::Evaluate => greedy_action(&self.values),
                // softmax(logits / 1) sampled with one f64 of the agent's stream
                Mode::Train => Exploration::Boltzmann { temperature: 1.0 }.select(
                    &self.values,
                    0.0,
                    &mut actor.rng,
                    &mut self.scratch,
                ),
            };
        }
        self.profile.acting += t0.elapsed();
        Ok(())
    }

    fn observe(&mut self, env: &E, e: &Experience<'_, E::Info>) -> Result<(), TrainError> {
        self.record(&env.state(), e);
        if e.step.ends_episode() {
            self.learn(e.epoch)?;
        }
        Ok(())
    }

    fn end_epoch(&mut self) -> Vec<f64> {
        self.take_statistics()
    }

    fn save(&self, out: &mut Vec<u8>) -> Result<(), TrainError> {
        encode_into(&self.state(), out)
    }

    fn load(&mut self, bytes: &[u8], env: &E) -> Result<(), TrainError> {
        let s: QmacnState = decode(bytes)?;
        if self.actors.len() != env.n_agents()
            || self.actors[0].net.obs_dim() != env.observation_dim()
            || self.critic.obs_dim() != env.state_dim()
        {
            return Err(CheckpointError::Shape(
                "the algorithm does not fit the environment's agents or dimensions".into(),
            )
            .into());
        }
        self.set_state(s)
    }

    fn save_policy(&self) -> Result<Vec<u8>, TrainError> {
        let actors: Vec<&[f64]> = self.actors.iter().map(|a| a.net.params()).collect();
        encode(&actors)
    }

    fn load_policy(&mut self, bytes: &[u8]) -> Result<(), TrainError> {
        let actors: Vec<Vec<f64>> = decode(bytes)?;
        self.set_actor_params(&actors)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drone_env::DroneEnv;
    use marl_env::{MultiAgentEnv, Step};
    use mdrl::LinearQ;
    use qpolicy::{AnyPolicy, PolicyConfig};

    fn settings(gamma: f64, entropy_coef: f64) -> QmacnSettings {
        QmacnSettings {
            gamma,
            max_grad_norm: f64::INFINITY,
            adam: AdamConfig::default(),
            qmacn: QmacnConfig {
                entropy_coef,
                ..QmacnConfig::default()
            },
        }
    }

    /// A linear critic `V(s) = w · s + b` (an MLP without hidden layers; parameters
    /// `[w_0, w_1, b]`).
    fn linear_critic(w: [f64; 2], b: f64) -> Box<dyn Policy> {
        let mut c = mlp_critic(&[], 2, 1e-3, &mut stream_rng(0, 0)).expect("critic");
        c.set_params(&[w[0], w[1], b]).expect("params");
        Box::new(c)
    }

    /// A LinearQ actor (D = 2, A = 3) with every parameter 0: uniform π.
    fn zero_actor(_: &mut ChaCha8Rng) -> Result<LinearQ, TrainError> {
        let mut a = LinearQ::random(2, 3, &mut stream_rng(0, 0));
        a.params_mut().iter_mut().for_each(|p| *p = 0.0);
        Ok(a)
    }

    /// QMACN.md's two-step episode: states s0 = (1, 0), s1 = (0, 1), s2 = (1, 1), team rewards
    /// 1 and −4, time-limit end (bootstrapped); one agent acting at both steps with actions
    /// 0 then 2 on observations (1, 0), (0, 1). V(s) = 0.5 s_x − s_y + 0.25, V⁻(s) = 2 s_x + s_y.
    fn two_step(agent_steps: &[usize], last_done: bool) -> (Qmacn<LinearQ>, f64) {
        let gamma = 0.9;
        let mut q = Qmacn::new(
            settings(gamma, 0.01),
            1,
            3,
            Threads::Serial,
            zero_actor,
            |_| Ok(linear_critic([0.0, 0.0], 0.0)),
        )
        .expect("qmacn");
        q.critic = linear_critic([0.5, -1.0], 0.25);
        q.target = linear_critic([2.0, 1.0], 0.0);
        q.critic_adam = Adam::new(3, 1e-3, AdamConfig::default());
        q.start_rollout(&[1.0, 0.0]);
        let obs = [[1.0, 0.0], [0.0, 1.0]];
        let next = [[0.0, 1.0], [1.0, 1.0]];
        let rewards = [1.0, -4.0];
        let actions = [0usize, 2];
        for t in 0..2 {
            let done = last_done && t == 1;
            let step = Step {
                observations: next[t].to_vec(),
                rewards: vec![rewards[t]],
                terminated: vec![done],
                truncated: vec![t == 1 && !done],
                info: (),
            };
            let alive = [agent_steps.contains(&t)];
            q.record(
                &next[t],
                &Experience {
                    obs: &obs[t],
                    actions: &[actions[t]],
                    alive_before: &alive,
                    step: &step,
                    epoch: 9,
                    steps_total: t as u64 + 1,
                    store_terminal: true,
                },
            );
        }
        (q, gamma)
    }

    fn close(a: f64, b: f64, what: &str) {
        assert!((a - b).abs() < 1e-12, "{what}: {a} vs {b}");
    }

    #[test]
    fn two_step_episode_matches_hand_computation() {
        let (mut q, _) = two_step(&[0, 1], false);
        q.learn(9).expect("learn");
        // δ0 = 1 + 0.9·V⁻(s1) − V(s0) = 1 + 0.9·1 − 0.75 = 1.15
        // δ1 = −4 + 0.9·V⁻(s2) − V(s1) = −4 + 0.9·3 + 0.75 = −0.55
        let d = &q.critic_work.deltas;
        close(d[0], 1.15, "δ0");
        close(d[1], -0.55, "δ1");
        let stats = q.take_statistics();
        // critic loss (1.15² + 0.55²) / 2 = 0.8125; mean |δ| = 0.85; V(s0) = 0.75
        close(stats[0], 0.8125, "critic loss");
        close(stats[3], 0.85, "mean |δ|");
        close(stats[4], 0.75, "V(s0)");
        // uniform π over 3 actions: log π = −ln 3, H = ln 3;
        // actor loss = −(1.15 − 0.55)(−ln 3)/2 − 0.01 ln 3 = 0.29 ln 3
        close(stats[1], 0.29 * 3f64.ln(), "actor loss");
        close(stats[2], 3f64.ln(), "entropy");
        // epoch 9 with target_every_epochs = 10: the target is now the updated critic
        assert_eq!(q.target.params(), q.critic.params());
    }

    #[test]
    fn a_terminal_step_does_not_bootstrap() {
        let (mut q, _) = two_step(&[0, 1], true);
        q.learn(0).expect("learn");
        // every agent terminated at step 1: no bootstrap, and no agent is alive after it, so
        // the team reward is 0 (not the −4 of the terminated agent): δ1 = 0 − V(s1) = 0.75
        // (bootstrapping would give 0 + 0.9·3 + 0.75 = 3.45)
        close(q.critic_work.deltas[1], 0.75, "δ1");
        // epoch 0: no target copy yet
        assert_eq!(q.target.params(), &[2.0, 1.0, 0.0]);
    }

    fn log_pi(q: &mut Qmacn<LinearQ>, obs: &[f64], action: usize) -> f64 {
        let mut v = vec![0.0; 3];
        q.actors[0].net.forward(obs, 1, &mut v).expect("fwd");
        let (mut p, mut l) = (vec![0.0; 3], vec![0.0; 3]);
        log_softmax(&v, &mut p, &mut l);
        l[action]
    }

    #[test]
    fn positive_td_error_raises_log_pi_and_negative_lowers_it() {
        // the agent acts only at step 0 (δ0 = 1.15 > 0) or only at step 1 (δ1 = −0.55 < 0)
        for (t, obs, action, rises) in [(0, [1.0, 0.0], 0, true), (1, [0.0, 1.0], 2, false)] {
            let (mut q, _) = two_step(&[t], false);
            let before = log_pi(&mut q, &obs, action);
            q.learn(0).expect("learn");
            let after = log_pi(&mut q, &obs, action);
            assert_eq!(after > before, rises, "step {t}: {before} → {after}");
        }
    }

    /// The sections of `scenarios/smoke.toml` these tests use (the drone application's whole
    /// configuration lives in `drone-run`, above this crate).
    #[derive(serde::Deserialize, Default)]
    #[serde(default)]
    struct SmokeConfig {
        env: drone_env::Scenario,
        train: TrainConfig,
        qmacn: QmacnConfig,
        policy: SmokePolicies,
    }

    #[derive(serde::Deserialize, Default)]
    #[serde(default)]
    struct SmokePolicies {
        quantum: qpolicy::QuantumConfig,
        mlp: qpolicy::MlpConfig,
    }

    impl SmokeConfig {
        fn load(path: &std::path::Path) -> Self {
            let text = std::fs::read_to_string(path).expect("smoke.toml");
            toml::from_str(&text).expect("smoke.toml parses")
        }
    }

    /// One episode of `smoke` (20 steps) played by a fresh QMACN with `kind` actors and critic.
    fn smoke_episode(quantum: bool) -> Qmacn<AnyPolicy> {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml");
        let cfg = SmokeConfig::load(&path);
        let pc = if quantum {
            PolicyConfig::Quantum(cfg.policy.quantum.clone())
        } else {
            PolicyConfig::Mlp(cfg.policy.mlp.clone())
        };
        let (d, a) = (cfg.env.observation_dim(), drone_env::ACTION_COUNT);
        let s = cfg.env.state_dim();
        let c = cfg.qmacn.critic.clone();
        let layers = cfg.policy.quantum.clone();
        let mut q = Qmacn::new(
            QmacnSettings::of(&cfg.train, &cfg.qmacn),
            cfg.env.drones.count,
            11,
            Threads::Serial,
            |rng| pc.build(d, a, rng).map_err(TrainError::from),
            |rng| -> Result<Box<dyn Policy>, TrainError> {
                Ok(if quantum {
                    Box::new(QuantumCritic::new(
                        &layers,
                        s,
                        c.qubits,
                        c.scale,
                        c.learning_rate,
                        rng,
                    )?)
                } else {
                    Box::new(mlp_critic(&c.hidden, s, c.mlp_learning_rate, rng)?)
                })
            },
        )
        .expect("qmacn");
        // a target that differs from the critic, so that δ mixes the two
        let shifted: Vec<f64> = q.critic.params().iter().map(|p| p * 0.9 + 0.01).collect();
        q.target.set_params(&shifted).expect("target");
        let mut env = DroneEnv::new(cfg.env.clone(), 11).expect("env");
        let (mut obs, _) = env.reset(None);
        Algorithm::<DroneEnv>::begin_episode(
            &mut q,
            &env,
            EpisodeStart::Training {
                epoch: 0,
                epochs: 1,
            },
        );
        let mut actions = Vec::new();
        let mut alive = vec![true; env.n_agents()];
        loop {
            alive.copy_from_slice(env.alive());
            Algorithm::<DroneEnv>::act(&mut q, &env, &obs, Mode::Train, &mut actions).expect("act");
            let step = env.step(&actions).expect("step");
            let e = Experience {
                obs: &obs,
                actions: &actions,
                alive_before: &alive,
                step: &step,
                epoch: 0,
                steps_total: 1,
                store_terminal: env.transition_on_termination(),
            };
            q.record(&env.state(), &e);
            obs.clone_from(&step.observations);
            if step.ends_episode() {
                break;
            }
        }
        assert_eq!(q.rollout.len(), cfg.env.world.episode_steps);
        q
    }

    /// Central differences of `f` at every parameter of `net` against `grad`.
    fn check_fd(name: &str, params: &[f64], grad: &[f64], mut f: impl FnMut(&[f64]) -> f64) {
        let h = 1e-5;
        let mut p = params.to_vec();
        let mut worst: f64 = 0.0;
        for i in 0..p.len() {
            let x = p[i];
            p[i] = x + h;
            let up = f(&p);
            p[i] = x - h;
            let down = f(&p);
            p[i] = x;
            let fd = (up - down) / (2.0 * h);
            let err = (fd - grad[i]).abs() / (1.0 + grad[i].abs());
            worst = worst.max(err);
            assert!(
                err < 1e-6,
                "{name} parameter {i}: analytic {} vs fd {fd}",
                grad[i]
            );
        }
        assert!(
            grad.iter().any(|g| g.abs() > 1e-6),
            "{name}: all-zero gradient"
        );
        eprintln!(
            "{name}: {} parameters, worst relative error {worst:.2e}",
            p.len()
        );
    }

    fn check_whole_loss_gradients(quantum: bool) {
        let mut q = smoke_episode(quantum);
        let kind = if quantum { "quantum" } else { "mlp" };
        let gamma = q.settings.gamma;
        let mut w = CriticWork::default();
        target_values(q.target.as_mut(), &q.rollout, &mut w).expect("target");
        td_errors(q.critic.as_mut(), &q.rollout, gamma, &mut w).expect("td");
        critic_backward(q.critic.as_mut(), &mut w).expect("backward");
        let (params, grad) = (q.critic.params().to_vec(), q.critic.grads().to_vec());
        let deltas = w.deltas.clone();
        {
            let (critic, rollout) = (&mut q.critic, &q.rollout);
            check_fd(&format!("{kind} critic loss"), &params, &grad, |p| {
                critic.set_params(p).expect("set");
                let mut w2 = w.clone();
                td_errors(critic.as_mut(), rollout, gamma, &mut w2).expect("td")
            });
        }
        let (beta, c_h) = (1.3, 0.05);
        for i in 0..q.actors.len() {
            let steps = q.rollout.agents[i].clone();
            let mut aw = ActorWork::default();
            let net = &mut q.actors[i].net;
            actor_loss(net, &steps, &deltas, beta, c_h, &mut aw, true)
                .expect("loss")
                .expect("steps");
            let (params, grad) = (net.params().to_vec(), net.grads().to_vec());
            check_fd(&format!("{kind} actor {i} loss"), &params, &grad, |p| {
                net.set_params(p).expect("set");
                actor_loss(net, &steps, &deltas, beta, c_h, &mut aw, false)
                    .expect("loss")
                    .expect("steps")
                    .loss
            });
        }
    }

    #[test]
    fn quantum_whole_loss_gradients_match_central_differences() {
        check_whole_loss_gradients(true);
    }

    #[test]
    fn mlp_whole_loss_gradients_match_central_differences() {
        check_whole_loss_gradients(false);
    }

    #[test]
    fn team_reward_is_the_mean_over_agents_alive_after_the_step() {
        assert_eq!(team_reward(&[1.0, 3.0, 8.0], &[false, false, true]), 2.0);
        assert_eq!(team_reward(&[1.0, 3.0], &[true, true]), 0.0);
    }
}

#[cfg(test)]
mod critic_tests {
    use super::*;

    #[test]
    fn the_quantum_critic_ignores_the_actors_noise_and_shots() {
        let exact = QuantumConfig::default();
        let noisy = QuantumConfig {
            noise: NoiseConfig {
                depolarizing: 0.1,
                readout: 0.05,
                ..NoiseConfig::default()
            },
            shots: 100,
            ..QuantumConfig::default()
        };
        let states: Vec<f64> = (0..3 * 22).map(|i| (i as f64 * 0.37).sin()).collect();
        let values = |layers: &QuantumConfig| {
            let mut c = QuantumCritic::new(layers, 22, 4, 10.0, 1e-2, &mut stream_rng(5, 2))
                .expect("critic");
            let mut v = vec![0.0; 3];
            c.forward(&states, 3, &mut v).expect("forward");
            v
        };
        assert_eq!(values(&exact), values(&noisy));
    }
}
