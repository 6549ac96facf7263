//! QMACN's episode and losses (QMACN.md): the rollout the update sees, the team reward, the
//! critic's TD errors and loss, the actors' policy-gradient loss with its entropy bonus —
//! each a function of its inputs, so the gradient tests can call them directly.

use qpolicy::{Policy, PolicyError};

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
    pub(super) fn clear(&mut self) {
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

    pub(super) fn clear(&mut self, n_agents: usize) {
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
    pub(super) d_values: Vec<f64>,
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
        let h = entropy_of(&w.probs, &w.log_probs);
        let (delta, act) = (deltas[steps.steps[j]], steps.actions[j]);
        loss += -delta * w.log_probs[act] - entropy_coef * h;
        entropy += h;
        // ∂/∂z_k of −δ log π_a − c_H H, with z = β f: −δ(1[k=a] − π_k) + c_H π_k (log π_k + H)
        let g = LogitGrad {
            action: act,
            d_log_pi: -delta,
            entropy_coef,
            entropy: h,
            scale: (beta, n),
        };
        g.write(&w.probs, &w.log_probs, &mut w.d_values[j * a..(j + 1) * a]);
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

/// The gradient of one row's `g · log π(a) − c_H H(π)` with respect to the logits `z`
/// (`π = softmax(z)`), scaled: `∂/∂z_k = m · (g (1[k=a] − π_k) + c_H π_k (log π_k + H)) / r`
/// for `scale = (m, r)` — QMACN's `(β, T)` and PPO's `(1, rows)`.
pub(crate) struct LogitGrad {
    /// The action `a` taken.
    pub action: usize,
    /// `g`, the loss's slope in `log π(a)`.
    pub d_log_pi: f64,
    /// `c_H`.
    pub entropy_coef: f64,
    /// `H(π)`.
    pub entropy: f64,
    /// `(m, r)`.
    pub scale: (f64, f64),
}

impl LogitGrad {
    /// Write the row's gradient into `d` from `π` and `log π`.
    pub fn write(&self, probs: &[f64], log_probs: &[f64], d: &mut [f64]) {
        let (m, r) = self.scale;
        let (c, h) = (self.entropy_coef, self.entropy);
        let terms = probs.iter().zip(log_probs);
        for (k, (dk, (&p, &l))) in d.iter_mut().zip(terms).enumerate() {
            let onehot = if k == self.action { 1.0 } else { 0.0 };
            *dk = m * (self.d_log_pi * (onehot - p) + c * p * (l + h)) / r;
        }
    }
}

/// `H(π) = −Σ_k π_k log π_k` of `probs` and their logarithms.
pub(crate) fn entropy_of(probs: &[f64], log_probs: &[f64]) -> f64 {
    -probs.iter().zip(log_probs).map(|(p, l)| p * l).sum::<f64>()
}

/// Stable `π = softmax(z)` and `log π` (libm's `exp` and `log`).
pub(crate) fn log_softmax(z: &[f64], probs: &mut [f64], log_probs: &mut [f64]) {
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
