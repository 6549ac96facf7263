//! [`trained_quantum_actor`]: the trained Q-policy of one agent of a finished quantum run —
//! any of the learners that act with one quantum network per agent (the paper's loop, QMACN's
//! actors, VDN's and QMIX's agent networks, IPPO's and MAPPO's actors) — read back from the
//! run folder's final checkpoint with the run's own configuration: what `cargo xtask export`
//! and Python's `QuantumPolicy.from_run` start from.
//!
//! Every learner saves its final policy the same way (one flat parameter vector per acting
//! network, `Algorithm::save_policy`). With `train.share_parameters` (VDN, QMIX, IPPO, MAPPO)
//! there is one network for all agents and its input is the observation followed by the agent's
//! one-hot ([`TrainedActor::inputs`] appends it).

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
    /// The run trained no quantum network that acts.
    #[error(
        "{} trained no quantum actor (policy {policy}, train.algorithm {algorithm}): only runs \
         whose agents act with the quantum network are read",
        dir.display()
    )]
    NotQuantum {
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

/// One agent's trained quantum network and what it is fed.
#[derive(Debug, Clone)]
pub struct TrainedActor {
    /// The network with its trained parameters; its inputs are [`TrainedActor::inputs`].
    pub policy: qpolicy::QuantumPolicy,
    /// The learner that trained it.
    pub algorithm: AlgorithmKind,
    /// The agent.
    pub agent: usize,
    /// With a shared network (`train.share_parameters`), the agent count: the network's input
    /// is the observation followed by the agent's one-hot of this length.
    pub one_hot: Option<usize>,
}

impl TrainedActor {
    /// The network's input for one observation of this agent: the observation, then, with a
    /// shared network, the agent's one-hot.
    pub fn inputs(&self, obs: &[f64]) -> Vec<f64> {
        let mut row = obs.to_vec();
        if let Some(n) = self.one_hot {
            row.extend((0..n).map(|i| if i == self.agent { 1.0 } else { 0.0 }));
        }
        row
    }
}

/// Agent `agent`'s trained network of the finished quantum run in `run_dir`: the run's
/// `[policy.quantum]` configuration and input size, with the final checkpoint's parameters.
pub fn trained_quantum_actor(run_dir: &Path, agent: usize) -> Result<TrainedActor, ActorError> {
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
        algorithm,
    } = spec.what
    else {
        return Err(ActorError::NotQuantum {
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
    // every learner's final policy: the flat parameters of each acting network
    let nets: Vec<Vec<f64>> = postcard::from_bytes(&policy)
        .map_err(|e| not_a_run(&format!("the final policy does not decode: {e}")))?;
    let agents = cfg.env.drones.count;
    if agent >= agents {
        return Err(ActorError::Agent { agent, agents });
    }
    let one_hot = cfg.train.share_parameters.then_some(agents);
    let net = if one_hot.is_some() { 0 } else { agent };
    let params = nets
        .get(net)
        .ok_or_else(|| not_a_run(&format!("the final policy holds {} networks", nets.len())))?;
    let (obs_dim, actions) = cfg.dims();
    let inputs = obs_dim + one_hot.unwrap_or(0);
    let mut actor =
        qpolicy::QuantumPolicy::with_params_zero(cfg.policy.quantum.clone(), inputs, actions)
            .map_err(TrainError::from)?;
    qpolicy::Policy::set_params(&mut actor, params).map_err(TrainError::from)?;
    Ok(TrainedActor {
        policy: actor,
        algorithm,
        agent,
        one_hot,
    })
}
