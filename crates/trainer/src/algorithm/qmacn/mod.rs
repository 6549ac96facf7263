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
//! The critic is described by [`Critic`]: the quantum critic ([`qpolicy::QuantumCritic`], the
//! actor's re-uploading circuit on `qmacn.critic.qubits` qubits over `state()`, exact —
//! adjoint gradients, f64 — with the readout `V = w · ⟨Z⟩ + b`), or an MLP with one output.
//!
//! Files: `losses.rs` (the episode and both losses), `critic.rs` (the critic's description),
//! this one (the algorithm), `tests.rs`.

use std::time::{Duration, Instant};

use marl_env::TrainEnv;
use mdrl::{Exploration, PerAgent, stream_rng, streams};
use qpolicy::{ParamCount, Policy, greedy_action, softmax};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::codec::{
    check_count, decode, encode, encode_into, restore_all_params, restore_params, restore_shots,
    seed_shots,
};
use super::{
    Algorithm, Decision, EpisodeStart, Experience, Mode, Persistence, Statistic, Threads, ValueKind,
};
use crate::TrainError;
use crate::checkpoint::CheckpointError;
use crate::config::{QmacnConfig, TrainConfig};
use crate::optim::{Adam, AdamConfig, Names, Optimiser};

mod critic;
mod losses;
#[cfg(test)]
mod tests;

pub use critic::{Critic, mlp_critic};
pub use losses::{
    ActorLoss, ActorWork, AgentSteps, CriticWork, Rollout, actor_loss, critic_backward,
    target_values, td_errors, team_reward,
};
pub(crate) use losses::{LogitGrad, entropy_of, log_softmax};

/// How the actors' values are named in non-finite errors (QMACN's and PPO's).
pub(crate) const ACTOR: Names = Names {
    loss: "actor loss",
    norm: "actor gradient norm",
    parameter: "actor parameter",
};

/// How the critic's values are named in non-finite errors (QMACN's and PPO's).
pub(crate) const CRITIC: Names = Names {
    loss: "critic loss",
    norm: "critic gradient norm",
    parameter: "critic parameter",
};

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

/// One actor, its optimiser, sampling generator and update memory.
struct Actor<P> {
    net: P,
    /// Time in the update's forward/loss pass and in its backward pass and step.
    time: (Duration, Duration),
    opt: Optimiser,
    rng: ChaCha8Rng,
    work: ActorWork,
    sums: Sums,
}

/// Running sums of an epoch's actor statistics.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    loss: f64,
    entropy: f64,
    n: u64,
}

/// One optimiser step of actor `i` on its steps of the rollout at epoch `epoch`.
fn update_actor<P: Policy>(
    actor: &mut Actor<P>,
    steps: &AgentSteps,
    deltas: &[f64],
    s: &QmacnSettings,
    (epoch, i): (usize, usize),
) -> Result<(), TrainError> {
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
    actor.time.0 += t1 - t0;
    if !l.loss.is_finite() {
        return Err(ACTOR.loss_error(l.loss, epoch, i));
    }
    actor.net.zero_grad();
    actor.net.backward(&actor.work.d_values)?;
    actor
        .opt
        .step(&mut actor.net, Some(s.max_grad_norm))
        .map_err(|e| e.at(&ACTOR, epoch, i))?;
    actor.time.1 += t1.elapsed();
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
    critic_opt: Optimiser,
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
    /// `n_agents` actors made by `make_actor` from their initialisation streams
    /// ([`PerAgent::Init`]: `100 + i` of `seed`), and the critic (and its target, an exact
    /// copy) made by `make_critic` from stream [`streams::CRITIC_INIT`] (e.g. with
    /// [`Critic::build`]); learning rates come from the networks.
    pub fn new(
        settings: QmacnSettings,
        n_agents: usize,
        seed: u64,
        threads: Threads,
        mut make_actor: impl FnMut(&mut ChaCha8Rng) -> Result<P, TrainError>,
        mut make_critic: impl FnMut(&mut ChaCha8Rng) -> Result<Box<dyn Policy>, TrainError>,
    ) -> Result<Self, TrainError> {
        streams::check_agent_count(n_agents)?;
        let mut actors = Vec::with_capacity(n_agents);
        for i in 0..n_agents {
            let mut net = make_actor(&mut PerAgent::Init.rng(seed, i))?;
            seed_shots(&mut net, seed, PerAgent::Shots.stream(i));
            let n = net.params().len();
            actors.push(Actor {
                opt: Optimiser::new(n, net.learning_rate(), settings.adam),
                net,
                rng: PerAgent::Explore.rng(seed, i),
                work: ActorWork::default(),
                sums: Sums::default(),
                time: (Duration::ZERO, Duration::ZERO),
            });
        }
        let mut critic = make_critic(&mut stream_rng(seed, streams::CRITIC_INIT))?;
        let mut target = make_critic(&mut stream_rng(seed, streams::CRITIC_INIT))?;
        target.set_params(critic.params())?;
        seed_shots(critic.as_mut(), seed, streams::CRITIC_SHOTS);
        seed_shots(target.as_mut(), seed, streams::TARGET_CRITIC_SHOTS);
        let n = critic.params().len();
        Ok(Self {
            critic_opt: Optimiser::new(n, critic.learning_rate(), settings.adam),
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

    /// δ with the critic before this update, then one optimiser step of the critic.
    fn update_critic(&mut self, epoch: usize, first: bool) -> Result<(), TrainError> {
        let w = &mut self.critic_work;
        let loss = td_errors(self.critic.as_mut(), &self.rollout, self.settings.gamma, w)?;
        if !loss.is_finite() {
            return Err(CRITIC.loss_error(loss, epoch, 0));
        }
        let abs_td = w.deltas.iter().map(|d| d.abs()).sum::<f64>() / w.deltas.len() as f64;
        if first {
            self.critic_sums.initial_value = w.values[0];
        }
        critic_backward(self.critic.as_mut(), w)?;
        self.critic_opt
            .step(self.critic.as_mut(), Some(self.settings.max_grad_norm))
            .map_err(|e| e.at(&CRITIC, epoch, 0))?;
        self.critic_sums.loss += loss;
        self.critic_sums.abs_td += abs_td;
        self.critic_sums.n += 1;
        Ok(())
    }

    /// One optimiser step of every actor (on the algorithm's [`Threads`]).
    fn update_actors(&mut self, epoch: usize) -> Result<(), TrainError> {
        let (rollout, s) = (&self.rollout, &self.settings);
        let deltas = &self.critic_work.deltas;
        self.threads.try_each(&mut self.actors, |i, a| {
            update_actor(a, &rollout.agents[i], deltas, s, (epoch, i))
        })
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
            actor_adams: self.actors.iter().map(|a| a.opt.adam.clone()).collect(),
            rngs: self.actors.iter().map(|a| a.rng.clone()).collect(),
            critic: self.critic.params().to_vec(),
            target: self.target.params().to_vec(),
            critic_adam: self.critic_opt.adam.clone(),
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
        if rngs.is_empty() && self.shot_networks().all(|n| n.rng_state().is_none()) {
            return Ok(()); // nothing samples
        }
        let mut nets: Vec<&mut dyn Policy> = self
            .actors
            .iter_mut()
            .map(|a| &mut a.net as &mut dyn Policy)
            .collect();
        nets.push(self.critic.as_mut());
        nets.push(self.target.as_mut());
        check_count("shot generators", rngs.len(), nets.len())?;
        for (net, rng) in nets.into_iter().zip(rngs) {
            restore_shots(net, rng)?;
        }
        Ok(())
    }

    fn set_actor_params(&mut self, actors: &[Vec<f64>]) -> Result<(), TrainError> {
        let nets = self.actors.iter_mut().map(|a| &mut a.net);
        Ok(restore_all_params(nets, actors, "actors")?)
    }

    fn set_state(&mut self, s: QmacnState) -> Result<(), TrainError> {
        let n = self.actors.len();
        if s.actor_adams.len() != n || s.rngs.len() != n {
            return Err(CheckpointError::Shape("per-agent state count".into()).into());
        }
        self.set_actor_params(&s.actors)?;
        restore_params(self.critic.as_mut(), &s.critic)?;
        restore_params(self.target.as_mut(), &s.target)?;
        self.critic_opt.restore(s.critic_adam)?;
        for ((a, adam), rng) in self.actors.iter_mut().zip(s.actor_adams).zip(s.rngs) {
            a.opt.restore(adam)?;
            a.rng = rng;
        }
        self.set_shot_rngs(s.shot_rngs)
    }
}

impl<E: TrainEnv, P: Policy + Send> Algorithm<E> for Qmacn<P> {
    fn name(&self) -> &str {
        "qmacn"
    }

    fn statistics(&self) -> &'static [Statistic] {
        &STATISTICS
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

    /// One action per actor (sampled from `π_i` when training, greedy when evaluating), and
    /// the decisions — the probabilities `π_i(· | o_i)` — when asked for.
    fn act(
        &mut self,
        env: &E,
        obs: &[f64],
        mode: Mode,
        actions: &mut Vec<usize>,
        mut decisions: Option<&mut Vec<Decision>>,
    ) -> Result<(), TrainError> {
        if let Some(out) = decisions.as_deref_mut() {
            out.clear();
        }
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
            if let Some(out) = decisions.as_deref_mut() {
                let row = &obs[i * d..(i + 1) * d];
                let mut decision =
                    Decision::new(i, row, &self.values, actor.net.last_readout(), actions[i]);
                softmax(&self.values, &mut decision.values);
                out.push(decision);
            }
        }
        self.profile.acting += t0.elapsed();
        Ok(())
    }

    fn decision_values(&self) -> Option<ValueKind> {
        Some(ValueKind::Probabilities)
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
}

impl<P: Policy + Send> Qmacn<P> {}

impl<E: TrainEnv, P: Policy + Send> Persistence<E> for Qmacn<P> {
    fn learns(&self) -> bool {
        true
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
