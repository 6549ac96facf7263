//! The joint replay buffer of the value-decomposition learners: one ring of team transitions
//! (every agent's observation and action, the global state before and after, the team reward,
//! who acted and who is alive after), sampled uniformly with replacement from one stream.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::checkpoint::CheckpointError;

/// One team transition, borrowed.
#[derive(Debug, Clone, Copy)]
pub struct JointTransition<'a> {
    /// Observations before the step (`n × D`).
    pub obs: &'a [f64],
    /// `state()` before the step.
    pub state: &'a [f64],
    /// Every agent's action (an agent that did not act: any).
    pub actions: &'a [usize],
    /// The team reward.
    pub reward: f64,
    /// Observations after the step.
    pub next_obs: &'a [f64],
    /// `state()` after the step.
    pub next_state: &'a [f64],
    /// Which agents acted (their action took effect).
    pub acted: &'a [bool],
    /// Which agents are alive after the step (act in the next one).
    pub alive_next: &'a [bool],
    /// Every agent terminated: no bootstrap (a time limit is not termination).
    pub done: bool,
}

/// Sizes of one transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shape {
    /// Agents `n`.
    pub agents: usize,
    /// Observation dimension `D`.
    pub obs_dim: usize,
    /// State dimension `S`.
    pub state_dim: usize,
}

/// A minibatch, row-major like [`JointTransition`]'s fields (`rows` of each).
#[derive(Debug, Clone, Default)]
pub struct JointBatch {
    /// Rows.
    pub rows: usize,
    /// `rows × n × D`.
    pub obs: Vec<f64>,
    /// `rows × S`.
    pub states: Vec<f64>,
    /// `rows × n`.
    pub actions: Vec<usize>,
    /// `rows`.
    pub rewards: Vec<f64>,
    /// `rows × n × D`.
    pub next_obs: Vec<f64>,
    /// `rows × S`.
    pub next_states: Vec<f64>,
    /// `rows × n`.
    pub acted: Vec<bool>,
    /// `rows × n`.
    pub alive_next: Vec<bool>,
    /// `rows`.
    pub done: Vec<bool>,
}

/// The ring buffer (checkpointed whole).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointReplay {
    shape: Shape,
    capacity: usize,
    /// Transitions held.
    len: usize,
    /// Slot of the next write.
    next: usize,
    obs: Vec<f64>,
    states: Vec<f64>,
    actions: Vec<u32>,
    rewards: Vec<f64>,
    next_obs: Vec<f64>,
    next_states: Vec<f64>,
    acted: Vec<bool>,
    alive_next: Vec<bool>,
    done: Vec<bool>,
    rng: ChaCha8Rng,
}

impl JointReplay {
    /// An empty buffer of `capacity` ≥ 1 transitions, sampling from `rng`.
    pub fn new(shape: Shape, capacity: usize, rng: ChaCha8Rng) -> Self {
        Self {
            shape,
            capacity,
            len: 0,
            next: 0,
            obs: Vec::new(),
            states: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            next_states: Vec::new(),
            acted: Vec::new(),
            alive_next: Vec::new(),
            done: Vec::new(),
            rng,
        }
    }

    /// Transitions held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Store `t`, overwriting the oldest transition when full.
    pub fn push(&mut self, t: &JointTransition<'_>) {
        let slot = self.next;
        if self.len < self.capacity {
            self.obs.extend_from_slice(t.obs);
            self.states.extend_from_slice(t.state);
            self.actions.extend(t.actions.iter().map(|&a| a as u32));
            self.rewards.push(t.reward);
            self.next_obs.extend_from_slice(t.next_obs);
            self.next_states.extend_from_slice(t.next_state);
            self.acted.extend_from_slice(t.acted);
            self.alive_next.extend_from_slice(t.alive_next);
            self.done.push(t.done);
            self.len += 1;
        } else {
            let Shape {
                agents: n,
                obs_dim: d,
                state_dim: s,
            } = self.shape;
            let od = n * d;
            self.obs[slot * od..(slot + 1) * od].copy_from_slice(t.obs);
            self.states[slot * s..(slot + 1) * s].copy_from_slice(t.state);
            for (a, &b) in self.actions[slot * n..(slot + 1) * n]
                .iter_mut()
                .zip(t.actions)
            {
                *a = b as u32;
            }
            self.rewards[slot] = t.reward;
            self.next_obs[slot * od..(slot + 1) * od].copy_from_slice(t.next_obs);
            self.next_states[slot * s..(slot + 1) * s].copy_from_slice(t.next_state);
            self.acted[slot * n..(slot + 1) * n].copy_from_slice(t.acted);
            self.alive_next[slot * n..(slot + 1) * n].copy_from_slice(t.alive_next);
            self.done[slot] = t.done;
        }
        self.next = (slot + 1) % self.capacity;
    }

    /// `rows` transitions drawn uniformly with replacement (one `random_range` each) into
    /// `out`.
    pub fn sample(&mut self, rows: usize, out: &mut JointBatch) {
        let Shape {
            agents: n,
            obs_dim: d,
            state_dim: s,
        } = self.shape;
        let od = n * d;
        *out = JointBatch {
            rows,
            ..std::mem::take(out)
        };
        out.obs.clear();
        out.states.clear();
        out.actions.clear();
        out.rewards.clear();
        out.next_obs.clear();
        out.next_states.clear();
        out.acted.clear();
        out.alive_next.clear();
        out.done.clear();
        for _ in 0..rows {
            let k = self.rng.random_range(0..self.len);
            out.obs.extend_from_slice(&self.obs[k * od..(k + 1) * od]);
            out.states
                .extend_from_slice(&self.states[k * s..(k + 1) * s]);
            out.actions
                .extend(self.actions[k * n..(k + 1) * n].iter().map(|&a| a as usize));
            out.rewards.push(self.rewards[k]);
            out.next_obs
                .extend_from_slice(&self.next_obs[k * od..(k + 1) * od]);
            out.next_states
                .extend_from_slice(&self.next_states[k * s..(k + 1) * s]);
            out.acted.extend_from_slice(&self.acted[k * n..(k + 1) * n]);
            out.alive_next
                .extend_from_slice(&self.alive_next[k * n..(k + 1) * n]);
            out.done.push(self.done[k]);
        }
    }

    /// Refuse a restored buffer of another shape or capacity, inconsistent lengths, or an
    /// action outside `0..action_count`.
    pub fn check(
        &self,
        shape: Shape,
        capacity: usize,
        action_count: usize,
    ) -> Result<(), CheckpointError> {
        let bad = |m: String| Err(CheckpointError::Shape(format!("joint replay buffer: {m}")));
        if self.shape != shape || self.capacity != capacity {
            return bad(format!(
                "{:?} of capacity {}, expected {shape:?} of capacity {capacity}",
                self.shape, self.capacity
            ));
        }
        let (n, od, s, l) = (
            shape.agents,
            shape.agents * shape.obs_dim,
            shape.state_dim,
            self.len,
        );
        let lengths_fit = l <= capacity
            && (self.next < capacity)
            && (l == capacity || self.next == l)
            && [self.obs.len(), self.next_obs.len()] == [l * od; 2]
            && [self.states.len(), self.next_states.len()] == [l * s; 2]
            && [self.actions.len(), self.acted.len(), self.alive_next.len()] == [l * n; 3]
            && [self.rewards.len(), self.done.len()] == [l; 2];
        if !lengths_fit {
            return bad("inconsistent lengths".into());
        }
        if let Some(a) = self.actions.iter().find(|&&a| a as usize >= action_count) {
            return bad(format!("action {a}, but there are {action_count}"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transition(x: f64, buf: &mut Vec<f64>) -> JointTransition<'_> {
        buf.clear();
        buf.extend([x, x + 0.5, x + 1.0, x + 1.5]);
        JointTransition {
            obs: &buf[..2],
            state: &buf[..1],
            actions: &[1, 0],
            reward: x,
            next_obs: &buf[2..],
            next_state: &buf[3..],
            acted: &[true, false],
            alive_next: &[false, true],
            done: x > 2.0,
        }
    }

    #[test]
    fn the_ring_keeps_the_newest_and_samples_whole_transitions() {
        let shape = Shape {
            agents: 2,
            obs_dim: 1,
            state_dim: 1,
        };
        let mut r = JointReplay::new(shape, 3, mdrl::stream_rng(0, 5));
        let mut buf = Vec::new();
        for x in [0.0, 1.0, 2.0, 3.0] {
            let t = transition(x, &mut buf);
            r.push(&t);
        }
        assert_eq!(r.len(), 3);
        r.check(shape, 3, 2).expect("consistent");
        assert!(r.check(shape, 3, 1).is_err(), "action 1 of 1");
        assert!(r.check(shape, 4, 2).is_err(), "capacity");
        let mut b = JointBatch::default();
        r.sample(50, &mut b);
        let mut seen = std::collections::BTreeSet::new();
        for k in 0..b.rows {
            let x = b.rewards[k];
            // the oldest (x = 0) was overwritten by x = 3; every field is of one transition
            assert!([1.0, 2.0, 3.0].contains(&x), "{x}");
            assert_eq!(&b.obs[2 * k..2 * k + 2], &[x, x + 0.5]);
            assert_eq!(b.states[k], x);
            assert_eq!(&b.next_obs[2 * k..2 * k + 2], &[x + 1.0, x + 1.5]);
            assert_eq!(b.next_states[k], x + 1.5);
            assert_eq!(&b.actions[2 * k..2 * k + 2], &[1, 0]);
            assert_eq!(&b.acted[2 * k..2 * k + 2], &[true, false]);
            assert_eq!(&b.alive_next[2 * k..2 * k + 2], &[false, true]);
            assert_eq!(b.done[k], x > 2.0);
            seen.insert(x as i64);
        }
        assert_eq!(seen.len(), 3, "50 draws reach all three");
    }
}
