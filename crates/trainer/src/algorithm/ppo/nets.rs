//! PPO's networks: actors (one per agent, or one shared with the agent's one-hot) and critics
//! (MAPPO's one on `state()`; IPPO's one per agent, or one shared), each with its optimiser,
//! the rows of the update in progress and its running statistics. Each network prepares and
//! steps on its own rows only, so networks run in parallel ([`crate::algorithm::Threads`]) and
//! give the same bits on any thread count.

use qpolicy::Policy;

use super::super::qmacn::{ACTOR, CRITIC};
use super::super::valuemix::push_input;
use super::losses::{
    ActorBatch, ActorWork, CriticBatch, GaeInputs, ValueLoss, actor_loss, critic_loss, gae,
};
use super::rollout::Rollout;
use crate::TrainError;
use crate::optim::Optimiser;

/// Running sums of an actor's statistics over its minibatch steps.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct ActorSums {
    pub loss: f64,
    pub entropy: f64,
    pub clip_fraction: f64,
    pub approx_kl: f64,
    pub steps: u64,
}

/// One actor's rows of an update (member-major).
#[derive(Debug, Clone, Default)]
struct ActorData {
    inputs: Vec<f64>,
    actions: Vec<usize>,
    old_log_probs: Vec<f64>,
    advantages: Vec<f64>,
}

impl ActorData {
    fn clear(&mut self) {
        self.inputs.clear();
        self.actions.clear();
        self.old_log_probs.clear();
        self.advantages.clear();
    }

    /// Rows `idx` of `all` (inputs of `width`).
    fn gather(&mut self, all: &ActorData, idx: &[usize], width: usize) {
        self.clear();
        for &j in idx {
            self.inputs
                .extend_from_slice(&all.inputs[j * width..(j + 1) * width]);
            self.actions.push(all.actions[j]);
            self.old_log_probs.push(all.old_log_probs[j]);
            self.advantages.push(all.advantages[j]);
        }
    }

    fn batch(&self) -> ActorBatch<'_> {
        ActorBatch {
            inputs: &self.inputs,
            actions: &self.actions,
            old_log_probs: &self.old_log_probs,
            advantages: &self.advantages,
        }
    }
}

/// One actor network and the agents it serves.
#[derive(Debug, Clone)]
pub struct ActorNet<P> {
    /// The network (its outputs are the logits of `π`).
    pub net: P,
    /// Its optimiser (the network's learning rate).
    pub opt: Optimiser,
    /// The agents it serves, in id order.
    pub members: Vec<usize>,
    /// `Some(n)`: inputs end with the one-hot of the agent's index among `n`.
    pub one_hot: Option<usize>,
    data: ActorData,
    minibatch: ActorData,
    work: ActorWork,
    pub(super) sums: ActorSums,
}

impl<P: Policy> ActorNet<P> {
    /// The actor `net` of `members`.
    pub fn new(
        net: P,
        members: Vec<usize>,
        one_hot: Option<usize>,
        adam: crate::optim::AdamConfig,
    ) -> Self {
        Self {
            opt: Optimiser::new(net.params().len(), net.learning_rate(), adam),
            net,
            members,
            one_hot,
            data: ActorData::default(),
            minibatch: ActorData::default(),
            work: ActorWork::default(),
            sums: ActorSums::default(),
        }
    }

    /// Agent `agent`'s input row for observation `obs` into `out` (cleared first).
    pub fn input(&self, obs: &[f64], agent: usize, out: &mut Vec<f64>) {
        out.clear();
        push_input(out, obs, agent, self.one_hot);
    }

    /// The update's rows: every member's acting rows of `rollout` with the advantage of the
    /// track row each points at (`advantages[track]`).
    pub fn prepare(&mut self, rollout: &Rollout, advantages: &[Vec<f64>], obs_dim: usize) {
        self.data.clear();
        for &i in &self.members {
            let rows = &rollout.agents[i];
            let track = &advantages[rollout.track_of(i)];
            for j in 0..rows.len() {
                let obs = &rows.obs[j * obs_dim..(j + 1) * obs_dim];
                push_input(&mut self.data.inputs, obs, i, self.one_hot);
                self.data.actions.push(rows.actions[j]);
                self.data.old_log_probs.push(rows.log_probs[j]);
                self.data.advantages.push(track[rows.track_rows[j]]);
            }
        }
    }

    /// Rows of the update.
    pub fn rows(&self) -> usize {
        self.data.actions.len()
    }

    /// One optimiser step on rows `idx` of the update (none: nothing), at `(epoch, agent)`
    /// for errors.
    pub fn step(
        &mut self,
        idx: &[usize],
        (clip, entropy_coef, max_norm): (f64, f64, f64),
        at: (usize, usize),
    ) -> Result<(), TrainError> {
        if idx.is_empty() {
            return Ok(());
        }
        let width = self.net.obs_dim();
        self.minibatch.gather(&self.data, idx, width);
        let l = actor_loss(
            &mut self.net,
            self.minibatch.batch(),
            clip,
            entropy_coef,
            &mut self.work,
            true,
        )?;
        if !l.loss.is_finite() {
            return Err(ACTOR.loss_error(l.loss, at.0, at.1));
        }
        self.opt
            .step(&mut self.net, Some(max_norm))
            .map_err(|e| e.at(&ACTOR, at.0, at.1))?;
        let s = &mut self.sums;
        s.loss += l.loss;
        s.entropy += l.entropy;
        s.clip_fraction += l.clip_fraction;
        s.approx_kl += l.approx_kl;
        s.steps += 1;
        Ok(())
    }
}

/// One critic's rows of an update (track by track).
#[derive(Debug, Clone, Default)]
struct CriticData {
    inputs: Vec<f64>,
    next_inputs: Vec<f64>,
    old_values: Vec<f64>,
    next_values: Vec<f64>,
    returns: Vec<f64>,
    advantages: Vec<f64>,
}

/// One critic network and the tracks it values.
pub struct CriticNet {
    /// The network (one output, `V`).
    pub net: Box<dyn Policy>,
    /// Its optimiser (the critic's learning rate).
    pub opt: Optimiser,
    /// The tracks it values (IPPO: agents; MAPPO: the team's track 0).
    pub tracks: Vec<usize>,
    /// `Some(n)`: inputs end with the one-hot of the track's agent among `n` (IPPO shared).
    pub one_hot: Option<usize>,
    data: CriticData,
    /// Row where each of its tracks starts in `data`, and the end.
    offsets: Vec<usize>,
    minibatch: CriticData,
    values: Vec<f64>,
    d_values: Vec<f64>,
    /// Running sums of the loss over its minibatch steps, and the steps.
    pub(super) sums: (f64, u64),
}

impl CriticNet {
    /// The critic `net` of `tracks`.
    pub fn new(
        net: Box<dyn Policy>,
        tracks: Vec<usize>,
        one_hot: Option<usize>,
        adam: crate::optim::AdamConfig,
    ) -> Self {
        Self {
            opt: Optimiser::new(net.params().len(), net.learning_rate(), adam),
            net,
            tracks,
            one_hot,
            data: CriticData::default(),
            offsets: Vec::new(),
            minibatch: CriticData::default(),
            values: Vec::new(),
            d_values: Vec::new(),
            sums: (0.0, 0),
        }
    }

    /// Value its tracks of `rollout` with the network as it is (`V_old`), then their GAE
    /// advantages and returns.
    pub fn value(&mut self, rollout: &Rollout, gamma: f64, lambda: f64) -> Result<(), TrainError> {
        let d = &mut self.data;
        d.inputs.clear();
        d.next_inputs.clear();
        self.offsets.clear();
        let mut start = 0;
        for &k in &self.tracks {
            self.offsets.push(start);
            let t = &rollout.tracks[k];
            let width = if t.is_empty() {
                0
            } else {
                t.inputs.len() / t.len()
            };
            for j in 0..t.len() {
                let row = j * width..(j + 1) * width;
                push_input(&mut d.inputs, &t.inputs[row.clone()], k, self.one_hot);
                push_input(&mut d.next_inputs, &t.next_inputs[row], k, self.one_hot);
            }
            start += t.len();
        }
        self.offsets.push(start);
        let rows = start;
        d.old_values.resize(rows, 0.0);
        d.next_values.resize(rows, 0.0);
        if rows > 0 {
            self.net.forward(&d.next_inputs, rows, &mut d.next_values)?;
            self.net.forward(&d.inputs, rows, &mut d.old_values)?;
        }
        d.advantages.clear();
        let mut adv = Vec::new();
        for (slot, &k) in self.tracks.iter().enumerate() {
            let t = &rollout.tracks[k];
            let r = self.offsets[slot]..self.offsets[slot + 1];
            let x = GaeInputs {
                rewards: &t.rewards,
                values: &d.old_values[r.clone()],
                next_values: &d.next_values[r],
                terminal: &t.terminal,
                end: &t.end,
            };
            gae(x, gamma, lambda, &mut adv);
            d.advantages.extend_from_slice(&adv);
        }
        d.returns.clear();
        d.returns
            .extend(d.advantages.iter().zip(&d.old_values).map(|(a, v)| a + v));
        Ok(())
    }

    /// The advantages of its `slot`-th track (after [`CriticNet::value`]).
    pub fn advantages(&self, slot: usize) -> &[f64] {
        &self.data.advantages[self.offsets[slot]..self.offsets[slot + 1]]
    }

    /// Rows of the update.
    pub fn rows(&self) -> usize {
        self.data.returns.len()
    }

    /// One optimiser step on rows `idx` of the update (none: nothing).
    pub fn step(
        &mut self,
        idx: &[usize],
        (loss, max_norm): (ValueLoss, f64),
        at: (usize, usize),
    ) -> Result<(), TrainError> {
        if idx.is_empty() {
            return Ok(());
        }
        let width = self.net.obs_dim();
        let (all, mb) = (&self.data, &mut self.minibatch);
        mb.inputs.clear();
        mb.old_values.clear();
        mb.returns.clear();
        for &j in idx {
            mb.inputs
                .extend_from_slice(&all.inputs[j * width..(j + 1) * width]);
            mb.old_values.push(all.old_values[j]);
            mb.returns.push(all.returns[j]);
        }
        let batch = CriticBatch {
            inputs: &mb.inputs,
            old_values: &mb.old_values,
            returns: &mb.returns,
        };
        let l = critic_loss(
            self.net.as_mut(),
            batch,
            loss,
            &mut self.values,
            &mut self.d_values,
            true,
        )?;
        if !l.is_finite() {
            return Err(CRITIC.loss_error(l, at.0, at.1));
        }
        self.opt
            .step(self.net.as_mut(), Some(max_norm))
            .map_err(|e| e.at(&CRITIC, at.0, at.1))?;
        self.sums.0 += l;
        self.sums.1 += 1;
        Ok(())
    }
}
