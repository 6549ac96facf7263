//! [`Ppo`]'s checkpoint: every actor with its optimiser and shot generator, every critic with
//! its optimiser, the action-sampling and shuffle generators and the rollout recorded so far
//! (a rollout may span checkpoints) — each restored against the networks the learner was built
//! with.

use marl_env::TrainEnv;
use qpolicy::Policy;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::super::codec::{
    check_count, decode, encode, encode_into, restore_all_params, restore_params, restore_shots,
};
use super::{Ppo, Rollout};
use crate::TrainError;
use crate::algorithm::Persistence;
use crate::checkpoint::CheckpointError;
use crate::optim::Adam;

/// One network's checkpointed state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetState {
    /// Parameters.
    pub params: Vec<f64>,
    /// Adam state.
    pub adam: Adam,
    /// Its shot generator, when it samples (actors only).
    pub shots: Option<ChaCha8Rng>,
}

/// The whole checkpointed state (postcard).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PpoState {
    /// The actors.
    pub actors: Vec<NetState>,
    /// The critics.
    pub critics: Vec<NetState>,
    /// Every agent's action-sampling generator.
    pub explore: Vec<ChaCha8Rng>,
    /// The minibatch shuffle generator.
    pub shuffle: ChaCha8Rng,
    /// The rollout recorded since the last update.
    pub rollout: Rollout,
}

#[derive(Serialize)]
struct StateRef<'a> {
    actors: Vec<NetState>,
    critics: Vec<NetState>,
    explore: &'a [ChaCha8Rng],
    shuffle: &'a ChaCha8Rng,
    rollout: &'a Rollout,
}

fn net_state(net: &dyn Policy, adam: &Adam) -> NetState {
    NetState {
        params: net.params().to_vec(),
        adam: adam.clone(),
        shots: net.rng_state(),
    }
}

impl<P: Policy + Send> Ppo<P> {
    fn check_fits<E: TrainEnv>(&self, env: &E, s: &PpoState) -> Result<(), CheckpointError> {
        let d = self.dims;
        if (env.n_agents(), env.observation_dim(), env.state_dim())
            != (d.agents, d.obs_dim, d.state_dim)
        {
            return Err(CheckpointError::Shape(
                "the algorithm does not fit the environment's agents or dimensions".into(),
            ));
        }
        check_count("actors", s.actors.len(), self.actors.len())?;
        check_count("critics", s.critics.len(), self.critics.len())?;
        check_count("sampling generators", s.explore.len(), d.agents)?;
        let fresh = Rollout::new(self.rollout.centralised, d.agents);
        if s.rollout.centralised != fresh.centralised
            || s.rollout.tracks.len() != fresh.tracks.len()
            || s.rollout.agents.len() != fresh.agents.len()
        {
            return Err(CheckpointError::Shape(
                "the checkpoint's rollout does not fit the algorithm (ippo / mappo)".into(),
            ));
        }
        Ok(())
    }
}

impl<E: TrainEnv, P: Policy + Send> Persistence<E> for Ppo<P> {
    fn learns(&self) -> bool {
        true
    }

    fn save(&self, out: &mut Vec<u8>) -> Result<(), TrainError> {
        let actors = self
            .actors
            .iter()
            .map(|a| net_state(&a.net, &a.opt.adam))
            .collect();
        let critics = self
            .critics
            .iter()
            .map(|c| net_state(c.net.as_ref(), &c.opt.adam))
            .collect();
        encode_into(
            &StateRef {
                actors,
                critics,
                explore: &self.explore,
                shuffle: &self.shuffle,
                rollout: &self.rollout,
            },
            out,
        )
    }

    fn load(&mut self, bytes: &[u8], env: &E) -> Result<(), TrainError> {
        let s: PpoState = decode(bytes)?;
        self.check_fits(env, &s)?;
        for (a, ns) in self.actors.iter_mut().zip(s.actors) {
            restore_params(&mut a.net, &ns.params)?;
            a.opt.restore(ns.adam)?;
            restore_shots(&mut a.net, ns.shots)?;
        }
        for (c, ns) in self.critics.iter_mut().zip(s.critics) {
            restore_params(c.net.as_mut(), &ns.params)?;
            c.opt.restore(ns.adam)?;
            restore_shots(c.net.as_mut(), ns.shots)?;
        }
        self.explore = s.explore;
        self.shuffle = s.shuffle;
        self.rollout = s.rollout;
        Ok(())
    }

    fn save_policy(&self) -> Result<Vec<u8>, TrainError> {
        let actors: Vec<&[f64]> = self.actors.iter().map(|a| a.net.params()).collect();
        encode(&actors)
    }

    fn load_policy(&mut self, bytes: &[u8]) -> Result<(), TrainError> {
        let actors: Vec<Vec<f64>> = decode(bytes)?;
        let nets = self.actors.iter_mut().map(|a| &mut a.net);
        Ok(restore_all_params(nets, &actors, "actors")?)
    }
}
