//! The paper's loop (TRAINING.md) as an [`Algorithm`]: per step every alive agent acts
//! ε-greedily (or by Boltzmann sampling) on its actor's values, transitions go to its own
//! replay buffer, and once a buffer holds `warmup` transitions each agent takes one Adam step
//! on the mean TD loss `(Q(o, a) − y)²`, `y = r + γ (1 − terminated) max_a' Q⁻(o', a')` (MSE,
//! or Huber), with its gradient clipped to global L2 norm 10, and updates its target (hard
//! every 200 of its own gradient steps, or soft with τ). Independent agents update in
//! parallel; results do not depend on the thread count.

use marl_env::TrainEnv;
use mdrl::{Agent, Batch, Drone, PerAgent, Team, Transition};
use qpolicy::{ParamCount, Policy};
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
use crate::config::TrainConfig;
use crate::loss::{td_loss, td_targets};
use crate::optim::{Names, Optimiser, grad_norm, grad_norms4};

/// What [`Qmdrl`] takes from the `[train]` section.
pub type QmdrlSettings = TrainConfig;

/// How the paper's loop names its values in non-finite errors.
const NAMES: Names = Names {
    loss: "TD loss",
    norm: "gradient norm",
    parameter: "parameter",
};

/// The statistics of [`Qmdrl`]: mean TD loss and mean gradient norm (before clipping) over
/// the epoch's gradient steps (NaN when none), and the epoch's ε.
const STATISTICS: [Statistic; 3] = [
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
];

/// One agent's checkpointed state; [`Qmdrl`]'s checkpoint state is a postcard `Vec` of these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AgentState {
    /// Actor parameters.
    pub actor: Vec<f64>,
    /// Target parameters.
    pub target: Vec<f64>,
    /// Gradient steps taken.
    pub grad_steps: u64,
    /// Adam state.
    pub adam: crate::optim::Adam,
    /// The agent's drones: ids, replay buffers, exploration and replay generators.
    pub drones: Vec<Drone>,
    /// The actor's and the target's own generators (finite-shot sampling), when they have one.
    pub rngs: Option<(ChaCha8Rng, ChaCha8Rng)>,
}

#[derive(Serialize)]
struct AgentStateRef<'a> {
    actor: &'a [f64],
    target: &'a [f64],
    grad_steps: u64,
    adam: &'a crate::optim::Adam,
    drones: &'a [Drone],
    rngs: Option<(ChaCha8Rng, ChaCha8Rng)>,
}

/// Per-agent working memory of the update (allocated once) and its optimiser.
struct Work {
    opt: Optimiser,
    batch: Batch,
    q: Vec<f64>,
    next_q: Vec<f64>,
    y: Vec<f64>,
    dq: Vec<f64>,
    /// The TD loss of a gradient loaded into `opt` whose step is still to be taken.
    pending: Option<f64>,
    loss_sum: f64,
    norm_sum: f64,
    updates: u64,
}

impl Work {
    fn new(opt: Optimiser) -> Self {
        Self {
            opt,
            batch: Batch::default(),
            q: Vec::new(),
            next_q: Vec::new(),
            y: Vec::new(),
            dq: Vec::new(),
            pending: None,
            loss_sum: 0.0,
            norm_sum: 0.0,
            updates: 0,
        }
    }
}

/// Agent `i`'s update at epoch `epoch`: what the errors it returns name.
#[derive(Clone, Copy)]
struct At {
    epoch: usize,
    agent: usize,
}

/// The first half of a gradient step: samples the minibatch, computes the TD loss and loads
/// its gradient into the optimiser, leaving the loss in `w.pending` (nothing when no drone is
/// past warmup).
fn compute_gradient<P: Policy>(
    agent: &mut Agent<P>,
    w: &mut Work,
    tc: &TrainConfig,
    at: At,
) -> Result<(), TrainError> {
    w.pending = None;
    if agent.sample_ready(tc.batch_size, tc.warmup, &mut w.batch)? == 0 {
        return Ok(());
    }
    let rows = w.batch.len();
    let a = agent.actor.action_count();
    w.next_q.resize(rows * a, 0.0);
    w.q.resize(rows * a, 0.0);
    w.dq.resize(rows * a, 0.0);
    w.y.resize(rows, 0.0);
    let b = &w.batch;
    agent.target.forward(&b.next_obs, rows, &mut w.next_q)?;
    td_targets(&b.rewards, &b.terminated, &w.next_q, a, tc.gamma, &mut w.y);
    agent.actor.forward(&b.obs, rows, &mut w.q)?;
    let loss = td_loss(tc.loss, &w.q, &b.actions, &w.y, a, &mut w.dq);
    if !loss.is_finite() {
        return Err(NAMES.loss_error(loss, at.epoch, at.agent));
    }
    agent.actor.zero_grad();
    agent.actor.backward(&w.dq)?;
    w.opt.load_gradient(agent.actor.grads());
    w.pending = Some(loss);
    Ok(())
}

/// The second half: the optimiser step on the loaded gradient (of global norm `norm`, clipped
/// to `max_grad_norm`), the target update and the epoch sums.
fn apply_gradient<P: Policy>(
    agent: &mut Agent<P>,
    w: &mut Work,
    tc: &TrainConfig,
    norm: f64,
    at: At,
) -> Result<(), TrainError> {
    let Some(loss) = w.pending.take() else {
        return Ok(());
    };
    w.opt
        .step_with_norm(agent.actor.params_mut(), norm, Some(tc.max_grad_norm))
        .map_err(|e| e.at(&NAMES, at.epoch, at.agent))?;
    agent.grad_steps += 1;
    tc.target_update.apply(
        agent.grad_steps,
        agent.actor.params(),
        agent.target.params_mut(),
    );
    w.loss_sum += loss;
    w.norm_sum += norm;
    w.updates += 1;
    Ok(())
}

/// One agent's whole gradient step: [`compute_gradient`], the norm, [`apply_gradient`].
fn update_one<P: Policy>(
    agent: &mut Agent<P>,
    w: &mut Work,
    tc: &TrainConfig,
    at: At,
) -> Result<(), TrainError> {
    compute_gradient(agent, w, tc, at)?;
    let norm = grad_norm(w.opt.gradient());
    apply_gradient(agent, w, tc, norm, at)
}

/// The gradient norms of the works with a pending step, four at a time: a norm is one chain
/// of dependent additions (its order fixed by [`grad_norm`]), so four chains side by side take
/// the time of one.
fn pending_norms(works: &[Work], norms: &mut Vec<f64>) {
    norms.clear();
    norms.resize(works.len(), f64::NAN);
    let grads = |i: usize| works[i].opt.gradient();
    let mut group = [0usize; 4];
    let mut k = 0;
    for i in (0..works.len()).filter(|&i| works[i].pending.is_some()) {
        group[k] = i;
        k += 1;
        if k == group.len() {
            let len = grads(group[0]).len();
            if group.iter().all(|&i| grads(i).len() == len) {
                let n = grad_norms4(group.map(grads));
                for (&i, n) in group.iter().zip(n) {
                    norms[i] = n;
                }
            } else {
                for &i in &group {
                    norms[i] = grad_norm(grads(i));
                }
            }
            k = 0;
        }
    }
    for &i in &group[..k] {
        norms[i] = grad_norm(grads(i));
    }
}

/// The learning side of a run.
struct Learner<P> {
    team: Team<P>,
    works: Vec<Work>,
    /// Scratch of the update: the agents' gradient norms.
    norms: Vec<f64>,
}

impl<P: Policy + Send> Learner<P> {
    /// One gradient step of every agent with a drone past warmup. In parallel, each agent's
    /// whole step is one task; serially, every gradient, then their norms side by side
    /// ([`pending_norms`]), then every optimiser step — the same per-agent arithmetic.
    fn update(
        &mut self,
        tc: &TrainConfig,
        threads: &Threads,
        epoch: usize,
    ) -> Result<(), TrainError> {
        let at = |agent| At { epoch, agent };
        if threads.is_parallel(self.works.len()) {
            return threads.try_each(&mut self.pairs(), |i, (a, w)| update_one(a, w, tc, at(i)));
        }
        for (i, (a, w)) in self.pairs().into_iter().enumerate() {
            compute_gradient(a, w, tc, at(i))?;
        }
        pending_norms(&self.works, &mut self.norms);
        let norms = &self.norms;
        let agents = self.team.agents.iter_mut().zip(&mut self.works);
        for (i, ((a, w), &norm)) in agents.zip(norms).enumerate() {
            apply_gradient(a, w, tc, norm, at(i))?;
        }
        Ok(())
    }

    /// Every agent with its work, for [`Threads`].
    fn pairs(&mut self) -> Vec<(&mut Agent<P>, &mut Work)> {
        self.team.agents.iter_mut().zip(&mut self.works).collect()
    }

    fn take_epoch_means(&mut self) -> (f64, f64) {
        let (mut l, mut g, mut n) = (0.0, 0.0, 0u64);
        for w in &mut self.works {
            l += w.loss_sum;
            g += w.norm_sum;
            n += w.updates;
            w.loss_sum = 0.0;
            w.norm_sum = 0.0;
            w.updates = 0;
        }
        if n == 0 {
            (f64::NAN, f64::NAN)
        } else {
            (l / n as f64, g / n as f64)
        }
    }
}

/// The paper's independent Q-learners over any [`Policy`] `P`.
pub struct Qmdrl<P> {
    tc: TrainConfig,
    learner: Learner<P>,
    threads: Threads,
    epsilon: f64,
    alive: Vec<bool>,
}

impl<P: Policy + Clone + Send> Qmdrl<P> {
    /// A team for `n_agents` agents (drones), each actor made by `make_policy` from its
    /// initialisation stream ([`PerAgent::Init`]: TRAINING.md's `100 + i` of `seed`);
    /// learning rates come from the policies.
    pub fn new(
        tc: &TrainConfig,
        n_agents: usize,
        seed: u64,
        threads: Threads,
        make_policy: impl FnMut(&mut ChaCha8Rng) -> Result<P, TrainError>,
    ) -> Result<Self, TrainError> {
        let mut team = Team::new(
            n_agents,
            tc.parameter_sharing,
            tc.buffer_capacity,
            seed,
            make_policy,
        )?;
        // policies that sample (finite shots) draw from streams of their own, per agent and
        // network (the stream table's Shots / TargetShots)
        for (i, a) in team.agents.iter_mut().enumerate() {
            seed_shots(&mut a.actor, seed, PerAgent::Shots.stream(i));
            seed_shots(&mut a.target, seed, PerAgent::TargetShots.stream(i));
        }
        let works = team
            .agents
            .iter()
            .map(|a| {
                let n = a.actor.params().len();
                Work::new(Optimiser::new(n, a.actor.learning_rate(), tc.adam))
            })
            .collect();
        Ok(Self {
            tc: tc.clone(),
            learner: Learner {
                team,
                works,
                norms: Vec::new(),
            },
            threads,
            epsilon: 0.0,
            alive: vec![true; n_agents],
        })
    }

    /// The agents (actors, targets, buffers).
    pub fn team(&self) -> &Team<P> {
        &self.learner.team
    }

    fn store(&mut self, e: &Experience<'_, impl Sized>, d: usize) -> Result<(), TrainError> {
        let step = e.step;
        for i in 0..e.actions.len() {
            let yields = e.alive_before[i] && (e.store_terminal || !step.terminated[i]);
            if yields {
                self.learner.team.store(
                    i,
                    &Transition {
                        obs: &e.obs[i * d..(i + 1) * d],
                        action: e.actions[i],
                        reward: step.rewards[i],
                        next_obs: &step.observations[i * d..(i + 1) * d],
                        terminated: step.terminated[i],
                        truncated: step.truncated[i],
                    },
                )?;
            }
        }
        Ok(())
    }
}

impl<E: TrainEnv, P: Policy + Clone + Send> Algorithm<E> for Qmdrl<P> {
    fn name(&self) -> &str {
        "qmdrl"
    }

    fn statistics(&self) -> &'static [Statistic] {
        &STATISTICS
    }

    fn deterministic_evaluation(&self) -> bool {
        // greedy actions: the arg-max of the values, no randomness
        true
    }

    fn param_counts(&self) -> Vec<(String, ParamCount)> {
        vec![(
            "actor".into(),
            self.learner.team.agents[0].actor.param_count(),
        )]
    }

    fn networks(&self) -> usize {
        self.learner.team.agents.len()
    }

    fn begin_episode(&mut self, _env: &E, start: EpisodeStart) {
        if let EpisodeStart::Training { epoch, epochs } = start {
            self.epsilon = self.tc.exploration.epsilon(epoch, epochs);
        }
    }

    /// One action per agent (ε-greedy when training, greedy when evaluating), and the
    /// decisions when asked for.
    fn act(
        &mut self,
        env: &E,
        obs: &[f64],
        mode: Mode,
        actions: &mut Vec<usize>,
        decisions: Option<&mut Vec<Decision>>,
    ) -> Result<(), TrainError> {
        actions.resize(env.n_agents(), 0);
        self.alive.clear();
        self.alive.extend_from_slice(env.alive());
        let explore = match mode {
            Mode::Train => Some((&self.tc.exploration, self.epsilon)),
            Mode::Evaluate => None,
        };
        self.learner
            .team
            .act(obs, &self.alive, explore, actions, decisions)?;
        Ok(())
    }

    fn decision_values(&self) -> Option<ValueKind> {
        Some(ValueKind::QValues)
    }

    fn observe(&mut self, env: &E, e: &Experience<'_, E::Info>) -> Result<(), TrainError> {
        self.store(e, env.observation_dim())?;
        if e.steps_total.is_multiple_of(self.tc.train_every as u64) {
            self.learner.update(&self.tc, &self.threads, e.epoch)?;
        }
        Ok(())
    }

    fn end_epoch(&mut self) -> Vec<f64> {
        let (loss, grad) = self.learner.take_epoch_means();
        vec![loss, self.epsilon, grad]
    }
}

impl<E: TrainEnv, P: Policy + Clone + Send> Persistence<E> for Qmdrl<P> {
    fn learns(&self) -> bool {
        true
    }

    fn save(&self, out: &mut Vec<u8>) -> Result<(), TrainError> {
        let l = &self.learner;
        let agents: Vec<AgentStateRef<'_>> = l
            .team
            .agents
            .iter()
            .zip(&l.works)
            .map(|(a, w)| AgentStateRef {
                actor: a.actor.params(),
                target: a.target.params(),
                grad_steps: a.grad_steps,
                adam: &w.opt.adam,
                drones: &a.drones,
                rngs: a.actor.rng_state().zip(a.target.rng_state()),
            })
            .collect();
        encode_into(&agents, out)
    }

    fn load(&mut self, bytes: &[u8], env: &E) -> Result<(), TrainError> {
        let states: Vec<AgentState> = decode(bytes)?;
        let l = &mut self.learner;
        check_count("agents", states.len(), l.team.agents.len())?;
        for ((agent, work), s) in l.team.agents.iter_mut().zip(&mut l.works).zip(states) {
            restore_params(&mut agent.actor, &s.actor)?;
            restore_params(&mut agent.target, &s.target)?;
            work.opt.restore(s.adam)?;
            let (actor_shots, target_shots) = s.rngs.unzip();
            restore_shots(&mut agent.actor, actor_shots)?;
            restore_shots(&mut agent.target, target_shots)?;
            agent.grad_steps = s.grad_steps;
            agent.drones = s.drones;
        }
        l.team
            .check(
                env.n_agents(),
                env.observation_dim(),
                env.action_count(),
                self.tc.buffer_capacity,
            )
            .map_err(CheckpointError::from)?;
        Ok(())
    }

    fn save_policy(&self) -> Result<Vec<u8>, TrainError> {
        let actors: Vec<&[f64]> = self
            .learner
            .team
            .agents
            .iter()
            .map(|a| a.actor.params())
            .collect();
        encode(&actors)
    }

    fn load_policy(&mut self, bytes: &[u8]) -> Result<(), TrainError> {
        let actors: Vec<Vec<f64>> = decode(bytes)?;
        let agents = self.learner.team.agents.iter_mut().map(|a| &mut a.actor);
        Ok(restore_all_params(agents, &actors, "agents")?)
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::Loss;
    use crate::optim::{AdamConfig, TargetUpdate};
    use mdrl::LinearQ;

    /// One gradient step of agent 0 at epoch 0.
    fn step<P: Policy>(
        agent: &mut Agent<P>,
        w: &mut Work,
        tc: &TrainConfig,
    ) -> Result<(), TrainError> {
        update_one(agent, w, tc, At { epoch: 0, agent: 0 })
    }

    /// A team of LinearQ agents (D = 2, A = 3) whose drones each hold one transition.
    fn setup(sharing: bool, reward: f64, terminated: bool) -> (Team<LinearQ>, Vec<Work>) {
        let mut team = Team::new(2, sharing, 10, 5, |rng| {
            Ok::<_, mdrl::MdrlError>(LinearQ::random(2, 3, rng))
        })
        .expect("team");
        for id in 0..2 {
            team.store(
                id,
                &Transition {
                    obs: &[0.5, -1.0],
                    action: 1,
                    reward,
                    next_obs: &[1.0, 0.25],
                    terminated,
                    truncated: false,
                },
            )
            .expect("store");
        }
        let works = team
            .agents
            .iter()
            .map(|a| {
                Work::new(Optimiser::new(
                    a.actor.params().len(),
                    0.1,
                    AdamConfig::default(),
                ))
            })
            .collect();
        (team, works)
    }

    fn tc(loss: Loss, target: TargetUpdate) -> TrainConfig {
        TrainConfig {
            batch_size: 1,
            warmup: 1,
            loss,
            target_update: target,
            max_grad_norm: f64::INFINITY,
            ..TrainConfig::default()
        }
    }

    fn q(p: &mut LinearQ, o: &[f64]) -> Vec<f64> {
        let mut v = vec![0.0; 3];
        p.forward(o, 1, &mut v).expect("fwd");
        v
    }

    /// One update by hand: y = r + γ max Q⁻(o'), e = Q(o, 1) − y; for LinearQ the bias
    /// gradient of action 1 is dℓ/de (batch 1) and Adam's first step is −lr·sign(g).
    fn check_update(loss: Loss, reward: f64, terminated: bool) {
        let (mut team, mut works) = setup(false, reward, terminated);
        let cfg = tc(loss, TargetUpdate::Hard { every: 1000 });
        let agent = &mut team.agents[0];
        let before = agent.actor.params().to_vec();
        let next = q(&mut agent.target, &[1.0, 0.25]);
        let max = next.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let y = reward + if terminated { 0.0 } else { cfg.gamma * max };
        let e = q(&mut agent.actor, &[0.5, -1.0])[1] - y;
        let (_, slope) = loss.value_and_slope(e);
        step(agent, &mut works[0], &cfg).expect("update");
        assert_eq!(works[0].updates, 1);
        let (l, _) = loss.value_and_slope(e);
        assert!((works[0].loss_sum - l).abs() < 1e-12, "{loss:?}");
        // gradient: W row 1 gets slope·o, bias 1 gets slope; norm = |slope|·sqrt(1 + |o|²)
        let norm = slope.abs() * (1.0f64 + 0.25 + 1.0).sqrt();
        assert!(
            (works[0].norm_sum - norm).abs() < 1e-12,
            "{loss:?}: {} vs {norm}",
            works[0].norm_sum
        );
        let after = agent.actor.params();
        // bias of action 1 is parameter A·D + 1 = 7; W[1][0] is index 2, W[1][1] index 3
        for (i, g) in [(7usize, slope), (2, slope * 0.5), (3, -slope)] {
            let want = before[i] - 0.1 * g.signum();
            assert!(
                (after[i] - want).abs() < 1e-6,
                "{loss:?} param {i}: {} vs {want}",
                after[i]
            );
        }
        for i in [0usize, 1, 4, 5, 6, 8] {
            assert_eq!(after[i], before[i], "untouched parameter {i}");
        }
    }

    #[test]
    fn td_update_matches_hand_computation() {
        check_update(Loss::Mse, 0.7, false);
        check_update(Loss::Mse, 0.7, true);
        check_update(Loss::Mse, -3.0, false);
    }

    #[test]
    fn huber_bounds_the_slope_by_delta() {
        // a TD error of about −50: MSE slope −100, Huber slope −δ
        check_update(Loss::Huber { delta: 1.0 }, 50.0, true);
        let (mut team, mut works) = setup(false, 50.0, true);
        step(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Huber { delta: 0.5 }, TargetUpdate::Hard { every: 9 }),
        )
        .expect("u");
        // |slope| = δ = 0.5, norm = 0.5·sqrt(2.25)
        assert!((works[0].norm_sum - 0.5 * 1.5).abs() < 1e-12);
    }

    #[test]
    fn soft_target_mixes_and_hard_target_copies() {
        let (mut team, mut works) = setup(false, 1.0, false);
        let old_target = team.agents[0].target.params().to_vec();
        step(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Mse, TargetUpdate::Soft { tau: 0.25 }),
        )
        .expect("u");
        let a = &team.agents[0];
        for ((t, o), p) in a
            .target
            .params()
            .iter()
            .zip(&old_target)
            .zip(a.actor.params())
        {
            assert!((t - (0.25 * p + 0.75 * o)).abs() < 1e-15);
        }
        let (mut team, mut works) = setup(false, 1.0, false);
        let cfg = tc(Loss::Mse, TargetUpdate::Hard { every: 2 });
        let t0 = team.agents[0].target.params().to_vec();
        step(&mut team.agents[0], &mut works[0], &cfg).expect("u");
        assert_eq!(team.agents[0].target.params(), &t0[..], "not yet");
        step(&mut team.agents[0], &mut works[0], &cfg).expect("u");
        assert_eq!(
            team.agents[0].target.params(),
            team.agents[0].actor.params(),
            "copied at step 2"
        );
    }

    #[test]
    fn sharing_updates_one_network_on_every_drones_batch() {
        let (mut team, mut works) = setup(true, 1.0, false);
        assert_eq!(team.agents.len(), 1);
        step(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Mse, TargetUpdate::Hard { every: 9 }),
        )
        .expect("u");
        // one batch row from each of the two drones
        assert_eq!(works[0].batch.len(), 2);
        assert_eq!(team.agents[0].grad_steps, 1);
        let (mut team, mut works) = setup(false, 1.0, false);
        step(
            &mut team.agents[1],
            &mut works[1],
            &tc(Loss::Mse, TargetUpdate::Hard { every: 9 }),
        )
        .expect("u");
        assert_eq!(works[1].batch.len(), 1);
        assert_eq!(team.agents[0].grad_steps, 0, "other agents untouched");
    }

    #[test]
    fn nan_reward_is_caught_as_a_non_finite_loss() {
        let (mut team, mut works) = setup(false, f64::NAN, false);
        let r = step(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Mse, TargetUpdate::Hard { every: 9 }),
        );
        assert!(
            matches!(r, Err(TrainError::NonFinite { what: "TD loss", value, .. }) if value.is_nan()),
            "{r:?}"
        );
        assert_eq!(team.agents[0].grad_steps, 0);
    }
}
