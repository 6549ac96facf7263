//! What the training loop needs from an environment beyond [`drone_env::MultiAgentEnv`].
//!
//! The epoch loop, the evaluation and the checkpoint code are generic over `E: TrainEnv`: they
//! act, step, store and evaluate through `MultiAgentEnv` alone (episodes end on the step's
//! `terminated` / `truncated` flags), and use this small extension for the three things the
//! trait does not cover — the episode generator (checkpoints), frames (episode records) and
//! the environment's scripted baselines. `DroneEnv` implements it here, so `drone-env` stays
//! unaware of training.

use drone_env::{Controller, DroneEnv, Frame, Greedy, MultiAgentEnv, RandomController, WorldInfo};
use rand_chacha::ChaCha8Rng;

/// A scripted (non-learning) controller of environment `E`.
pub trait ScriptedController<E> {
    /// Called after every `reset`, before the first `actions_into`.
    fn reset(&mut self, env: &E);
    /// One action per agent, written into `out` (cleared first).
    fn actions_into(&mut self, env: &E, out: &mut Vec<usize>);
}

impl<C: Controller + ?Sized> ScriptedController<DroneEnv> for C {
    fn reset(&mut self, env: &DroneEnv) {
        Controller::reset(self, env);
    }
    fn actions_into(&mut self, env: &DroneEnv, out: &mut Vec<usize>) {
        Controller::actions_into(self, env, out);
    }
}

/// Which scripted baseline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scripted {
    /// Uniformly random actions.
    Random,
    /// The environment's greedy heuristic.
    Greedy,
}

/// The extension of [`MultiAgentEnv`] the trainer drives.
///
/// Invariant an implementation must keep: `reset(None)` draws the next episode from the
/// scenario and the generator [`TrainEnv::rng_state`] returns alone, so restoring the
/// generator at an epoch boundary restores the environment.
pub trait TrainEnv: MultiAgentEnv + Clone {
    /// A copy of the episode generator (stored in checkpoints).
    fn rng_state(&self) -> ChaCha8Rng;
    /// Replace the episode generator (resume); the next `reset(None)` continues from it.
    fn set_rng_state(&mut self, rng: ChaCha8Rng);
    /// The static description of the world, for an episode record.
    fn world_info(&self) -> WorldInfo;
    /// The current state as a frame of an episode record.
    fn frame(&self) -> Frame;
    /// A scripted baseline seeded with `seed` (what `random` / `greedy` runs use).
    fn scripted(kind: Scripted, seed: u64) -> Box<dyn ScriptedController<Self>>;
}

impl TrainEnv for DroneEnv {
    fn rng_state(&self) -> ChaCha8Rng {
        DroneEnv::rng_state(self)
    }
    fn set_rng_state(&mut self, rng: ChaCha8Rng) {
        DroneEnv::set_rng_state(self, rng);
    }
    fn world_info(&self) -> WorldInfo {
        DroneEnv::world_info(self)
    }
    fn frame(&self) -> Frame {
        DroneEnv::frame(self)
    }
    fn scripted(kind: Scripted, seed: u64) -> Box<dyn ScriptedController<Self>> {
        match kind {
            Scripted::Random => Box::new(RandomController::new(seed)),
            Scripted::Greedy => Box::new(Greedy::new()),
        }
    }
}
