//! `marl-env`: the environment side of the training contract, in a crate of its own so that
//! any environment can be trained by `trainer` without depending on `drone-env`.
//!
//! - [`MultiAgentEnv`]: PettingZoo "parallel" conventions — every agent acts at once, one
//!   discrete action set shared by all agents, row-major observations, per-agent rewards and
//!   `terminated` / `truncated` flags, a global `state()` for centralised training — plus the
//!   environment's own per-step information (`Info`) and its **declared metrics**: names, how
//!   an episode aggregates each ([`Aggregate`]), and which appear in training and evaluation
//!   logs.
//! - [`TrainEnv`]: what a training run needs beyond stepping — the episode generator (so a
//!   checkpoint restores the environment), episode records, and scripted baselines by name.
//! - [`EpisodeMetrics`]: the one accumulator of declared metrics over an episode, and
//!   [`mean_over_episodes`] over several.
//!
//! What it is not: no environment lives here, and nothing about learning, policies or files.
//! It depends on no workspace crate.
#![warn(missing_docs)]

use rand_chacha::ChaCha8Rng;

/// The result of one `step` call, one entry per agent in id order. `Step::default()` is an
/// empty buffer for [`MultiAgentEnv::step_into`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Step<I> {
    /// Row-major `n_agents × observation_dim`.
    pub observations: Vec<f64>,
    /// One reward per agent.
    pub rewards: Vec<f64>,
    /// Terminal flags (an agent that is done; never set by the time limit).
    pub terminated: Vec<bool>,
    /// Time-limit flags.
    pub truncated: Vec<bool>,
    /// Environment-specific information about the step.
    pub info: I,
}

impl<I> Step<I> {
    /// Whether the step ends the episode: the time limit, or every agent terminated.
    pub fn ends_episode(&self) -> bool {
        self.truncated.iter().any(|&x| x) || self.terminated.iter().all(|&x| x)
    }
}

/// How an episode aggregates the per-step values of a metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Aggregate {
    /// Mean over the episode's steps.
    Mean,
    /// Sum over the episode's steps.
    Sum,
    /// Mean over the steps from the first step at which an agent terminated (inclusive) to
    /// the end; absent for an episode in which no agent terminated. Over several episodes,
    /// the mean over the episodes in which it is present.
    MeanFromFirstTermination,
}

/// One metric an environment reports every step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Metric {
    /// Column and tag name (`support_rate`, …): lower case, no commas or slashes.
    pub name: &'static str,
    /// How an episode aggregates it.
    pub aggregate: Aggregate,
}

/// A multi-agent environment with a discrete action set shared by every agent.
pub trait MultiAgentEnv {
    /// The environment's error type (bad actions and the like).
    type Error: std::error::Error + Send + Sync + 'static;
    /// What a step reports besides observations, rewards and flags.
    type Info: Clone + Default + Send;
    /// Number of agents (alive or not).
    fn n_agents(&self) -> usize;
    /// Observation dimension of one agent.
    fn observation_dim(&self) -> usize;
    /// Number of discrete actions of one agent.
    fn action_count(&self) -> usize;
    /// Dimension of the global `state()`.
    fn state_dim(&self) -> usize;
    /// Start an episode. `Some(seed)` restarts the RNG stream; `None` continues it.
    /// Returns the row-major observations (`n_agents × observation_dim`) and the info of the
    /// reset state.
    fn reset(&mut self, seed: Option<u64>) -> (Vec<f64>, Self::Info);
    /// Advance every agent by one action.
    fn step(&mut self, actions: &[usize]) -> Result<Step<Self::Info>, Self::Error>;
    /// [`Self::step`] writing into `out` (every field overwritten), so an implementation can
    /// reuse its vectors and step without allocating. The default calls `step`; on error `out`
    /// is left unchanged.
    fn step_into(
        &mut self,
        actions: &[usize],
        out: &mut Step<Self::Info>,
    ) -> Result<(), Self::Error> {
        *out = self.step(actions)?;
        Ok(())
    }
    /// The global state for centralised training.
    fn state(&self) -> Vec<f64>;
    /// Which agents are alive (not terminated).
    fn alive(&self) -> &[bool];
    /// The metrics every step reports, declared once, in column order.
    fn metric_specs(&self) -> &'static [Metric];
    /// The values of [`Self::metric_specs`] for `step`, in the same order (`out.len()` is the
    /// number of metrics).
    fn metric_values(&self, step: &Step<Self::Info>, out: &mut [f64]);
    /// The metrics written per training episode (`metrics.csv`), by name, in column order;
    /// default: all.
    fn training_metrics(&self) -> Vec<&'static str> {
        self.metric_specs().iter().map(|m| m.name).collect()
    }
    /// The metrics written per evaluation (`eval.csv`), by name, in column order; default: all.
    fn evaluation_metrics(&self) -> Vec<&'static str> {
        self.metric_specs().iter().map(|m| m.name).collect()
    }
    /// The metric that ranks runs in summaries and progress lines (default: the first).
    fn headline_metric(&self) -> &'static str {
        self.metric_specs().first().map_or("", |m| m.name)
    }
    /// Whether every `reset`, whatever its seed, starts the same episode and the dynamics draw
    /// no randomness (then, with a deterministic policy, one evaluation episode says all that
    /// `eval_episodes` would). Default `false`.
    fn deterministic_reset(&self) -> bool {
        false
    }
    /// Whether an agent that the step terminates yields a transition for that step, stored
    /// with `terminated = true` (the default). An environment whose termination means the
    /// agent's last action never took effect (a drone that fails at the start of step s)
    /// returns `false`.
    fn transition_on_termination(&self) -> bool {
        true
    }
}

/// A scripted (non-learning) controller of environment `E`.
pub trait ScriptedController<E> {
    /// Called after every `reset`, before the first `actions_into`.
    fn reset(&mut self, env: &E);
    /// One action per agent, written into `out` (cleared first).
    fn actions_into(&mut self, env: &E, out: &mut Vec<usize>);
    /// Whether its actions are a function of the environment's state alone (no randomness).
    /// Default `false`.
    fn is_deterministic(&self) -> bool {
        false
    }
}

/// The extension of [`MultiAgentEnv`] a training run drives.
///
/// Invariant an implementation must keep: `reset(None)` draws the next episode from the
/// environment's configuration and the generator [`TrainEnv::rng_state`] returns alone, so
/// restoring the generator at an epoch boundary restores the environment.
pub trait TrainEnv: MultiAgentEnv + Clone + Send {
    /// One recorded episode (written to a run's `episodes/` as JSON by the trainer, drawn by
    /// whatever front end knows the environment).
    type Record: serde::Serialize + std::any::Any + Send;
    /// A copy of the episode generator (stored in checkpoints).
    fn rng_state(&self) -> ChaCha8Rng;
    /// Replace the episode generator (resume); the next `reset(None)` continues from it.
    fn set_rng_state(&mut self, rng: ChaCha8Rng);
    /// A record of the episode just reset (its first frame), `seed` = the reset's seed.
    fn start_record(&self, seed: Option<u64>) -> Self::Record;
    /// Append the current state to `record` (after every step).
    fn push_frame(&self, record: &mut Self::Record);
    /// Names of the environment's scripted baselines (what a run's policy may name).
    fn scripted_names() -> &'static [&'static str] {
        &[]
    }
    /// The scripted baseline `name` seeded with `seed`, if the environment has one by that name.
    fn scripted(name: &str, seed: u64) -> Option<Box<dyn ScriptedController<Self>>>;
}

/// Running per-episode aggregates of an environment's declared metrics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeMetrics {
    aggregates: Vec<Aggregate>,
    sums: Vec<f64>,
    from_failure_sums: Vec<f64>,
    steps: usize,
    from_failure_steps: usize,
    failed: bool,
    done: Vec<bool>,
    values: Vec<f64>,
}

impl EpisodeMetrics {
    /// An empty accumulator for `metrics`.
    pub fn new(metrics: &[Metric]) -> Self {
        let n = metrics.len();
        Self {
            aggregates: metrics.iter().map(|m| m.aggregate).collect(),
            sums: vec![0.0; n],
            from_failure_sums: vec![0.0; n],
            values: vec![0.0; n],
            ..Self::default()
        }
    }

    /// Start a new episode (keeps the allocation).
    pub fn clear(&mut self) {
        self.sums.iter_mut().for_each(|s| *s = 0.0);
        self.from_failure_sums.iter_mut().for_each(|s| *s = 0.0);
        self.steps = 0;
        self.from_failure_steps = 0;
        self.failed = false;
        self.done.clear();
    }

    /// Add one step of `env`.
    pub fn push<E: MultiAgentEnv + ?Sized>(&mut self, env: &E, step: &Step<E::Info>) {
        let mut values = std::mem::take(&mut self.values);
        env.metric_values(step, &mut values);
        self.push_values(&step.terminated, &values);
        self.values = values;
    }

    /// Add one step given its terminated flags and metric values.
    pub fn push_values(&mut self, terminated: &[bool], values: &[f64]) {
        self.steps += 1;
        if self.done.len() != terminated.len() {
            self.done = vec![false; terminated.len()];
        }
        let newly = terminated.iter().zip(&self.done).any(|(&t, &d)| t && !d);
        self.done.copy_from_slice(terminated);
        self.failed |= newly;
        for (s, v) in self.sums.iter_mut().zip(values) {
            *s += v;
        }
        if self.failed {
            self.from_failure_steps += 1;
            for (s, v) in self.from_failure_sums.iter_mut().zip(values) {
                *s += v;
            }
        }
    }

    /// Steps pushed so far.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Whether an agent terminated during the episode.
    pub fn any_terminated(&self) -> bool {
        self.failed
    }

    /// The episode value of metric `i` (`None`: absent, see [`Aggregate`]). Means of an
    /// episode without steps are 0.
    pub fn value(&self, i: usize) -> Option<f64> {
        let mean = |s: f64, n: usize| if n == 0 { 0.0 } else { s / n as f64 };
        match self.aggregates[i] {
            Aggregate::Mean => Some(mean(self.sums[i], self.steps)),
            Aggregate::Sum => Some(self.sums[i]),
            Aggregate::MeanFromFirstTermination => self
                .failed
                .then(|| mean(self.from_failure_sums[i], self.from_failure_steps)),
        }
    }

    /// Every metric's episode value, in declaration order.
    pub fn values(&self) -> Vec<Option<f64>> {
        (0..self.sums.len()).map(|i| self.value(i)).collect()
    }
}

/// The mean over episodes of each metric's episode value, skipping absent values (`None` when
/// absent in every episode).
pub fn mean_over_episodes(episodes: &[Vec<Option<f64>>]) -> Vec<Option<f64>> {
    let n = episodes.first().map_or(0, Vec::len);
    (0..n)
        .map(|i| {
            let present: Vec<f64> = episodes.iter().filter_map(|e| e[i]).collect();
            (!present.is_empty()).then(|| present.iter().sum::<f64>() / present.len() as f64)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const M: [Metric; 3] = [
        Metric {
            name: "a",
            aggregate: Aggregate::Mean,
        },
        Metric {
            name: "b",
            aggregate: Aggregate::Sum,
        },
        Metric {
            name: "c",
            aggregate: Aggregate::MeanFromFirstTermination,
        },
    ];

    #[test]
    fn aggregates_follow_their_declaration() {
        let mut e = EpisodeMetrics::new(&M);
        e.push_values(&[false, false], &[1.0, 2.0, 10.0]);
        assert_eq!(e.values(), vec![Some(1.0), Some(2.0), None]);
        // agent 1 terminates at step 2: c is the mean of steps 2 and 3
        e.push_values(&[false, true], &[3.0, 4.0, 20.0]);
        e.push_values(&[false, true], &[5.0, 6.0, 40.0]);
        assert_eq!(e.values(), vec![Some(3.0), Some(12.0), Some(30.0)]);
        assert!(e.any_terminated());
        e.clear();
        assert_eq!(e.steps(), 0);
        assert_eq!(e.values(), vec![Some(0.0), Some(0.0), None]);
    }

    #[test]
    fn episode_means_skip_absent_values() {
        let m = mean_over_episodes(&[
            vec![Some(1.0), None],
            vec![Some(3.0), Some(5.0)],
            vec![Some(5.0), None],
        ]);
        assert_eq!(m, vec![Some(3.0), Some(5.0)]);
        assert_eq!(mean_over_episodes(&[vec![None]]), vec![None]);
    }
}
