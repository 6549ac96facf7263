//! The multi-agent environment trait (PettingZoo "parallel" conventions) that `trainer` drives.

use serde::{Deserialize, Serialize};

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

/// The result of one `step` call, one entry per agent in id order. `Step::default()` is an
/// empty buffer for [`MultiAgentEnv::step_into`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Step {
    /// Row-major `n_agents × observation_dim` (a failed drone's row is all zeros).
    pub observations: Vec<f64>,
    /// One reward per agent (0 for a failed drone).
    pub rewards: Vec<f64>,
    /// Terminal flags (never set by the time limit).
    pub terminated: Vec<bool>,
    /// Time-limit flags.
    pub truncated: Vec<bool>,
    /// Metrics, failures, boundary and collision flags.
    pub info: StepInfo,
}

/// A multi-agent environment with a discrete action set shared by every agent.
pub trait MultiAgentEnv {
    /// The environment's error type (bad actions and the like).
    type Error: std::error::Error + Send + Sync + 'static;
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
    /// reset state (`t = 0`).
    fn reset(&mut self, seed: Option<u64>) -> (Vec<f64>, StepInfo);
    /// Advance every agent by one action.
    fn step(&mut self, actions: &[usize]) -> Result<Step, Self::Error>;
    /// [`Self::step`] writing into `out` (every field overwritten), so an implementation can
    /// reuse its vectors and step without allocating. The default calls `step`; on error `out`
    /// is left unchanged.
    fn step_into(&mut self, actions: &[usize], out: &mut Step) -> Result<(), Self::Error> {
        *out = self.step(actions)?;
        Ok(())
    }
    /// The global state for centralised training.
    fn state(&self) -> Vec<f64>;
    /// Which agents are alive.
    fn alive(&self) -> &[bool];
}
