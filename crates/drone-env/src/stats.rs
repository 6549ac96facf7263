//! Episode metrics ([`EpisodeStats`]), a whole-episode runner for controllers and an
//! [`EpisodeRecorder`] for per-step records.

use crate::api::{Step, StepInfo};
use crate::controller::Controller;
use crate::env::{DroneEnv, EnvError};
use crate::record::EpisodeRecord;
use serde::{Deserialize, Serialize};

/// Running episode metrics, accumulated step by step from `StepInfo` and rewards, so the same
/// accumulator serves scripted controllers and learned policies.
///
/// Episode values are means over the `T` states after steps `1..=T` (the reset state is not a
/// step).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStats {
    /// Steps pushed so far.
    pub steps: usize,
    /// Σ_t support rate.
    pub support_sum: f64,
    /// Σ_t QoS.
    pub qos_sum: f64,
    /// Σ_t (mean reward over the drones alive at step t).
    pub cumulative_reward: f64,
    /// Step of the first failure, if any.
    pub first_failure_step: Option<usize>,
    /// Σ support rate over the steps from the first failure (inclusive) on.
    pub post_failure_support_sum: f64,
    /// Number of steps from the first failure (inclusive) on.
    pub post_failure_steps: usize,
}

impl EpisodeStats {
    /// Adds one step: `info` and `rewards` of the `Step` it returned (one reward per drone;
    /// failed drones are the ones listed in `info.failed`).
    pub fn push(&mut self, info: &StepInfo, rewards: &[f64]) {
        self.steps += 1;
        self.support_sum += info.metrics.support_rate;
        self.qos_sum += info.metrics.qos;
        let (mut sum, mut alive) = (0.0, 0usize);
        for (i, r) in rewards.iter().enumerate() {
            if !info.failed.contains(&i) {
                sum += r;
                alive += 1;
            }
        }
        if alive > 0 {
            self.cumulative_reward += sum / alive as f64;
        }
        if self.first_failure_step.is_none() && !info.newly_failed.is_empty() {
            self.first_failure_step = Some(info.t);
        }
        if self.first_failure_step.is_some() {
            self.post_failure_support_sum += info.metrics.support_rate;
            self.post_failure_steps += 1;
        }
    }

    /// Mean support rate over the steps pushed (0 before any).
    pub fn mean_support_rate(&self) -> f64 {
        mean(self.support_sum, self.steps)
    }

    /// Mean QoS over the steps pushed (0 before any).
    pub fn mean_qos(&self) -> f64 {
        mean(self.qos_sum, self.steps)
    }

    /// Mean support rate from the first failure step `s` to the last step pushed; `None` when
    /// no drone failed.
    pub fn post_failure_support(&self) -> Option<f64> {
        self.first_failure_step
            .map(|_| mean(self.post_failure_support_sum, self.post_failure_steps))
    }
}

fn mean(sum: f64, n: usize) -> f64 {
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// Runs one whole episode: `env.reset(seed)`, `controller.reset`, then steps until truncation.
pub fn run_episode(
    env: &mut DroneEnv,
    controller: &mut dyn Controller,
    seed: Option<u64>,
) -> Result<EpisodeStats, EnvError> {
    env.reset(seed);
    controller.reset(env);
    let mut stats = EpisodeStats::default();
    let (mut actions, mut step) = (Vec::with_capacity(env.n_agents()), Step::default());
    while !env.is_truncated() {
        controller.actions_into(env, &mut actions);
        env.step_into(&actions, &mut step)?;
        stats.push(&step.info, &step.rewards);
    }
    Ok(stats)
}

/// [`run_episode`], also recording every frame `t = 0..=T`.
pub fn run_episode_recorded(
    env: &mut DroneEnv,
    controller: &mut dyn Controller,
    seed: Option<u64>,
) -> Result<(EpisodeStats, EpisodeRecord), EnvError> {
    env.reset(seed);
    controller.reset(env);
    let mut recorder = EpisodeRecorder::new(env, seed);
    let mut stats = EpisodeStats::default();
    let (mut actions, mut step) = (Vec::with_capacity(env.n_agents()), Step::default());
    while !env.is_truncated() {
        controller.actions_into(env, &mut actions);
        env.step_into(&actions, &mut step)?;
        stats.push(&step.info, &step.rewards);
        recorder.push(env);
    }
    Ok((stats, recorder.finish()))
}

/// Builds an [`EpisodeRecord`]: create it right after `reset` (records frame `t = 0`), call
/// [`EpisodeRecorder::push`] after every `step`.
#[derive(Debug, Clone)]
pub struct EpisodeRecorder {
    record: EpisodeRecord,
}

impl EpisodeRecorder {
    /// Starts a record from the environment's current (reset) state.
    pub fn new(env: &DroneEnv, seed: Option<u64>) -> Self {
        Self {
            record: EpisodeRecord {
                world: env.world_info(),
                seed,
                frames: vec![env.frame()],
            },
        }
    }

    /// Appends the current state as a frame.
    pub fn push(&mut self, env: &DroneEnv) {
        self.record.frames.push(env.frame());
    }

    /// The record so far.
    pub fn record(&self) -> &EpisodeRecord {
        &self.record
    }

    /// The finished record.
    pub fn finish(self) -> EpisodeRecord {
        self.record
    }
}
