//! PPO's numbers as functions of their inputs, so the tests can call them directly: GAE(λ)
//! over a value sequence, the clipped surrogate with its entropy bonus (the actor's loss) and
//! the clipped value loss (the critic's), each with its gradient with respect to the network's
//! outputs back-propagated into the network.

use qpolicy::{Policy, PolicyError};

use super::super::qmacn::{LogitGrad, entropy_of, log_softmax};
use crate::loss::Loss;

/// One value sequence's steps as GAE reads them (row `t` in time order).
#[derive(Debug, Clone, Copy)]
pub struct GaeInputs<'a> {
    /// `r_t`.
    pub rewards: &'a [f64],
    /// `V(x_t)`.
    pub values: &'a [f64],
    /// `V(x_{t+1})`, the value of the input after the step.
    pub next_values: &'a [f64],
    /// The step terminated the sequence: `V(x_{t+1})` is not bootstrapped.
    pub terminal: &'a [bool],
    /// The sequence's episode ended after the step (terminated or truncated): the advantage
    /// of row `t + 1` (another episode) does not flow back.
    pub end: &'a [bool],
}

/// GAE(λ) (Schulman et al. 2016) into `out`, by the backward recursion
///
/// ```text
/// δ_t = r_t + γ (1 − terminal_t) V(x_{t+1}) − V(x_t)
/// A_t = δ_t + γ λ (1 − end_t) A_{t+1}          (A_T = 0 after the last row)
/// ```
///
/// so a rollout cut inside an episode bootstraps from `V(x_T)` and no advantage crosses an
/// episode boundary.
pub fn gae(x: GaeInputs<'_>, gamma: f64, lambda: f64, out: &mut Vec<f64>) {
    let n = x.rewards.len();
    out.clear();
    out.resize(n, 0.0);
    let mut next = 0.0;
    for t in (0..n).rev() {
        let boot = if x.terminal[t] { 0.0 } else { x.next_values[t] };
        let delta = x.rewards[t] + gamma * boot - x.values[t];
        let carry = if x.end[t] { 0.0 } else { next };
        out[t] = delta + gamma * lambda * carry;
        next = out[t];
    }
}

/// A minibatch of one actor network's rows.
#[derive(Debug, Clone, Copy)]
pub struct ActorBatch<'a> {
    /// The network's inputs, `rows × obs_dim`.
    pub inputs: &'a [f64],
    /// The actions taken.
    pub actions: &'a [usize],
    /// `log π_old(a | o)` when the action was taken.
    pub old_log_probs: &'a [f64],
    /// The advantages `A`.
    pub advantages: &'a [f64],
}

/// The actor's loss terms on a minibatch (means over its rows).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ActorLoss {
    /// `− mean min(ρ A, clip(ρ, 1 − ε, 1 + ε) A) − c_H · mean H`.
    pub loss: f64,
    /// The surrogate alone, `− mean min(…)`.
    pub surrogate: f64,
    /// `mean H(π(· | o))`.
    pub entropy: f64,
    /// The fraction of rows with `|ρ − 1| > ε`.
    pub clip_fraction: f64,
    /// `mean (ρ − 1 − log ρ)`, an estimate of KL(π_old ‖ π).
    pub approx_kl: f64,
}

/// Working memory of the actor's loss.
#[derive(Debug, Clone, Default)]
pub struct ActorWork {
    values: Vec<f64>,
    d_values: Vec<f64>,
    probs: Vec<f64>,
    log_probs: Vec<f64>,
}

/// PPO-clip's actor loss of `b` (`π = softmax` of the network's outputs, ratio clip `clip`,
/// entropy coefficient `entropy_coef`); with `grad`, its gradient goes into the actor's
/// (zeroed) gradient buffer. An empty minibatch is a zero loss and no gradient.
pub fn actor_loss<P: Policy + ?Sized>(
    actor: &mut P,
    b: ActorBatch<'_>,
    clip: f64,
    entropy_coef: f64,
    w: &mut ActorWork,
    grad: bool,
) -> Result<ActorLoss, PolicyError> {
    let rows = b.actions.len();
    if rows == 0 {
        return Ok(ActorLoss::default());
    }
    let a = actor.action_count();
    w.values.resize(rows * a, 0.0);
    w.d_values.resize(rows * a, 0.0);
    w.probs.resize(a, 0.0);
    w.log_probs.resize(a, 0.0);
    actor.forward(b.inputs, rows, &mut w.values)?;
    let n = rows as f64;
    let mut sum = ActorLoss::default();
    for j in 0..rows {
        log_softmax(
            &w.values[j * a..(j + 1) * a],
            &mut w.probs,
            &mut w.log_probs,
        );
        let h = entropy_of(&w.probs, &w.log_probs);
        let (act, adv) = (b.actions[j], b.advantages[j]);
        let log_ratio = w.log_probs[act] - b.old_log_probs[j];
        let ratio = libm::exp(log_ratio);
        let clipped = ratio.clamp(1.0 - clip, 1.0 + clip);
        let (unclipped_term, clipped_term) = (ratio * adv, clipped * adv);
        // ∂(−min)/∂ log π(a): −ρ A where the unclipped term is the minimum, 0 where the clipped
        // one is (it is constant there)
        let d_log_pi = if unclipped_term <= clipped_term {
            -ratio * adv
        } else {
            0.0
        };
        sum.surrogate -= unclipped_term.min(clipped_term);
        sum.entropy += h;
        sum.clip_fraction += if (ratio - 1.0).abs() > clip { 1.0 } else { 0.0 };
        sum.approx_kl += ratio - 1.0 - log_ratio;
        // ∂/∂z_k: ∂(−min)/∂log π(a) · (1[k=a] − π_k) + c_H π_k (log π_k + H)
        let g = LogitGrad {
            action: act,
            d_log_pi,
            entropy_coef,
            entropy: h,
            scale: (1.0, n),
        };
        g.write(&w.probs, &w.log_probs, &mut w.d_values[j * a..(j + 1) * a]);
    }
    if grad {
        actor.zero_grad();
        actor.backward(&w.d_values)?;
    }
    let surrogate = sum.surrogate / n;
    let entropy = sum.entropy / n;
    Ok(ActorLoss {
        loss: surrogate - entropy_coef * entropy,
        surrogate,
        entropy,
        clip_fraction: sum.clip_fraction / n,
        approx_kl: sum.approx_kl / n,
    })
}

/// A minibatch of one critic network's rows.
#[derive(Debug, Clone, Copy)]
pub struct CriticBatch<'a> {
    /// The critic's inputs, `rows × input_dim`.
    pub inputs: &'a [f64],
    /// `V_old(x)`, the critic's values when the rollout was valued.
    pub old_values: &'a [f64],
    /// The returns `R = A + V_old` (before advantage normalisation).
    pub returns: &'a [f64],
}

/// How the critic's loss is formed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValueLoss {
    /// ℓ.
    pub loss: Loss,
    /// The value clip `c` (`inf`: none).
    pub clip: f64,
    /// The weight of the whole loss.
    pub coef: f64,
}

/// The clipped value loss `coef · mean max(ℓ(V − R), ℓ(V_old + clip(V − V_old, −c, c) − R))`
/// of `b` (MAPPO's, Yu et al. 2022); with `grad`, its gradient goes into the critic's (zeroed)
/// gradient buffer. `d_values` is working memory. An empty minibatch is a zero loss.
pub fn critic_loss(
    critic: &mut dyn Policy,
    b: CriticBatch<'_>,
    v: ValueLoss,
    values: &mut Vec<f64>,
    d_values: &mut Vec<f64>,
    grad: bool,
) -> Result<f64, PolicyError> {
    let rows = b.returns.len();
    if rows == 0 {
        return Ok(0.0);
    }
    values.resize(rows, 0.0);
    d_values.resize(rows, 0.0);
    critic.forward(b.inputs, rows, values)?;
    let n = rows as f64;
    let mut total = 0.0;
    for j in 0..rows {
        let (value, old, ret) = (values[j], b.old_values[j], b.returns[j]);
        let step = value - old;
        let clipped = old + step.clamp(-v.clip, v.clip);
        let (l_plain, s_plain) = v.loss.value_and_slope(value - ret);
        let (l_clip, s_clip) = v.loss.value_and_slope(clipped - ret);
        // the larger term's slope; the clipped value moves with V only inside the clip
        let (l, slope) = if l_plain >= l_clip {
            (l_plain, s_plain)
        } else if step.abs() < v.clip {
            (l_clip, s_clip)
        } else {
            (l_clip, 0.0)
        };
        total += l;
        d_values[j] = v.coef * slope / n;
    }
    if grad {
        critic.zero_grad();
        critic.backward(d_values)?;
    }
    Ok(v.coef * total / n)
}
