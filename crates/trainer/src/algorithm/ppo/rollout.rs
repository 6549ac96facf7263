//! The rollout PPO learns from: value sequences ([`Track`]s — MAPPO's one of the team on
//! `state()`, IPPO's one per agent on its observation) and every agent's acting rows
//! ([`AgentRows`]), each row pointing at the track row whose advantage it takes.
//!
//! Recording follows ValueMix's rules: an agent *acted* in a step when it was alive before it
//! and, unless the environment says a terminating agent's transition counts, not terminated by
//! it; the step's reward is the team reward (the mean reward of the agents that acted).

use serde::{Deserialize, Serialize};

use super::super::Experience;
use super::super::valuemix::team_reward;

/// Which critic inputs a rollout records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Centralised {
    /// IPPO: one track per agent, on its observation.
    No,
    /// MAPPO: one track of the team, on `state()`.
    State,
}

/// One value sequence in time order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// The critic's inputs `x_t` (observation or state before the step), row-major.
    pub inputs: Vec<f64>,
    /// The inputs after the step `x_{t+1}`.
    pub next_inputs: Vec<f64>,
    /// Team rewards `r_t`.
    pub rewards: Vec<f64>,
    /// The step terminated the sequence (no bootstrap).
    pub terminal: Vec<bool>,
    /// The sequence's episode ended after the step.
    pub end: Vec<bool>,
}

impl Track {
    /// Rows.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    fn push(&mut self, input: &[f64], next: &[f64], reward: f64, terminal: bool, end: bool) {
        self.inputs.extend_from_slice(input);
        self.next_inputs.extend_from_slice(next);
        self.rewards.push(reward);
        self.terminal.push(terminal);
        self.end.push(end);
    }

    /// Make the last row terminal (its agent left the episode), unless it already ends one.
    fn close(&mut self) {
        if let Some(last) = self.end.last_mut()
            && !*last
        {
            *last = true;
            *self.terminal.last_mut().expect("as many as end") = true;
        }
    }
}

/// One agent's acting rows.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentRows {
    /// Observations (without a one-hot), row-major.
    pub obs: Vec<f64>,
    /// The actions taken.
    pub actions: Vec<usize>,
    /// `log π_old(a | o)` when the action was taken.
    pub log_probs: Vec<f64>,
    /// The row of the agent's track (MAPPO: the team's) whose advantage this row takes.
    pub track_rows: Vec<usize>,
}

impl AgentRows {
    /// Rows.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }
}

/// A rollout: the tracks, the agents' rows and the environment steps it covers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// Which critic inputs it records.
    pub centralised: Centralised,
    /// The value sequences (MAPPO: one; IPPO: one per agent).
    pub tracks: Vec<Track>,
    /// Every agent's acting rows.
    pub agents: Vec<AgentRows>,
    /// Environment steps recorded.
    pub steps: usize,
}

impl Rollout {
    /// An empty rollout of `n` agents.
    pub fn new(centralised: Centralised, n: usize) -> Self {
        let tracks = match centralised {
            Centralised::No => n,
            Centralised::State => 1,
        };
        Self {
            centralised,
            tracks: vec![Track::default(); tracks],
            agents: vec![AgentRows::default(); n],
            steps: 0,
        }
    }

    /// The track agent `i`'s rows take their advantages from.
    pub fn track_of(&self, i: usize) -> usize {
        match self.centralised {
            Centralised::No => i,
            Centralised::State => 0,
        }
    }

    /// Forget every row (after an update).
    pub fn clear(&mut self) {
        let (c, n) = (self.centralised, self.agents.len());
        *self = Self::new(c, n);
    }

    /// Record the step of `e`: `states` are `state()` before and after it (MAPPO's inputs),
    /// `log_probs[i]` agent `i`'s `log π(a_i | o_i)` when it acted.
    pub fn record<I>(
        &mut self,
        e: &Experience<'_, I>,
        states: (&[f64], &[f64]),
        log_probs: &[f64],
    ) {
        self.steps += 1;
        let (step, n) = (e.step, e.actions.len());
        let d = e.obs.len().checked_div(n).unwrap_or(0);
        let acted: Vec<bool> = (0..n)
            .map(|i| e.alive_before[i] && (e.store_terminal || !step.terminated[i]))
            .collect();
        if !acted.iter().any(|&a| a) {
            return;
        }
        let reward = team_reward(&step.rewards, &acted);
        let ends = step.ends_episode();
        let obs = |i: usize| &e.obs[i * d..(i + 1) * d];
        if self.centralised == Centralised::State {
            let done = step.terminated.iter().all(|&t| t);
            self.tracks[0].push(states.0, states.1, reward, done, ends);
        }
        for i in 0..n {
            if self.centralised == Centralised::No {
                let track = &mut self.tracks[i];
                if acted[i] {
                    let next = &step.observations[i * d..(i + 1) * d];
                    let t = step.terminated[i];
                    track.push(obs(i), next, reward, t, t || ends);
                } else if e.alive_before[i] {
                    // terminated by a step its action took no part in: it left after its last row
                    track.close();
                }
            }
            if acted[i] {
                let row = self.tracks[self.track_of(i)].len() - 1;
                let a = &mut self.agents[i];
                a.obs.extend_from_slice(obs(i));
                a.actions.push(e.actions[i]);
                a.log_probs.push(log_probs[i]);
                a.track_rows.push(row);
            }
        }
    }
}
