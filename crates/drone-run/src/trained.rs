//! [`trained_quantum_actor`]: the trained Q-policy of one agent of a finished QMDRL run, read
//! back from the run folder's final checkpoint with the run's own configuration — what
//! `cargo xtask export` and Python's `QuantumPolicy.from_run` start from.

use std::path::{Path, PathBuf};

use trainer::checkpoint::{self, Body};
use trainer::{AlgorithmKind, RunDir, TrainError};

use crate::{Network, PolicyKind, RunConfig, RunWhat};

/// Why a run's actor could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    /// The folder, its configuration or its checkpoint could not be read.
    #[error(transparent)]
    Run(#[from] TrainError),
    /// The run trained no quantum actor this reader knows.
    #[error(
        "{} is not a quantum QMDRL run (policy {policy}, train.algorithm {algorithm}): only the \
         quantum actors of QMDRL runs are read",
        dir.display()
    )]
    NotQuantumQmdrl {
        /// The run folder.
        dir: PathBuf,
        /// The run's policy name.
        policy: String,
        /// The run's algorithm.
        algorithm: String,
    },
    /// The run has not finished training.
    #[error("{} has not finished training (its checkpoint holds no final policy)", dir.display())]
    NotFinished {
        /// The run folder.
        dir: PathBuf,
    },
    /// No such agent.
    #[error("agent {agent} is out of range: the run has {agents} agents")]
    Agent {
        /// The agent asked for.
        agent: usize,
        /// The run's agent count.
        agents: usize,
    },
}

/// Agent `agent`'s trained actor of the finished QMDRL quantum run in `run_dir`: the run's
/// `[policy.quantum]` configuration and dimensions, with the final checkpoint's parameters.
pub fn trained_quantum_actor(
    run_dir: &Path,
    agent: usize,
) -> Result<qpolicy::QuantumPolicy, ActorError> {
    let dir = RunDir::new(run_dir);
    let not_a_run = |reason: &str| TrainError::NotARun {
        dir: run_dir.to_path_buf(),
        reason: reason.into(),
    };
    let id = dir
        .read_identity()?
        .ok_or_else(|| not_a_run("not a run folder (no config.toml)"))?;
    let cfg = RunConfig::load(&dir.config_path(), &[]).map_err(TrainError::from)?;
    let policy: PolicyKind = id.policy.parse().map_err(TrainError::from)?;
    let spec = cfg.resolve(policy).map_err(TrainError::from)?;
    let RunWhat::Learned {
        network: Network::Quantum,
        algorithm: AlgorithmKind::Qmdrl,
    } = spec.what
    else {
        return Err(ActorError::NotQuantumQmdrl {
            dir: run_dir.to_path_buf(),
            policy: id.policy,
            algorithm: cfg.train.algorithm.name().into(),
        });
    };
    let bytes = dir
        .read_optional(&dir.checkpoint_path())?
        .ok_or_else(|| not_a_run("no checkpoint"))?;
    let Body::Final { policy, .. } = checkpoint::decode(&bytes, Some(&id))
        .map_err(TrainError::from)?
        .1
    else {
        return Err(ActorError::NotFinished {
            dir: run_dir.to_path_buf(),
        });
    };
    // the QMDRL trainer's final policy: every agent's flat actor parameters
    let actors: Vec<Vec<f64>> = postcard::from_bytes(&policy)
        .map_err(|e| not_a_run(&format!("the final policy does not decode: {e}")))?;
    let params = actors.get(agent).ok_or(ActorError::Agent {
        agent,
        agents: actors.len(),
    })?;
    let (obs_dim, actions) = cfg.dims();
    let mut actor =
        qpolicy::QuantumPolicy::with_params_zero(cfg.policy.quantum.clone(), obs_dim, actions)
            .map_err(TrainError::from)?;
    qpolicy::Policy::set_params(&mut actor, params).map_err(TrainError::from)?;
    Ok(actor)
}
