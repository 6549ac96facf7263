//! [`ValueMix`]'s checkpoint: every network with its target, optimiser and shot generators,
//! the mixer, the joint replay buffer with its generator, the exploration generators and the
//! update count — each restored against the networks the learner was built with.

use marl_env::TrainEnv;
use qpolicy::Policy;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::super::codec::{
    check_count, decode, encode, encode_into, restore_all_params, restore_params, restore_shots,
};
use super::{Shape, ValueMix};
use crate::TrainError;
use crate::algorithm::Persistence;
use crate::checkpoint::CheckpointError;
use crate::optim::Adam;

/// One agent network's checkpointed state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NetState {
    /// Online parameters.
    pub actor: Vec<f64>,
    /// Target parameters.
    pub target: Vec<f64>,
    /// Adam state.
    pub adam: Adam,
    /// The online and target networks' shot generators, when they sample.
    pub rngs: Option<(ChaCha8Rng, ChaCha8Rng)>,
}

/// QMIX's mixer: online and target parameters (flat) and Adam.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixerState {
    /// Online parameters.
    pub params: Vec<f64>,
    /// Target parameters.
    pub target: Vec<f64>,
    /// Adam state.
    pub adam: Adam,
}

/// The whole checkpointed state (postcard).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValueMixState {
    /// The agent networks.
    pub nets: Vec<NetState>,
    /// The mixer (QMIX).
    pub mixer: Option<MixerState>,
    /// The joint replay buffer and its generator.
    pub replay: super::JointReplay,
    /// Every agent's exploration generator.
    pub explore: Vec<ChaCha8Rng>,
    /// Team updates taken.
    pub updates: u64,
}

#[derive(Serialize)]
struct StateRef<'a> {
    nets: Vec<NetState>,
    mixer: Option<MixerState>,
    replay: &'a super::JointReplay,
    explore: &'a [ChaCha8Rng],
    updates: u64,
}

impl<P: Policy + Clone + Send> ValueMix<P> {
    fn mixer_state(&self) -> Option<MixerState> {
        let (h, t, opt) = (
            self.mixer.hypernet()?,
            self.target_mixer.hypernet()?,
            self.mixer_opt.as_ref()?,
        );
        let (mut params, mut target) = (Vec::new(), Vec::new());
        h.params_into(&mut params);
        t.params_into(&mut target);
        Some(MixerState {
            params,
            target,
            adam: opt.adam.clone(),
        })
    }

    fn restore_mixer(&mut self, state: Option<MixerState>) -> Result<(), CheckpointError> {
        let shape = |e: qpolicy::PolicyError| CheckpointError::Shape(e.to_string());
        match (
            state,
            self.mixer.hypernet_mut(),
            self.target_mixer.hypernet_mut(),
            self.mixer_opt.as_mut(),
        ) {
            (None, None, None, None) => Ok(()),
            (Some(s), Some(h), Some(t), Some(opt)) => {
                h.set_params(&s.params).map_err(shape)?;
                t.set_params(&s.target).map_err(shape)?;
                opt.restore(s.adam)
            }
            _ => Err(CheckpointError::Shape(
                "the checkpoint's mixer does not fit the algorithm (vdn / qmix)".into(),
            )),
        }
    }
}

impl<E: TrainEnv, P: Policy + Clone + Send> Persistence<E> for ValueMix<P> {
    fn learns(&self) -> bool {
        true
    }

    fn save(&self, out: &mut Vec<u8>) -> Result<(), TrainError> {
        let nets = self
            .nets
            .iter()
            .map(|n| NetState {
                actor: n.net.params().to_vec(),
                target: n.target.params().to_vec(),
                adam: n.opt.adam.clone(),
                rngs: n.net.rng_state().zip(n.target.rng_state()),
            })
            .collect();
        encode_into(
            &StateRef {
                nets,
                mixer: self.mixer_state(),
                replay: &self.replay,
                explore: &self.explore,
                updates: self.updates,
            },
            out,
        )
    }

    fn load(&mut self, bytes: &[u8], env: &E) -> Result<(), TrainError> {
        let s: ValueMixState = decode(bytes)?;
        let shape = Shape {
            agents: env.n_agents(),
            obs_dim: env.observation_dim(),
            state_dim: env.state_dim(),
        };
        if shape != self.shape {
            return Err(CheckpointError::Shape(
                "the algorithm does not fit the environment's agents or dimensions".into(),
            )
            .into());
        }
        check_count("networks", s.nets.len(), self.nets.len())?;
        check_count("exploration generators", s.explore.len(), shape.agents)?;
        s.replay.check(
            shape,
            self.settings.train.buffer_capacity,
            env.action_count(),
        )?;
        for (net, ns) in self.nets.iter_mut().zip(s.nets) {
            restore_params(&mut net.net, &ns.actor)?;
            restore_params(&mut net.target, &ns.target)?;
            net.opt.restore(ns.adam)?;
            let (online, target) = ns.rngs.unzip();
            restore_shots(&mut net.net, online)?;
            restore_shots(&mut net.target, target)?;
        }
        self.restore_mixer(s.mixer)?;
        self.replay = s.replay;
        self.explore = s.explore;
        self.updates = s.updates;
        Ok(())
    }

    fn save_policy(&self) -> Result<Vec<u8>, TrainError> {
        let nets: Vec<&[f64]> = self.nets.iter().map(|n| n.net.params()).collect();
        encode(&nets)
    }

    fn load_policy(&mut self, bytes: &[u8]) -> Result<(), TrainError> {
        let nets: Vec<Vec<f64>> = decode(bytes)?;
        let online = self.nets.iter_mut().map(|n| &mut n.net);
        Ok(restore_all_params(online, &nets, "networks")?)
    }
}
