//! IPPO and MAPPO (MARL.md) as one [`Algorithm`]: PPO-clip actors of any [`Policy`], whose
//! outputs are the logits of `π(· | o) = softmax(f(o))`, trained on the team reward (the mean
//! reward of the agents that acted, as VDN's) against critics of any [`Policy`] with one
//! output: IPPO's per agent on the agent's observation, MAPPO's one on the environment's
//! `state()`.
//!
//! Training samples `a ~ π` (one `f64` per alive agent and step from its stream `200 + i`) and
//! keeps `log π_old(a | o)`; evaluation is greedy. Every `ppo.rollout_steps` environment steps
//! (a rollout may end inside an episode) the update:
//!
//! 1. each critic values its rows as it is (`V_old(x_t)`, `V_old(x_{t+1})`); GAE(λ) with
//!    `ppo.gamma` gives the advantages `A_t` ([`gae`]) and the returns `R_t = A_t + V_old(x_t)`;
//!    the advantages are normalised over the acting rows (`ppo.normalize_advantages`);
//! 2. `ppo.epochs` passes, each over the rows of every network shuffled (stream
//!    [`mdrl::streams::PPO_MINIBATCH`], drawn network by network) and cut into
//!    `ppo.minibatches` minibatches; on each, every actor takes one Adam step on
//!    `− mean min(ρ A, clip(ρ, 1 ± ε) A) − c_H mean H(π)` (`ρ = π(a | o) / π_old(a | o)`;
//!    [`actor_loss`]) and every critic one on the clipped value loss
//!    `c_V mean max(ℓ(V − R), ℓ(V_old + clip(V − V_old, ±c) − R))` ([`critic_loss`]); every
//!    gradient clipped to `train.max_grad_norm` per network.
//!
//! With `train.share_parameters` one actor serves every agent (its input the observation and
//! the agent's one-hot), and IPPO's critics are one shared critic the same way. Actors and
//! critics step in parallel; results do not depend on the thread count.
//!
//! Files: `rollout.rs` (what is recorded), `losses.rs` (GAE and both losses), `nets.rs` (the
//! networks and their steps), `state.rs` (checkpoints), this one, `tests.rs`.

use marl_env::TrainEnv;
use mdrl::{Exploration, PerAgent, stream_rng, streams};
use qpolicy::{
    ParamCount, Policy, PolicyConfig, QuantumConfig, QuantumCriticConfig, greedy_action,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::qmacn::log_softmax;
use super::valuemix::Dims;
use super::{Algorithm, Critic, Decision, EpisodeStart, Experience, Mode, Statistic, Threads};
use super::{ValueKind, seed_shots};
use crate::TrainError;
use crate::config::{AlgorithmKind, CriticNetwork, PpoConfig, PpoCriticConfig, TrainConfig};

mod losses;
mod nets;
mod rollout;
mod state;
#[cfg(test)]
mod tests;

pub use losses::{
    ActorBatch, ActorLoss, ActorWork, CriticBatch, GaeInputs, ValueLoss, actor_loss, critic_loss,
    gae,
};
pub use nets::{ActorNet, CriticNet};
pub use rollout::{AgentRows, Centralised, Rollout, Track};
pub use state::PpoState;

/// The statistics of IPPO and MAPPO: means over the epoch's minibatch steps (NaN when none).
const STATISTICS: [Statistic; 5] = [
    Statistic {
        name: "actor_loss",
        tag: "losses/actor",
    },
    Statistic {
        name: "critic_loss",
        tag: "losses/critic",
    },
    Statistic {
        name: "entropy",
        tag: "losses/entropy",
    },
    Statistic {
        name: "clip_fraction",
        tag: "charts/clip_fraction",
    },
    Statistic {
        name: "approx_kl",
        tag: "charts/approx_kl",
    },
];

/// IPPO or MAPPO.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PpoKind {
    /// Per-agent critics on the agents' observations.
    Ippo,
    /// One centralised critic on `state()`.
    Mappo,
}

impl PpoKind {
    /// The `train.algorithm` it is.
    pub fn algorithm(self) -> AlgorithmKind {
        match self {
            PpoKind::Ippo => AlgorithmKind::Ippo,
            PpoKind::Mappo => AlgorithmKind::Mappo,
        }
    }

    fn centralised(self) -> Centralised {
        match self {
            PpoKind::Ippo => Centralised::No,
            PpoKind::Mappo => Centralised::State,
        }
    }
}

/// What a PPO learner is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct PpoSettings {
    /// IPPO or MAPPO.
    pub kind: PpoKind,
    /// The `[ppo]` section.
    pub ppo: PpoConfig,
    /// The `[train]` section (`share_parameters`, `max_grad_norm`, `adam`).
    pub train: TrainConfig,
}

/// The critic of `[ppo.critic]` for actors configured by `actors`; the quantum critic takes
/// `layers` (`[policy.quantum]`'s) whatever the actors are.
pub fn ppo_critic(
    config: &PpoCriticConfig,
    actors: &PolicyConfig,
    layers: &QuantumConfig,
) -> Critic {
    let quantum = match config.network {
        CriticNetwork::Actor => matches!(actors, PolicyConfig::Quantum(_)),
        CriticNetwork::Quantum => true,
        CriticNetwork::Mlp => false,
    };
    if quantum {
        Critic::Quantum(QuantumCriticConfig::new(
            layers,
            config.qubits,
            config.scale,
            config.learning_rate,
        ))
    } else {
        Critic::Mlp(qpolicy::MlpConfig {
            hidden: config.hidden.clone(),
            learning_rate: config.mlp_learning_rate,
        })
    }
}

/// The input dimension of the critic of `kind` on `dims` (MAPPO: the state; IPPO: the
/// observation, and the one-hot of the agent when shared).
pub fn critic_inputs(kind: PpoKind, dims: Dims, shared: bool) -> usize {
    match kind {
        PpoKind::Mappo => dims.state_dim,
        PpoKind::Ippo if shared => dims.obs_dim + dims.agents,
        PpoKind::Ippo => dims.obs_dim,
    }
}

/// Working memory of acting.
#[derive(Debug, Default)]
struct Scratch {
    input: Vec<f64>,
    values: Vec<f64>,
    probs: Vec<f64>,
    log_probs: Vec<f64>,
    /// Per network, the shuffled rows of the pass in progress.
    perms: Vec<Vec<usize>>,
    /// Per track, the advantages of the update in progress.
    advantages: Vec<Vec<f64>>,
}

/// IPPO or MAPPO over actors of any [`Policy`] `P`.
pub struct Ppo<P> {
    settings: PpoSettings,
    dims: Dims,
    actors: Vec<ActorNet<P>>,
    critics: Vec<CriticNet>,
    /// Action-sampling stream of every agent ([`PerAgent::Explore`]).
    explore: Vec<ChaCha8Rng>,
    /// Minibatch shuffles ([`streams::PPO_MINIBATCH`]).
    shuffle: ChaCha8Rng,
    rollout: Rollout,
    threads: Threads,
    /// `state()` before the step being played (MAPPO, taken when acting in training).
    state_before: Vec<f64>,
    /// `log π(a_i | o_i)` of the actions just chosen.
    log_probs: Vec<f64>,
    scratch: Scratch,
}

impl<P: Policy + Send> Ppo<P> {
    /// A learner for `dims`: actors made by `make_actor(input_dim, rng)` from agent `i`'s
    /// initialisation stream ([`PerAgent::Init`]; the shared actor agent 0's, its input the
    /// observation and the agent's one-hot), critics by `make_critic(input_dim, rng)` one
    /// after another from stream [`streams::CRITIC_INIT`] (e.g. with [`Critic::build`]).
    /// Critics must not sample (no shots): their values are the advantages' baseline.
    pub fn new(
        settings: PpoSettings,
        dims: Dims,
        seed: u64,
        threads: Threads,
        mut make_actor: impl FnMut(usize, &mut ChaCha8Rng) -> Result<P, TrainError>,
        mut make_critic: impl FnMut(usize, &mut ChaCha8Rng) -> Result<Box<dyn Policy>, TrainError>,
    ) -> Result<Self, TrainError> {
        let n = dims.agents;
        if n == 0 {
            return Err(mdrl::MdrlError::NoDrones.into());
        }
        streams::check_agent_count(n)?;
        let (tc, shared) = (&settings.train, settings.train.share_parameters);
        let mut actors = Vec::new();
        if shared {
            let net = make_actor(dims.obs_dim + n, &mut PerAgent::Init.rng(seed, 0))?;
            actors.push(ActorNet::new(net, (0..n).collect(), Some(n), tc.adam));
        } else {
            for i in 0..n {
                let net = make_actor(dims.obs_dim, &mut PerAgent::Init.rng(seed, i))?;
                actors.push(ActorNet::new(net, vec![i], None, tc.adam));
            }
        }
        for (k, a) in actors.iter_mut().enumerate() {
            seed_shots(&mut a.net, seed, PerAgent::Shots.stream(k));
        }
        let kind = settings.kind;
        let groups: Vec<(Vec<usize>, Option<usize>)> = match kind {
            PpoKind::Mappo => vec![(vec![0], None)],
            PpoKind::Ippo if shared => vec![((0..n).collect(), Some(n))],
            PpoKind::Ippo => (0..n).map(|i| (vec![i], None)).collect(),
        };
        let inputs = critic_inputs(kind, dims, shared);
        let mut rng = stream_rng(seed, streams::CRITIC_INIT);
        let mut critics = Vec::with_capacity(groups.len());
        for (tracks, one_hot) in groups {
            let net = make_critic(inputs, &mut rng)?;
            if net.rng_state().is_some() {
                return Err(TrainError::InvalidArgument {
                    argument: "critic",
                    expected: "a network that draws no randomness (no shots)",
                    found: "a sampling network".into(),
                });
            }
            critics.push(CriticNet::new(net, tracks, one_hot, tc.adam));
        }
        Ok(Self {
            dims,
            actors,
            critics,
            explore: (0..n).map(|i| PerAgent::Explore.rng(seed, i)).collect(),
            shuffle: stream_rng(seed, streams::PPO_MINIBATCH),
            rollout: Rollout::new(kind.centralised(), n),
            threads,
            state_before: Vec::new(),
            log_probs: vec![0.0; n],
            scratch: Scratch::default(),
            settings,
        })
    }

    /// The actor networks.
    pub fn actors(&self) -> &[ActorNet<P>] {
        &self.actors
    }

    /// The critic networks.
    pub fn critics(&self) -> &[CriticNet] {
        &self.critics
    }

    /// The rollout recorded since the last update.
    pub fn rollout(&self) -> &Rollout {
        &self.rollout
    }

    /// The update of the recorded rollout (see the module documentation), then a new rollout.
    pub fn learn(&mut self, epoch: usize) -> Result<(), TrainError> {
        let p = self.settings.ppo.clone();
        let rollout = &self.rollout;
        self.threads.try_each(&mut self.critics, |_, c| {
            c.value(rollout, p.gamma, p.gae_lambda)
        })?;
        self.collect_advantages();
        let (rollout, advantages) = (&self.rollout, &self.scratch.advantages);
        let d = self.dims.obs_dim;
        self.threads
            .map(&mut self.actors, |_, a| a.prepare(rollout, advantages, d));
        let max_norm = self.settings.train.max_grad_norm;
        let actor_constants = (p.clip, p.entropy_coef, max_norm);
        let value = ValueLoss {
            loss: p.value_loss,
            clip: p.value_clip,
            coef: p.value_coef,
        };
        let parts = p.minibatches;
        for _ in 0..p.epochs {
            self.shuffle_rows();
            let (na, perms) = (self.actors.len(), &self.scratch.perms);
            for m in 0..parts {
                self.threads.try_each(&mut self.actors, |k, a| {
                    let idx = part(&perms[k], m, parts);
                    a.step(idx, actor_constants, (epoch, a.members[0]))
                })?;
                self.threads.try_each(&mut self.critics, |k, c| {
                    let idx = part(&perms[na + k], m, parts);
                    c.step(idx, (value, max_norm), (epoch, c.tracks[0]))
                })?;
            }
        }
        self.rollout.clear();
        Ok(())
    }

    /// Every track's advantages from its critic, normalised over the acting rows when asked.
    fn collect_advantages(&mut self) {
        let adv = &mut self.scratch.advantages;
        adv.resize_with(self.rollout.tracks.len(), Vec::new);
        for c in &self.critics {
            for (slot, &k) in c.tracks.iter().enumerate() {
                adv[k].clear();
                adv[k].extend_from_slice(c.advantages(slot));
            }
        }
        if !self.settings.ppo.normalize_advantages {
            return;
        }
        let r = &self.rollout;
        let mut acting = Vec::new();
        for (i, rows) in r.agents.iter().enumerate() {
            let track = &adv[r.track_of(i)];
            acting.extend(rows.track_rows.iter().map(|&j| track[j]));
        }
        if acting.is_empty() {
            return;
        }
        let count = acting.len() as f64;
        let mean = acting.iter().sum::<f64>() / count;
        let var = acting.iter().map(|a| (a - mean) * (a - mean)).sum::<f64>() / count;
        let scale = 1.0 / (var.sqrt() + 1e-5);
        for a in adv.iter_mut().flatten() {
            *a = (*a - mean) * scale;
        }
    }

    /// One permutation of the rows of every network (actors, then critics), drawn in that
    /// order from the shuffle stream (Fisher–Yates).
    fn shuffle_rows(&mut self) {
        let rows: Vec<usize> = self
            .actors
            .iter()
            .map(ActorNet::rows)
            .chain(self.critics.iter().map(CriticNet::rows))
            .collect();
        let perms = &mut self.scratch.perms;
        perms.resize_with(rows.len(), Vec::new);
        for (perm, &len) in perms.iter_mut().zip(&rows) {
            perm.clear();
            perm.extend(0..len);
            for i in (1..len).rev() {
                let j = self.shuffle.random_range(0..=i);
                perm.swap(i, j);
            }
        }
    }

    /// The epoch's statistics in [`STATISTICS`] order, resetting the sums.
    fn take_statistics(&mut self) -> Vec<f64> {
        let mut a = nets_sums(&mut self.actors);
        let (mut critic, mut critic_steps) = (0.0, 0u64);
        for c in &mut self.critics {
            let (l, n) = std::mem::take(&mut c.sums);
            critic += l;
            critic_steps += n;
        }
        let mean = |x: f64, n: u64| if n == 0 { f64::NAN } else { x / n as f64 };
        let n = a.steps;
        a.steps = 0;
        vec![
            mean(a.loss, n),
            mean(critic, critic_steps),
            mean(a.entropy, n),
            mean(a.clip_fraction, n),
            mean(a.approx_kl, n),
        ]
    }
}

/// Rows `m` of `parts` equal parts of `perm`.
fn part(perm: &[usize], m: usize, parts: usize) -> &[usize] {
    let len = perm.len();
    &perm[m * len / parts..(m + 1) * len / parts]
}

/// The actors' statistics summed in actor order, each actor's reset.
fn nets_sums<P>(actors: &mut [ActorNet<P>]) -> nets::ActorSums {
    let mut t = nets::ActorSums::default();
    for a in actors {
        let s = std::mem::take(&mut a.sums);
        t.loss += s.loss;
        t.entropy += s.entropy;
        t.clip_fraction += s.clip_fraction;
        t.approx_kl += s.approx_kl;
        t.steps += s.steps;
    }
    t
}

impl<E: TrainEnv, P: Policy + Send> Algorithm<E> for Ppo<P> {
    fn name(&self) -> &str {
        self.settings.kind.algorithm().name()
    }

    fn statistics(&self) -> &'static [Statistic] {
        &STATISTICS
    }

    fn deterministic_evaluation(&self) -> bool {
        // greedy actions: the arg-max of the logits, no sampling
        true
    }

    fn param_counts(&self) -> Vec<(String, ParamCount)> {
        let shared = self.settings.train.share_parameters;
        let actor = if shared { "actor (shared)" } else { "actor" };
        let critic = match self.settings.kind {
            PpoKind::Ippo if shared => "critic (shared)",
            PpoKind::Ippo => "critic",
            PpoKind::Mappo => "critic (centralised)",
        };
        vec![
            (actor.into(), self.actors[0].net.param_count()),
            (critic.into(), self.critics[0].net.param_count()),
        ]
    }

    fn networks(&self) -> usize {
        self.actors.len()
    }

    fn begin_episode(&mut self, _env: &E, _start: EpisodeStart) {}

    /// One action per alive agent (sampled from `π` when training, greedy when evaluating),
    /// its `log π`, and the decisions — the probabilities `π(· | o_i)` — when asked for.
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
        let (n, d) = (env.n_agents(), env.observation_dim());
        if mode == Mode::Train && self.settings.kind == PpoKind::Mappo {
            self.state_before = env.state();
        }
        actions.clear();
        actions.resize(n, 0);
        let s = &mut self.scratch;
        for actor in &mut self.actors {
            let a = actor.net.action_count();
            for v in [&mut s.values, &mut s.probs, &mut s.log_probs] {
                v.resize(a, 0.0);
            }
            for &i in &actor.members {
                if !env.alive()[i] {
                    continue;
                }
                let row = &obs[i * d..(i + 1) * d];
                actor.input(row, i, &mut s.input);
                actor.net.forward(&s.input, 1, &mut s.values)?;
                actions[i] = match mode {
                    Mode::Evaluate => greedy_action(&s.values),
                    // softmax(logits / 1) sampled with one f64 of the agent's stream
                    Mode::Train => Exploration::Boltzmann { temperature: 1.0 }.select(
                        &s.values,
                        0.0,
                        &mut self.explore[i],
                        &mut s.probs,
                    ),
                };
                log_softmax(&s.values, &mut s.probs, &mut s.log_probs);
                self.log_probs[i] = s.log_probs[actions[i]];
                if let Some(out) = decisions.as_deref_mut() {
                    let readout = actor.net.last_readout();
                    out.push(Decision::new(i, row, &s.probs, readout, actions[i]));
                }
            }
        }
        Ok(())
    }

    fn decision_values(&self) -> Option<ValueKind> {
        Some(ValueKind::Probabilities)
    }

    fn observe(&mut self, env: &E, e: &Experience<'_, E::Info>) -> Result<(), TrainError> {
        let next_state = match self.settings.kind {
            PpoKind::Mappo => env.state(),
            PpoKind::Ippo => Vec::new(),
        };
        let states = (self.state_before.as_slice(), next_state.as_slice());
        self.rollout.record(e, states, &self.log_probs);
        if self.rollout.steps >= self.settings.ppo.rollout_steps {
            self.learn(e.epoch)?;
        }
        Ok(())
    }

    fn end_epoch(&mut self) -> Vec<f64> {
        self.take_statistics()
    }
}
