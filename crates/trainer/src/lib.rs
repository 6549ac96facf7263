//! `trainer`: where the environment and the agents meet.
//!
//! A run is an epoch loop ([`run`]) that drives phases only — play a training episode, log it,
//! evaluate (training layout and held-out environments) when due, log timing, report
//! progress, checkpoint — over any environment `E: `[`TrainEnv`] (from `marl-env`) and any
//! [`Algorithm`] ([`algorithm`]): [`Qmdrl`] (the paper's independent ε-greedy Q-learners with
//! replay, TD loss, Adam, clipping and target actors over any `qpolicy::Policy`), `Qmacn`
//! (quantum actors with a centralised critic), `ValueMix` (VDN and QMIX), `Ppo` (IPPO and
//! MAPPO) or a [`ScriptedAlgorithm`]. The environment
//! declares its metrics and the algorithm its statistics; the CSV columns, TensorBoard tags and
//! summaries come from those declarations.
//!
//! Entry points:
//! - [`train`]`(RunSetup, env, eval_envs, &mut dyn Algorithm<E>, RunOptions, recorders)`: any
//!   environment, any algorithm or policy → [`RunOutcome::Finished`]`(RunSummary)` or
//!   [`RunOutcome::Interrupted`]; [`evaluate_saved`] (a saved run evaluated again);
//! - [`config`]: the `[train]` section ([`TrainConfig`]), [`AlgorithmKind`], QMACN's
//!   [`QmacnConfig`], VDN's and QMIX's [`VdnConfig`] and [`QmixConfig`], IPPO's and MAPPO's
//!   [`PpoConfig`], and [`config::load_layered`] (defaults ← file ← [`Override`]s, errors
//!   naming file, key and line) for an application's whole configuration;
//! - [`finished_summary`], [`RunSummary::load`], [`read_metrics`], [`read_eval`],
//!   [`load_episodes`]; the [`Recorder`] trait with [`CsvRecorder`] and [`MemoryRecorder`].
//!
//! The drone application (its configuration, building the environment, policies and
//! algorithms, one run as the command line does it) is the `drone-run` crate; `trainer`
//! depends on no environment.
//!
//! What it is not: it never asks whether a policy is quantum or classical (learning rates come
//! from the policy configuration), and it knows no file format beyond its own run folder,
//! which only [`output`] writes. TensorBoard lives in `viz`, as another [`Recorder`].
//!
//! Invariants it owns:
//! - a run is a pure function of (configuration, policy, seed): `metrics.csv` and `eval.csv`
//!   are byte-identical whatever the thread count (every drone draws from its own stream,
//!   updates of different agents are independent, and reductions run in agent order);
//! - a resumed run writes the same `metrics.csv`, `eval.csv` and final parameters as a run
//!   never interrupted; checkpoints are written atomically and the latest two are kept
//!   (a resume falls back to the older one, saying so, when the newer is corrupted or its logs
//!   lost rows); a log shorter than its checkpoint recorded is an error, never a shorter file;
//! - a corrupted checkpoint or one of another run is refused; a folder holding another run
//!   is never written into; a non-finite loss, gradient or parameter stops the run with an
//!   error naming the epoch and the agent, leaving the last good checkpoint in place;
//! - `timing.csv` and `summary.json`'s wall-time fields are the only non-deterministic outputs.
#![warn(missing_docs)]

pub mod algorithm;
pub mod checkpoint;
pub mod config;
pub mod loss;
pub mod optim;
pub mod output;
pub mod provenance;
pub mod recorder;
pub mod run;

use std::path::PathBuf;

pub use algorithm::{
    Algorithm, Decision, DecisionRecord, EpisodeStart, Experience, Mode, Persistence, Qmdrl,
    ScriptedAlgorithm, Statistic, Threads, ValueKind, controller_seed,
};
pub use checkpoint::CheckpointError;
pub use config::{
    AlgorithmKind, ConfigError, CriticNetwork, Override, PpoConfig, PpoCriticConfig, QmacnConfig,
    QmacnCriticConfig, QmixConfig, TrainConfig, VdnConfig,
};
pub use loss::Loss;
pub use marl_env::{self, MultiAgentEnv, ScriptedController, TrainEnv};
pub use optim::{Adam, AdamConfig, TargetUpdate};
pub use output::{
    CsvError, CsvRecorder, Deployed, LOCK_FILE, PID_FILE, Row, RunDir, RunIdentity, RunLock,
    load_decisions, load_episodes, read_deployed, read_eval, read_metrics, write_deployed,
    write_eval_under,
};
pub use recorder::{MemoryRecorder, Recorder, RecorderError};
#[cfg(feature = "failpoints")]
pub use run::TestHooks;
pub use run::{
    EvalEnvs, EvalReport, HeldOutSummary, Progress, ProgressFn, RunOptions, RunOutcome, RunSetup,
    RunSummary, Schedule, evaluate_saved, evaluation_seeds, finished_summary, train,
};

impl TrainError {
    /// Wrap any environment's error.
    pub fn environment(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        TrainError::Environment(Box::new(e))
    }
}

impl From<std::convert::Infallible> for TrainError {
    fn from(e: std::convert::Infallible) -> Self {
        match e {}
    }
}

/// Errors of a training run.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// A CSV file does not read as it must (a parse error with its line, or a log that lost
    /// rows its checkpoint counted).
    #[error(transparent)]
    Csv(#[from] output::CsvError),
    /// Every checkpoint of the run folder was refused (`state.bin` and `previous.bin`).
    #[error("{}: no usable checkpoint: {}", dir.display(), reasons.join("; "))]
    NoUsableCheckpoint {
        /// The run folder.
        dir: PathBuf,
        /// Each checkpoint and why it was refused.
        reasons: Vec<String>,
    },
    /// A checkpoint was refused.
    #[error("checkpoint refused: {0}")]
    Checkpoint(#[from] CheckpointError),
    /// The folder holds a different run.
    #[error("{} holds another run: its {field} is `{found}`, this run's is `{expected}`", dir.display())]
    OtherRun {
        /// The folder.
        dir: PathBuf,
        /// Which identity field differs.
        field: &'static str,
        /// The folder's value.
        found: String,
        /// This run's value.
        expected: String,
    },
    /// The folder already holds this run and resuming was not asked for.
    #[error("{} already holds this run; resume it (--resume) or choose another folder", dir.display())]
    RunExists {
        /// The folder.
        dir: PathBuf,
    },
    /// Another live process holds the run folder's advisory lock (the kernel releases it when
    /// that process exits, however it exits, so it is never left behind by a crash).
    #[error(
        "{} is in use by another process ({holder}); wait for it to finish or stop it",
        lock.parent().unwrap_or(lock).display()
    )]
    Locked {
        /// The lock file (`RUN_DIR/run.lock`).
        lock: PathBuf,
        /// Its content (`pid N`), naming the holder.
        holder: String,
    },
    /// The pid file standing in for the lock where the file system refuses advisory locks
    /// exists: another process uses the folder, or one that was killed left it behind.
    #[error(
        "{} exists: the run folder is in use by another process ({holder}) — this file system \
         refuses advisory locks, so a pid file stands in for the lock; if that process is no \
         longer running (it crashed), delete {} and retry",
        lock.display(),
        lock.display()
    )]
    PidFileExists {
        /// The pid file (`RUN_DIR/run.pid`).
        lock: PathBuf,
        /// Its content (`pid N`), naming the holder.
        holder: String,
    },
    /// The folder is not (or not yet) a run folder.
    #[error("{}: {reason}", dir.display())]
    NotARun {
        /// The folder.
        dir: PathBuf,
        /// Why.
        reason: String,
    },
    /// A loss, gradient or parameter became non-finite.
    #[error(
        "non-finite {what} ({value}) at epoch {epoch}, agent {agent}; the last good checkpoint is kept"
    )]
    NonFinite {
        /// Epoch.
        epoch: usize,
        /// Agent index (the drone id without parameter sharing).
        agent: usize,
        /// What: `TD loss`, `gradient norm` or `parameter`.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// Another environment failed (implement `From<YourError> for TrainError` with
    /// [`TrainError::environment`]).
    #[error("environment: {0}")]
    Environment(Box<dyn std::error::Error + Send + Sync>),
    /// A policy failed.
    #[error(transparent)]
    Policy(#[from] qpolicy::PolicyError),
    /// Agents or buffers failed.
    #[error(transparent)]
    Mdrl(#[from] mdrl::MdrlError),
    /// A recorder failed.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    /// An argument of a library call is out of range.
    #[error("`{argument}` is {found}: expected {expected}")]
    InvalidArgument {
        /// The argument.
        argument: &'static str,
        /// What is accepted.
        expected: &'static str,
        /// The value given.
        found: String,
    },
    /// The thread pool could not be built.
    #[error("cannot build the thread pool: {0}")]
    Threads(String),
}
