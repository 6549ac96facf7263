//! The drone environment's side of the [`marl_env`] contract: its per-step information, its
//! declared metrics, and the [`MultiAgentEnv`] / [`TrainEnv`] implementations for
//! [`DroneEnv`].

use marl_env::{Aggregate, Metric, ScriptedController};
pub use marl_env::{MultiAgentEnv, TrainEnv};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::controller::{Controller, Greedy, GreedyReplan, RandomController};
use crate::env::{ACTION_COUNT, DroneEnv, EnvError};
use crate::record::EpisodeRecord;
use crate::scenario::{StartLayout, UserLayout};
use crate::stats::EpisodeRecorder;

/// Per-step metrics of the drone environment (each in [0, 1] except the rate and overlap).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StepMetrics {
    /// served users / M.
    pub support_rate: f64,
    /// (1/M) Σ_m q_m over all users (unserved count 0); also the team reward.
    pub qos: f64,
    /// mean q_m over served users (0 when none is served).
    pub served_qos: f64,
    /// mean R_m in Gbit/s over served users (0 when none is served).
    pub mean_rate_gbps: f64,
    /// number of alive drone pairs closer than `link.overlap_distance_m` (default 50 m).
    pub coverage_overlap: usize,
}

/// What a step reports besides observations and rewards.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// The step counter after this step (1..=T).
    pub t: usize,
    /// Metrics of the state after the move.
    pub metrics: StepMetrics,
    /// Drones that failed at this step (took effect at its start).
    pub newly_failed: Vec<usize>,
    /// Every drone failed so far in this episode, in id order.
    pub failed: Vec<usize>,
    /// Per drone: its move was clipped at the area's edge.
    pub boundary_hit: Vec<bool>,
    /// Per drone: closer than `d_min` to another alive drone after the move.
    pub collision: Vec<bool>,
}

/// The result of one `step` call: observations (a failed drone's row is all zeros), rewards
/// (0 for a failed drone), `terminated` (= failed), `truncated` (the time limit) and the
/// [`StepInfo`].
pub type Step = marl_env::Step<StepInfo>;

/// The drone environment's metrics, in declaration order (ENVIRONMENT.md, "Metrics").
pub const METRICS: [Metric; 5] = [
    Metric {
        name: "support_rate",
        aggregate: Aggregate::Mean,
    },
    Metric {
        name: "qos",
        aggregate: Aggregate::Mean,
    },
    // Σ_t of the mean reward over the drones alive after step t
    Metric {
        name: "reward",
        aggregate: Aggregate::Sum,
    },
    Metric {
        name: "mean_rate_gbps",
        aggregate: Aggregate::Mean,
    },
    // the support rate from the first failure on
    Metric {
        name: "post_failure_support",
        aggregate: Aggregate::MeanFromFirstTermination,
    },
];

/// The scripted baselines, by the names a run's policy may give.
pub const SCRIPTED: [&str; 3] = ["random", "greedy", "greedy_replan"];

/// The mean reward of the drones alive after the step (0 when none is).
fn team_reward(info: &StepInfo, rewards: &[f64]) -> f64 {
    let (mut sum, mut alive) = (0.0, 0usize);
    for (i, r) in rewards.iter().enumerate() {
        if !info.failed.contains(&i) {
            sum += r;
            alive += 1;
        }
    }
    if alive > 0 { sum / alive as f64 } else { 0.0 }
}

impl MultiAgentEnv for DroneEnv {
    type Error = EnvError;
    type Info = StepInfo;

    fn n_agents(&self) -> usize {
        DroneEnv::n_agents(self)
    }

    fn observation_dim(&self) -> usize {
        DroneEnv::observation_dim(self)
    }

    fn action_count(&self) -> usize {
        ACTION_COUNT
    }

    fn state_dim(&self) -> usize {
        DroneEnv::state_dim(self)
    }

    fn reset(&mut self, seed: Option<u64>) -> (Vec<f64>, StepInfo) {
        DroneEnv::reset(self, seed)
    }

    fn step(&mut self, actions: &[usize]) -> Result<Step, EnvError> {
        DroneEnv::step(self, actions)
    }

    fn step_into(&mut self, actions: &[usize], out: &mut Step) -> Result<(), EnvError> {
        DroneEnv::step_into(self, actions, out)
    }

    fn state(&self) -> Vec<f64> {
        DroneEnv::state(self)
    }

    fn alive(&self) -> &[bool] {
        DroneEnv::alive(self)
    }

    fn metric_specs(&self) -> &'static [Metric] {
        &METRICS
    }

    fn metric_values(&self, step: &Step, out: &mut [f64]) {
        let m = &step.info.metrics;
        out.copy_from_slice(&[
            m.support_rate,
            m.qos,
            team_reward(&step.info, &step.rewards),
            m.mean_rate_gbps,
            m.support_rate,
        ]);
    }

    fn training_metrics(&self) -> Vec<&'static str> {
        vec!["reward", "support_rate", "qos", "mean_rate_gbps"]
    }

    fn evaluation_metrics(&self) -> Vec<&'static str> {
        vec!["support_rate", "qos", "reward", "post_failure_support"]
    }

    fn deterministic_reset(&self) -> bool {
        let sc = self.scenario();
        let m = &sc.malfunction;
        sc.users.layout != UserLayout::PerEpisode
            && sc.users.speed == 0.0
            && sc.drones.start != StartLayout::Random
            && (m.prob == 0.0 || !m.events.is_empty())
    }

    fn transition_on_termination(&self) -> bool {
        // a drone that fails at step s never took its step-s action (ENVIRONMENT.md)
        false
    }
}

/// A drone-environment [`Controller`] as a [`ScriptedController`] (and whether it is
/// deterministic).
struct Scripted(Box<dyn Controller + Send>, bool);

impl ScriptedController<DroneEnv> for Scripted {
    fn is_deterministic(&self) -> bool {
        self.1
    }
    fn reset(&mut self, env: &DroneEnv) {
        self.0.reset(env);
    }
    fn actions_into(&mut self, env: &DroneEnv, out: &mut Vec<usize>) {
        self.0.actions_into(env, out);
    }
}

impl TrainEnv for DroneEnv {
    type Record = EpisodeRecord;

    fn rng_state(&self) -> ChaCha8Rng {
        DroneEnv::rng_state(self)
    }

    fn set_rng_state(&mut self, rng: ChaCha8Rng) {
        DroneEnv::set_rng_state(self, rng);
    }

    fn start_record(&self, seed: Option<u64>) -> EpisodeRecord {
        EpisodeRecorder::new(self, seed).finish()
    }

    fn push_frame(&self, record: &mut EpisodeRecord) {
        record.frames.push(self.frame());
    }

    fn scripted_names() -> &'static [&'static str] {
        &SCRIPTED
    }

    fn scripted(name: &str, seed: u64) -> Option<Box<dyn ScriptedController<Self>>> {
        let (c, deterministic): (Box<dyn Controller + Send>, bool) = match name {
            "random" => (Box::new(RandomController::new(seed)), false),
            "greedy" => (Box::new(Greedy::new()), true),
            "greedy_replan" => (Box::new(GreedyReplan::new()), true),
            _ => return None,
        };
        Some(Box::new(Scripted(c, deterministic)))
    }
}
