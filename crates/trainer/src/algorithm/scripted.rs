//! An environment's scripted baseline as an [`Algorithm`] that learns nothing.

use marl_env::{ScriptedController, TrainEnv};
use qpolicy::ParamCount;

use mdrl::{stream_rng, streams};
use rand::RngCore;

use super::{Algorithm, Decision, EpisodeStart, Experience, Mode, Persistence, Statistic};
use crate::TrainError;

/// A scripted controller of `E` by name. Training episodes use one controller seeded with
/// `seed`; every evaluation episode gets a fresh one seeded from that episode's evaluation
/// seed by [`controller_seed`] (never the seed itself: the environment's episode stream and
/// the controller's would coincide), so evaluations are the same for every run.
pub struct ScriptedAlgorithm<E> {
    name: String,
    train: Box<dyn ScriptedController<E>>,
    eval: Option<Box<dyn ScriptedController<E>>>,
    mode: Mode,
}

/// The seed of the scripted controller of an evaluation episode reset with `episode_seed`:
/// the first draw of stream [`streams::CONTROLLER`] of that seed.
pub fn controller_seed(episode_seed: u64) -> u64 {
    stream_rng(episode_seed, streams::CONTROLLER).next_u64()
}

impl<E: TrainEnv> ScriptedAlgorithm<E> {
    /// The scripted controller `name` of `E`, or `None` if `E` has none by that name.
    pub fn new(name: &str, seed: u64) -> Option<Self> {
        Some(Self {
            name: name.to_string(),
            train: E::scripted(name, seed)?,
            eval: None,
            mode: Mode::Train,
        })
    }

    fn current(&mut self) -> &mut dyn ScriptedController<E> {
        match (self.mode, self.eval.as_mut()) {
            (Mode::Evaluate, Some(c)) => c.as_mut(),
            _ => self.train.as_mut(),
        }
    }
}

impl<E: TrainEnv> Algorithm<E> for ScriptedAlgorithm<E> {
    fn name(&self) -> &str {
        &self.name
    }
    fn statistics(&self) -> &'static [Statistic] {
        &[]
    }
    fn deterministic_evaluation(&self) -> bool {
        self.train.is_deterministic()
    }
    fn param_counts(&self) -> Vec<(String, ParamCount)> {
        Vec::new()
    }
    fn networks(&self) -> usize {
        0
    }
    fn begin_episode(&mut self, env: &E, start: EpisodeStart) {
        match start {
            EpisodeStart::Training { .. } => self.mode = Mode::Train,
            EpisodeStart::Evaluation { seed } => {
                self.mode = Mode::Evaluate;
                self.eval = E::scripted(&self.name, controller_seed(seed));
            }
        }
        self.current().reset(env);
    }
    fn act(
        &mut self,
        env: &E,
        _obs: &[f64],
        _mode: Mode,
        actions: &mut Vec<usize>,
        decisions: Option<&mut Vec<Decision>>,
    ) -> Result<(), TrainError> {
        if let Some(d) = decisions {
            d.clear(); // describes no decisions
        }
        self.current().actions_into(env, actions);
        Ok(())
    }
    fn observe(&mut self, _env: &E, _e: &Experience<'_, E::Info>) -> Result<(), TrainError> {
        Ok(())
    }
    fn end_epoch(&mut self) -> Vec<f64> {
        Vec::new()
    }
}

/// A scripted controller keeps nothing.
impl<E: TrainEnv> Persistence<E> for ScriptedAlgorithm<E> {
    fn learns(&self) -> bool {
        false
    }
    fn save(&self, _out: &mut Vec<u8>) -> Result<(), TrainError> {
        Ok(())
    }
    fn load(&mut self, _bytes: &[u8], _env: &E) -> Result<(), TrainError> {
        Ok(())
    }
    fn save_policy(&self) -> Result<Vec<u8>, TrainError> {
        Ok(Vec::new())
    }
    fn load_policy(&mut self, _bytes: &[u8]) -> Result<(), TrainError> {
        Ok(())
    }
}
