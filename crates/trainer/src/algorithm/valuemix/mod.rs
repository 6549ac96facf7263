//! VDN and QMIX (MARL.md) as one [`Algorithm`]: per-agent Q-networks of any
//! [`Policy`] acting ε-greedily (`[train] exploration`, per epoch as the paper's loop) on
//! their own observations, trained together on the **team reward** ([`team_reward`]: the
//! mean reward of the agents that acted) through `Q_tot`, the sum of the agents' values
//! (VDN) or QMIX's monotonic mixing network on `state()` ([`Mixer`]).
//!
//! Every step stores one joint transition in one replay buffer ([`JointReplay`], capacity
//! `train.buffer_capacity`, sampled from stream [`mdrl::streams::JOINT_REPLAY`]); every
//! `train_every` steps, once it holds `train.warmup` transitions, one update on a minibatch
//! of `train.batch_size` team transitions:
//!
//! ```text
//! y = r + γ (1 − done) Q⁻_tot(max_a Q⁻_i(o'_i, a) for i alive after, s')
//! L = mean ℓ(Q_tot(Q_i(o_i, a_i) for i that acted, s) − y)      (ℓ: train.loss)
//! ```
//!
//! An agent that did not act (a failed drone) or is not alive after the step enters its
//! mixer with `Q_i = 0` and gets no gradient; `done` is "every agent terminated" (a time
//! limit bootstraps). Each network (every agent network, and the mixer as one flat vector)
//! takes one Adam step with its gradient clipped to global norm `train.max_grad_norm`; the
//! targets (agents and mixer) follow `train.target_update`, counted in team updates.
//! Agent networks evaluate and learn in parallel; results do not depend on the thread count.
//!
//! Files: `replay.rs` (the joint buffer), `mixer.rs` (sum and hypernetwork mixer), `nets.rs`
//! (the agents' networks, one-hot parameter sharing), `state.rs` (checkpoints), this one.

use marl_env::TrainEnv;
use mdrl::{Exploration, PerAgent, stream_rng, streams};
use qpolicy::{ParamCount, Policy, greedy_action};
use rand_chacha::ChaCha8Rng;

use super::{Algorithm, Decision, EpisodeStart, Experience, Mode, Statistic, Threads, ValueKind};
use crate::TrainError;
use crate::config::{AlgorithmKind, QmixConfig, TrainConfig, VdnConfig};
use crate::loss::td_loss;
use crate::optim::{Names, Optimiser, grad_norm};

mod mixer;
mod nets;
mod replay;
mod state;
#[cfg(test)]
pub(crate) mod tests;

pub use mixer::{Hypernet, Mixer};
pub use nets::AgentNet;
pub(crate) use nets::push_input;
pub use replay::{JointBatch, JointReplay, JointTransition, Shape};
pub use state::ValueMixState;

/// How the mixer's values are named in non-finite errors (agent 0).
const MIXER: Names = Names {
    loss: "TD loss",
    norm: "mixer gradient norm",
    parameter: "mixer parameter",
};

/// The statistics of VDN: means over the epoch's updates (NaN when none) of the TD loss, the
/// agent networks' gradient norms (before clipping) and `Q_tot` of the minibatch; the epoch's ε.
const VDN_STATISTICS: [Statistic; 4] = [
    Statistic {
        name: "td_loss",
        tag: "losses/td",
    },
    Statistic {
        name: "epsilon",
        tag: "charts/epsilon",
    },
    Statistic {
        name: "grad_norm",
        tag: "losses/grad_norm",
    },
    Statistic {
        name: "q_tot",
        tag: "charts/q_tot",
    },
];

/// QMIX's: VDN's and the mixer's gradient norm.
const QMIX_STATISTICS: [Statistic; 5] = [
    VDN_STATISTICS[0],
    VDN_STATISTICS[1],
    VDN_STATISTICS[2],
    VDN_STATISTICS[3],
    Statistic {
        name: "mixer_grad_norm",
        tag: "losses/mixer_grad_norm",
    },
];

/// Which learner and its section.
#[derive(Debug, Clone, PartialEq)]
pub enum ValueMixKind {
    /// VDN with `[vdn]`.
    Vdn(VdnConfig),
    /// QMIX with `[qmix]`.
    Qmix(QmixConfig),
}

impl ValueMixKind {
    fn double_q(&self) -> bool {
        match self {
            ValueMixKind::Vdn(c) => c.double_q,
            ValueMixKind::Qmix(c) => c.double_q,
        }
    }

    /// The `train.algorithm` it is.
    pub fn algorithm(&self) -> AlgorithmKind {
        match self {
            ValueMixKind::Vdn(_) => AlgorithmKind::Vdn,
            ValueMixKind::Qmix(_) => AlgorithmKind::Qmix,
        }
    }
}

/// What a value-decomposition learner is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct ValueMixSettings {
    /// The `[train]` section (its `share_parameters` picks one shared network).
    pub train: TrainConfig,
    /// VDN or QMIX.
    pub kind: ValueMixKind,
}

/// The environment's sizes a learner is built for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dims {
    /// Agents.
    pub agents: usize,
    /// Observation dimension of one agent.
    pub obs_dim: usize,
    /// Dimension of `state()`.
    pub state_dim: usize,
}

/// The running sums of an epoch's statistics.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    loss: f64,
    norm: f64,
    q_tot: f64,
    mixer_norm: f64,
    updates: u64,
}

/// The team reward of a step: the mean reward of the agents that acted in it (alive before
/// it, and not terminated by it when the environment says a terminating agent's action never
/// took effect — for the drone environment, the drones alive after it, as QMACN's); 0 when
/// none did.
pub fn team_reward(rewards: &[f64], acted: &[bool]) -> f64 {
    let (sum, n) = rewards
        .iter()
        .zip(acted)
        .filter(|(_, a)| **a)
        .fold((0.0, 0usize), |(s, n), (r, _)| (s + r, n + 1));
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// VDN or QMIX over any [`Policy`] `P`.
pub struct ValueMix<P> {
    settings: ValueMixSettings,
    shape: Shape,
    nets: Vec<AgentNet<P>>,
    mixer: Mixer,
    target_mixer: Mixer,
    /// The mixer's optimiser and flat parameter / gradient buffers (QMIX only).
    mixer_opt: Option<Optimiser>,
    flat: (Vec<f64>, Vec<f64>),
    replay: JointReplay,
    /// Exploration stream of every agent ([`PerAgent::Explore`]).
    explore: Vec<ChaCha8Rng>,
    updates: u64,
    threads: Threads,
    epsilon: f64,
    /// `state()` before the step being played (taken when acting in training).
    state_before: Vec<f64>,
    scratch: Scratch,
    sums: Sums,
}

/// Working memory of acting and of the team update.
#[derive(Debug, Default)]
struct Scratch {
    values: Vec<f64>,
    probs: Vec<f64>,
    batch: JointBatch,
    q: Vec<f64>,
    next_q: Vec<f64>,
    tot: Vec<f64>,
    next_tot: Vec<f64>,
    y: Vec<f64>,
    d_tot: Vec<f64>,
    d_q: Vec<f64>,
}

impl<P: Policy + Clone + Send> ValueMix<P> {
    /// A learner for `dims`: agent networks made by `make_policy(input_dim, rng)` from
    /// agent `i`'s initialisation stream ([`PerAgent::Init`]; the shared network agent 0's,
    /// its input the observation and the agent's one-hot), QMIX's mixer from
    /// [`streams::MIXER_INIT`]; the targets start as copies.
    pub fn new(
        settings: ValueMixSettings,
        dims: Dims,
        seed: u64,
        threads: Threads,
        mut make_policy: impl FnMut(usize, &mut ChaCha8Rng) -> Result<P, TrainError>,
    ) -> Result<Self, TrainError> {
        let n = dims.agents;
        if n == 0 {
            return Err(mdrl::MdrlError::NoDrones.into());
        }
        streams::check_agent_count(n)?;
        let tc = &settings.train;
        let nets = if tc.share_parameters {
            let net = make_policy(dims.obs_dim + n, &mut PerAgent::Init.rng(seed, 0))?;
            vec![AgentNet::new(net, (0..n).collect(), Some(n), tc.adam)]
        } else {
            let mut nets = Vec::with_capacity(n);
            for i in 0..n {
                let net = make_policy(dims.obs_dim, &mut PerAgent::Init.rng(seed, i))?;
                nets.push(AgentNet::new(net, vec![i], None, tc.adam));
            }
            nets
        };
        let mut nets = nets;
        for (k, net) in nets.iter_mut().enumerate() {
            super::seed_shots(&mut net.net, seed, PerAgent::Shots.stream(k));
            super::seed_shots(&mut net.target, seed, PerAgent::TargetShots.stream(k));
        }
        let (mixer, mixer_opt) = match &settings.kind {
            ValueMixKind::Vdn(_) => (Mixer::Sum, None),
            ValueMixKind::Qmix(c) => {
                let mut rng = stream_rng(seed, streams::MIXER_INIT);
                let h = Hypernet::new(c, n, dims.state_dim, &mut rng)?;
                let opt = Optimiser::new(h.param_len(), c.learning_rate, tc.adam);
                (Mixer::Monotonic(Box::new(h)), Some(opt))
            }
        };
        let shape = Shape {
            agents: n,
            obs_dim: dims.obs_dim,
            state_dim: dims.state_dim,
        };
        let replay = JointReplay::new(
            shape,
            tc.buffer_capacity,
            stream_rng(seed, streams::JOINT_REPLAY),
        );
        Ok(Self {
            shape,
            nets,
            target_mixer: mixer.clone(),
            mixer,
            mixer_opt,
            flat: Default::default(),
            replay,
            explore: (0..n).map(|i| PerAgent::Explore.rng(seed, i)).collect(),
            updates: 0,
            threads,
            epsilon: 0.0,
            state_before: Vec::new(),
            scratch: Scratch::default(),
            sums: Sums::default(),
            settings,
        })
    }

    /// The agent networks.
    pub fn nets(&self) -> &[AgentNet<P>] {
        &self.nets
    }

    /// The mixer.
    pub fn mixer(&self) -> &Mixer {
        &self.mixer
    }

    /// The joint replay buffer.
    pub fn replay(&self) -> &JointReplay {
        &self.replay
    }

    /// Greedy `Q_tot` of the team observation `obs` in state `state` for the joint action
    /// `actions` (every agent acting), by the online networks: what a test reads the learnt
    /// values with.
    pub fn q_tot(
        &mut self,
        obs: &[f64],
        state: &[f64],
        actions: &[usize],
    ) -> Result<f64, TrainError> {
        let n = self.shape.agents;
        let mut q = vec![0.0; n];
        for net in &mut self.nets {
            let a = net.net.action_count();
            net.act_values(obs, self.shape, &mut self.scratch.values)?;
            for (m, &i) in net.members.iter().enumerate() {
                q[i] = self.scratch.values[m * a + actions[i]];
            }
        }
        let mut out = [0.0];
        self.mixer.forward(&q, state, 1, &mut out)?;
        Ok(out[0])
    }

    /// Store the step of `e` (state before it: taken when acting) as a joint transition.
    fn store<I>(&mut self, next_state: &[f64], e: &Experience<'_, I>) {
        let step = e.step;
        let acted: Vec<bool> = (0..e.actions.len())
            .map(|i| e.alive_before[i] && (e.store_terminal || !step.terminated[i]))
            .collect();
        if !acted.iter().any(|&a| a) {
            return;
        }
        let alive_next: Vec<bool> = (0..e.actions.len())
            .map(|i| e.alive_before[i] && !step.terminated[i])
            .collect();
        self.replay.push(&JointTransition {
            obs: e.obs,
            state: &self.state_before,
            actions: e.actions,
            reward: team_reward(&step.rewards, &acted),
            next_obs: &step.observations,
            next_state,
            acted: &acted,
            alive_next: &alive_next,
            done: step.terminated.iter().all(|&t| t),
        });
    }

    /// One team update on a minibatch (see the module documentation).
    fn update(&mut self, epoch: usize) -> Result<(), TrainError> {
        let tc = &self.settings.train;
        let double_q = self.settings.kind.double_q();
        let (shape, n) = (self.shape, self.shape.agents);
        let s = &mut self.scratch;
        self.replay.sample(tc.batch_size, &mut s.batch);
        let batch = &s.batch;
        let rows = batch.rows;
        self.threads.try_each(&mut self.nets, |_, net| {
            net.evaluate(batch, shape, double_q)
        })?;
        for v in [&mut s.q, &mut s.next_q, &mut s.d_q] {
            v.clear();
            v.resize(rows * n, 0.0);
        }
        for net in &self.nets {
            net.scatter(batch, n, &mut s.q, &mut s.next_q);
        }
        for v in [&mut s.tot, &mut s.next_tot, &mut s.y, &mut s.d_tot] {
            v.resize(rows, 0.0);
        }
        self.target_mixer
            .forward(&s.next_q, &batch.next_states, rows, &mut s.next_tot)?;
        for b in 0..rows {
            let bootstrap = if batch.done[b] { 0.0 } else { s.next_tot[b] };
            s.y[b] = tc.gamma.mul_add(bootstrap, batch.rewards[b]);
        }
        self.mixer.forward(&s.q, &batch.states, rows, &mut s.tot)?;
        let zeros = vec![0usize; rows];
        let loss = td_loss(tc.loss, &s.tot, &zeros, &s.y, 1, &mut s.d_tot);
        if !loss.is_finite() {
            return Err(MIXER.loss_error(loss, epoch, 0));
        }
        if let Some(h) = self.mixer.hypernet_mut() {
            h.zero_grad();
        }
        self.mixer.backward(&s.d_tot, &mut s.d_q)?;
        for (d, &acted) in s.d_q.iter_mut().zip(&batch.acted) {
            if !acted {
                *d = 0.0;
            }
        }
        self.updates += 1;
        let (d_q, max_norm) = (&s.d_q, tc.max_grad_norm);
        self.threads.try_each(&mut self.nets, |_, net| {
            net.learn(batch, d_q, max_norm, (epoch, net.members[0]))
        })?;
        let steps = self.updates;
        for net in &mut self.nets {
            tc.target_update
                .apply(steps, net.net.params(), net.target.params_mut());
        }
        let norms: f64 = self.nets.iter().map(AgentNet::last_norm).sum();
        let q_tot = s.tot.iter().sum::<f64>() / rows as f64;
        let mixer_norm = self.step_mixer(epoch)?;
        self.sums.loss += loss;
        self.sums.norm += norms / self.nets.len() as f64;
        self.sums.q_tot += q_tot;
        self.sums.mixer_norm += mixer_norm;
        self.sums.updates += 1;
        Ok(())
    }

    /// QMIX's mixer step on its gradient and its target update; the norm before clipping
    /// (NaN for VDN, which has no parameters).
    fn step_mixer(&mut self, epoch: usize) -> Result<f64, TrainError> {
        let (Some(opt), Some(h)) = (&mut self.mixer_opt, self.mixer.hypernet_mut()) else {
            return Ok(f64::NAN);
        };
        let (params, grads) = &mut self.flat;
        h.grads_into(grads);
        h.params_into(params);
        opt.load_gradient(grads);
        let norm = grad_norm(opt.gradient());
        let tc = &self.settings.train;
        opt.step_with_norm(params, norm, Some(tc.max_grad_norm))
            .map_err(|e| e.at(&MIXER, epoch, 0))?;
        h.set_params(params)?;
        let target = self
            .target_mixer
            .hypernet_mut()
            .expect("the target mixer is QMIX's too");
        let mut target_params = Vec::new();
        target.params_into(&mut target_params);
        tc.target_update
            .apply(self.updates, params, &mut target_params);
        target.set_params(&target_params)?;
        Ok(norm)
    }

    /// The epoch's statistics in [`Algorithm::statistics`] order, resetting the sums.
    fn take_statistics(&mut self) -> Vec<f64> {
        let s = std::mem::take(&mut self.sums);
        let mean = |x: f64| {
            if s.updates == 0 {
                f64::NAN
            } else {
                x / s.updates as f64
            }
        };
        let mut out = vec![mean(s.loss), self.epsilon, mean(s.norm), mean(s.q_tot)];
        if matches!(self.settings.kind, ValueMixKind::Qmix(_)) {
            out.push(mean(s.mixer_norm));
        }
        out
    }
}

impl<E: TrainEnv, P: Policy + Clone + Send> Algorithm<E> for ValueMix<P> {
    fn name(&self) -> &str {
        self.settings.kind.algorithm().name()
    }

    fn statistics(&self) -> &'static [Statistic] {
        match self.settings.kind {
            ValueMixKind::Vdn(_) => &VDN_STATISTICS,
            ValueMixKind::Qmix(_) => &QMIX_STATISTICS,
        }
    }

    fn deterministic_evaluation(&self) -> bool {
        true
    }

    fn param_counts(&self) -> Vec<(String, ParamCount)> {
        let role = if self.settings.train.share_parameters {
            "actor (shared)"
        } else {
            "actor"
        };
        let mut counts = vec![(role.to_string(), self.nets[0].net.param_count())];
        if let Some(h) = self.mixer.hypernet() {
            let classical = h.param_len();
            counts.push((
                "mixer".into(),
                ParamCount {
                    quantum: 0,
                    classical,
                },
            ));
        }
        counts
    }

    fn networks(&self) -> usize {
        self.nets.len()
    }

    fn begin_episode(&mut self, _env: &E, start: EpisodeStart) {
        if let EpisodeStart::Training { epoch, epochs } = start {
            self.epsilon = self.settings.train.exploration.epsilon(epoch, epochs);
        }
    }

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
        actions.clear();
        actions.resize(env.n_agents(), 0);
        if mode == Mode::Train {
            self.state_before = env.state();
        }
        let explore: Option<&Exploration> = match mode {
            Mode::Train => Some(&self.settings.train.exploration),
            Mode::Evaluate => None,
        };
        let s = &mut self.scratch;
        let d = self.shape.obs_dim;
        for net in &mut self.nets {
            let a = net.net.action_count();
            net.act_values(obs, self.shape, &mut s.values)?;
            s.probs.resize(a, 0.0);
            let readout = net.net.last_readout();
            let k = readout.len() / net.members.len();
            for (m, &i) in net.members.iter().enumerate() {
                if !env.alive()[i] {
                    continue;
                }
                let values = &s.values[m * a..(m + 1) * a];
                actions[i] = match explore {
                    None => greedy_action(values),
                    Some(x) => x.select(values, self.epsilon, &mut self.explore[i], &mut s.probs),
                };
                if let Some(out) = decisions.as_deref_mut() {
                    let row = &obs[i * d..(i + 1) * d];
                    let z = &readout[m * k..(m + 1) * k];
                    out.push(Decision::new(i, row, values, z, actions[i]));
                }
            }
        }
        // one per alive agent in id order, whichever network each belongs to
        if let Some(out) = decisions {
            out.sort_by_key(|dec| dec.agent);
        }
        Ok(())
    }

    fn decision_values(&self) -> Option<ValueKind> {
        Some(ValueKind::QValues)
    }

    fn observe(&mut self, env: &E, e: &Experience<'_, E::Info>) -> Result<(), TrainError> {
        self.store(&env.state(), e);
        let tc = &self.settings.train;
        if e.steps_total.is_multiple_of(tc.train_every as u64)
            && self.replay.len() >= tc.warmup.max(1)
        {
            self.update(e.epoch)?;
        }
        Ok(())
    }

    fn end_epoch(&mut self) -> Vec<f64> {
        self.take_statistics()
    }
}
