//! The agents' Q-networks of a value-decomposition learner: one network per agent, or one
//! shared by every agent with the agent's index one-hot after its observation
//! (`train.share_parameters`). Each network evaluates and learns on the rows of its member
//! agents only, so networks run in parallel ([`crate::algorithm::Threads`]) and give the same
//! bits on any thread count.

use qpolicy::{Policy, greedy_action};

use super::replay::{JointBatch, Shape};
use crate::TrainError;
use crate::optim::{Names, Optimiser, grad_norm};

/// How the agents' networks are named in non-finite errors.
pub const AGENT: Names = Names {
    loss: "TD loss",
    norm: "gradient norm",
    parameter: "parameter",
};

/// Append agent `agent`'s input row to `out`: its observation `row`, then, for a network
/// shared by `Some(n)` agents, the one-hot of `agent` among `n` (`train.share_parameters`).
pub(crate) fn push_input(out: &mut Vec<f64>, row: &[f64], agent: usize, one_hot: Option<usize>) {
    out.extend_from_slice(row);
    if let Some(k) = one_hot {
        out.extend((0..k).map(|j| if j == agent { 1.0 } else { 0.0 }));
    }
}

/// One Q-network, its target, its optimiser and the agents that use it.
#[derive(Debug, Clone)]
pub struct AgentNet<P> {
    /// The online network.
    pub net: P,
    /// The target network.
    pub target: P,
    /// Its optimiser.
    pub opt: Optimiser,
    /// The agents it serves, in id order.
    pub members: Vec<usize>,
    /// `Some(n)`: inputs end with the one-hot of the agent's index among `n`.
    pub one_hot: Option<usize>,
    work: Work,
}

/// Working memory of one update (rows ordered member-major: `m · B + b`).
#[derive(Debug, Clone, Default)]
struct Work {
    input: Vec<f64>,
    next_input: Vec<f64>,
    q: Vec<f64>,
    next_q: Vec<f64>,
    next_online: Vec<f64>,
    dq: Vec<f64>,
    /// `Q_i(o, a_taken)` per row.
    chosen: Vec<f64>,
    /// `max_a Q⁻_i(o', a)` (or the target's value at the online arg-max) per row.
    next_best: Vec<f64>,
    /// The last step's gradient norm.
    norm: f64,
}

impl<P: Policy + Clone> AgentNet<P> {
    /// A network and its target (a copy) for `members`, learning at the network's rate.
    pub fn new(
        net: P,
        members: Vec<usize>,
        one_hot: Option<usize>,
        adam: crate::optim::AdamConfig,
    ) -> Self {
        let opt = Optimiser::new(net.params().len(), net.learning_rate(), adam);
        Self {
            target: net.clone(),
            net,
            opt,
            members,
            one_hot,
            work: Work::default(),
        }
    }

    /// The network's input rows for `rows` team observations `obs` (`rows × n × D`): member
    /// by member, each row the member's observation (then its one-hot).
    pub fn inputs(&self, obs: &[f64], rows: usize, shape: Shape, out: &mut Vec<f64>) {
        let (n, d) = (shape.agents, shape.obs_dim);
        out.clear();
        for &i in &self.members {
            for b in 0..rows {
                let at = (b * n + i) * d;
                push_input(out, &obs[at..at + d], i, self.one_hot);
            }
        }
    }

    /// The members' values for one team observation into `values` (`members × A`).
    pub fn act_values(
        &mut self,
        obs: &[f64],
        shape: Shape,
        values: &mut Vec<f64>,
    ) -> Result<(), TrainError> {
        let mut input = std::mem::take(&mut self.work.input);
        self.inputs(obs, 1, shape, &mut input);
        values.resize(self.members.len() * self.net.action_count(), 0.0);
        let r = self.net.forward(&input, self.members.len(), values);
        self.work.input = input;
        Ok(r?)
    }

    /// Phase one of an update: the members' `Q_i(o, a)` and their bootstrap values for the
    /// minibatch; the online network's last forward is on `o`, for [`AgentNet::learn`].
    pub fn evaluate(
        &mut self,
        batch: &JointBatch,
        shape: Shape,
        double_q: bool,
    ) -> Result<(), TrainError> {
        let rows = batch.rows * self.members.len();
        let a = self.net.action_count();
        let mut w = std::mem::take(&mut self.work);
        self.inputs(&batch.next_obs, batch.rows, shape, &mut w.next_input);
        self.inputs(&batch.obs, batch.rows, shape, &mut w.input);
        for v in [&mut w.q, &mut w.next_q, &mut w.next_online] {
            v.resize(rows * a, 0.0);
        }
        let result = (|| {
            self.target.forward(&w.next_input, rows, &mut w.next_q)?;
            if double_q {
                self.net.forward(&w.next_input, rows, &mut w.next_online)?;
            }
            self.net.forward(&w.input, rows, &mut w.q)
        })();
        w.chosen.clear();
        w.next_best.clear();
        for (m, &i) in self.members.iter().enumerate() {
            for b in 0..batch.rows {
                let r = m * batch.rows + b;
                w.chosen
                    .push(w.q[r * a + batch.actions[b * shape.agents + i]]);
                let next = &w.next_q[r * a..(r + 1) * a];
                w.next_best.push(if double_q {
                    next[greedy_action(&w.next_online[r * a..(r + 1) * a])]
                } else {
                    next.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                });
            }
        }
        self.work = w;
        Ok(result?)
    }

    /// Write the members' values of phase one into the team matrices (`rows × n`): `q` where
    /// the agent acted and `next` where it is alive after the step, 0 elsewhere.
    pub fn scatter(&self, batch: &JointBatch, n: usize, q: &mut [f64], next: &mut [f64]) {
        for (m, &i) in self.members.iter().enumerate() {
            for b in 0..batch.rows {
                let r = m * batch.rows + b;
                let k = b * n + i;
                q[k] = if batch.acted[k] {
                    self.work.chosen[r]
                } else {
                    0.0
                };
                next[k] = if batch.alive_next[k] {
                    self.work.next_best[r]
                } else {
                    0.0
                };
            }
        }
    }

    /// Phase two: back-propagate `∂L/∂Q_i` (`d_q`, `rows × n`, 0 where an agent did not act)
    /// into the taken actions' values and take one clipped Adam step.
    pub fn learn(
        &mut self,
        batch: &JointBatch,
        d_q: &[f64],
        max_norm: f64,
        at: (usize, usize),
    ) -> Result<(), TrainError> {
        let (n, a) = (d_q.len() / batch.rows.max(1), self.net.action_count());
        let w = &mut self.work;
        w.dq.clear();
        w.dq.resize(w.q.len(), 0.0);
        for (m, &i) in self.members.iter().enumerate() {
            for b in 0..batch.rows {
                let r = m * batch.rows + b;
                w.dq[r * a + batch.actions[b * n + i]] = d_q[b * n + i];
            }
        }
        self.net.zero_grad();
        self.net.backward(&w.dq)?;
        self.opt.load_gradient(self.net.grads());
        w.norm = grad_norm(self.opt.gradient());
        self.opt
            .step_with_norm(self.net.params_mut(), w.norm, Some(max_norm))
            .map_err(|e| e.at(&AGENT, at.0, at.1))
    }

    /// The gradient norm (before clipping) of the last [`AgentNet::learn`].
    pub fn last_norm(&self) -> f64 {
        self.work.norm
    }
}
