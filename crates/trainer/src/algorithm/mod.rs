//! Training algorithms behind one trait: what acting, storing and learning *are*.
//!
//! The epoch loop ([`crate::run`]) drives episodes, logging, evaluation and checkpoints; an
//! [`Algorithm`] owns everything else: its networks, buffers, optimisers and generators, the
//! per-epoch statistics it reports (declared by name, like an environment's metrics), its
//! parameter counts, and its checkpoint state (its own serialisable bytes). Adding an
//! algorithm means one module here and one configuration section.
//!
//! - [`Qmdrl`]: the paper's independent ε-greedy Q-learners (TRAINING.md), any [`qpolicy::Policy`];
//! - [`Qmacn`]: QMACN.md's per-drone actors trained on-policy against one centralised critic
//!   of the global state, any [`qpolicy::Policy`] as actors;
//! - [`ValueMix`]: VDN and QMIX (MARL.md), per-agent Q-networks of any [`qpolicy::Policy`]
//!   trained on the team reward through the sum of their values or a monotonic mixer;
//! - [`Ppo`]: IPPO and MAPPO (MARL.md), PPO-clip actors of any [`qpolicy::Policy`] with
//!   per-agent critics on the observations or one centralised critic on `state()`;
//! - [`ScriptedAlgorithm`]: an environment's scripted baseline, which learns nothing.
//!
//! The learner toolkit they share: one optimiser step
//! ([`crate::optim::Optimiser`]: clip, finite norm, Adam, finite parameters, the error it
//! reports), one dispatch of per-agent work ([`Threads`]), one checkpoint codec for networks,
//! optimiser states and shot generators (`codec`: [`restore_params`], [`restore_shots`], …),
//! and one stream table ([`mdrl::streams`]).

mod codec;
mod ppo;
mod qmacn;
mod qmdrl;
mod scripted;
mod threads;
mod valuemix;

pub use codec::{check_count, restore_all_params, restore_params, restore_shots, seed_shots};
pub use ppo::{
    ActorBatch, ActorLoss as PpoActorLoss, ActorNet, ActorWork as PpoActorWork, AgentRows,
    Centralised, CriticBatch, CriticNet, GaeInputs, Ppo, PpoKind, PpoSettings, PpoState,
    Rollout as PpoRollout, Track, ValueLoss, actor_loss as ppo_actor_loss, critic_inputs,
    critic_loss as ppo_critic_loss, gae, ppo_critic,
};
pub use qmacn::{
    ActorLoss, ActorWork, AgentSteps, Critic, CriticWork, Profile, Qmacn, QmacnSettings,
    QmacnState, Rollout, actor_loss, critic_backward, mlp_critic, target_values, td_errors,
    team_reward,
};
pub use qmdrl::{AgentState, Qmdrl, QmdrlSettings};
pub use qpolicy::{QuantumCritic, QuantumCriticConfig};
pub use scripted::{ScriptedAlgorithm, controller_seed};
pub use threads::Threads;
pub use valuemix::{
    AgentNet, Dims, Hypernet, JointBatch, JointReplay, JointTransition, Mixer, Shape, ValueMix,
    ValueMixKind, ValueMixSettings, ValueMixState,
};

use marl_env::{Step, TrainEnv};
pub use mdrl::{Decision, DecisionRecord, ValueKind};
use qpolicy::ParamCount;

use crate::TrainError;

/// A per-epoch training statistic an algorithm reports: its `metrics.csv` column and its
/// TensorBoard tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Statistic {
    /// Column name (`td_loss`, …).
    pub name: &'static str,
    /// TensorBoard tag (`losses/td`, …); non-finite values are not sent.
    pub tag: &'static str,
}

/// How an episode is played.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// A training episode (exploration on).
    Train,
    /// An evaluation episode (greedy).
    Evaluate,
}

/// Which episode is starting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpisodeStart {
    /// Training episode of epoch `epoch` of `epochs`.
    Training {
        /// The epoch (0-based).
        epoch: usize,
        /// Epochs of the run.
        epochs: usize,
    },
    /// An evaluation episode; `seed` is the seed its environment was reset with.
    Evaluation {
        /// The episode's reset seed.
        seed: u64,
    },
}

/// What the loop hands an algorithm after every training step.
#[derive(Debug)]
pub struct Experience<'a, I> {
    /// Observations before the step (row-major).
    pub obs: &'a [f64],
    /// The actions taken.
    pub actions: &'a [usize],
    /// Which agents were alive before the step.
    pub alive_before: &'a [bool],
    /// The step.
    pub step: &'a Step<I>,
    /// The current epoch.
    pub epoch: usize,
    /// Training steps of the run so far, this one included.
    pub steps_total: u64,
    /// Whether an agent the step terminates still yields a transition
    /// ([`marl_env::MultiAgentEnv::transition_on_termination`]).
    pub store_terminal: bool,
}

/// A training algorithm for environment `E`: what the epoch loop asks of it (acting, storing
/// and learning, and what it reports); what it keeps across an interruption is its
/// [`Persistence`].
pub trait Algorithm<E: TrainEnv>: Persistence<E> {
    /// The configuration name (`qmdrl`, or the scripted controller's name).
    fn name(&self) -> &str;
    /// The statistics [`Algorithm::end_epoch`] reports, in column order.
    fn statistics(&self) -> &'static [Statistic];
    /// Whether its evaluation actions are a function of the observations alone (greedy
    /// networks, deterministic controllers): with an environment whose resets are
    /// deterministic too, one evaluation episode stands for all.
    fn deterministic_evaluation(&self) -> bool;
    /// Parameter counts of its networks by role (e.g. `("actor", …)`), for one agent.
    fn param_counts(&self) -> Vec<(String, ParamCount)>;
    /// Number of networks per role (agents; 1 with parameter sharing).
    fn networks(&self) -> usize;
    /// Called after every environment reset.
    fn begin_episode(&mut self, env: &E, start: EpisodeStart);
    /// One action per agent for the observations `obs`; with `decisions`, also every alive
    /// agent's choice described there (cleared first; one per alive agent, id order), from the
    /// same forward pass — the same actions and the same randomness either way. An algorithm
    /// whose [`Algorithm::decision_values`] is `None` leaves it empty.
    fn act(
        &mut self,
        env: &E,
        obs: &[f64],
        mode: Mode,
        actions: &mut Vec<usize>,
        decisions: Option<&mut Vec<Decision>>,
    ) -> Result<(), TrainError>;
    /// What the values of its [`Decision`]s are; `None` (the default) for an algorithm that
    /// describes no decisions (a scripted controller), whose episodes get no decision record.
    fn decision_values(&self) -> Option<ValueKind> {
        None
    }
    /// After every training step: store and learn.
    fn observe(&mut self, env: &E, experience: &Experience<'_, E::Info>) -> Result<(), TrainError>;
    /// The epoch's statistics (one per [`Algorithm::statistics`], NaN for "none"), resetting
    /// the running sums.
    fn end_epoch(&mut self) -> Vec<f64>;
}

/// What an algorithm keeps: its full training state for checkpoints (resuming from it gives
/// the run that was never interrupted) and the part that acting greedily needs once training
/// is over. An algorithm that learns nothing keeps nothing.
pub trait Persistence<E: TrainEnv> {
    /// Whether it learns, so has a state to keep (writes checkpoints); scripted controllers
    /// do not.
    fn learns(&self) -> bool;
    /// Appends the full training state (networks, optimisers, buffers, generators) to `out`
    /// (a buffer the caller reuses between checkpoints, so a state of tens of megabytes is not
    /// allocated anew each time).
    fn save(&self, out: &mut Vec<u8>) -> Result<(), TrainError>;
    /// Restore [`Persistence::save`]'s state; `env` is the restored training environment, for
    /// shape checks.
    fn load(&mut self, bytes: &[u8], env: &E) -> Result<(), TrainError>;
    /// What acting greedily needs (the final checkpoint of a finished run).
    fn save_policy(&self) -> Result<Vec<u8>, TrainError>;
    /// Restore [`Persistence::save_policy`]'s state.
    fn load_policy(&mut self, bytes: &[u8]) -> Result<(), TrainError>;
}
