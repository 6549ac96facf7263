//! `drone-run`: the drone application on the generic core.
//!
//! `trainer` knows environments only through `marl_env::TrainEnv` and learners only through
//! its `Algorithm` trait; this crate is where the drone runs are assembled:
//!
//! - [`RunConfig`] — the layered scenario configuration (`name`, `[env]`, `[train]`,
//!   `[eval]`, `[policy.*]`, `[qmacn]`): [`RunConfig::load`]`(path, &[Override])`;
//! - [`PolicyKind`] → [`RunSpec`] — what a run is (a [`Network`] trained by an algorithm, or
//!   a scripted controller of the environment), resolved once by [`RunConfig::resolve`];
//! - [`build_algorithm`], [`eval_envs`], [`identity_of`] — the algorithm, the evaluation
//!   environments (training layout and held-out layouts) and the identity of a run;
//! - [`run_training`] (the library call: records only through the recorders given),
//!   [`run_one`] (one run as the command line does it, with TensorBoard and pictures — what
//!   `cargo xtask train`, every sweep run and Python's `qmdrl.train` call; it writes the
//!   run's TensorBoard HParams session, [`run_hparams`] / [`HPARAMS_METRICS`]),
//!   [`evaluate_run`] / [`evaluate_run_with`] (a saved run evaluated, e.g. deployed under
//!   noise) and [`finished_summary`];
//! - [`draw_run_pictures`] (a run folder's `trajectories.png`, `decisions.png` and replay
//!   pages) and [`write_side_by_side`] (the same evaluation episode of two runs on one page);
//! - [`trained_quantum_actor`]: one agent's trained quantum network of a finished run, any
//!   learner (what `cargo xtask export` and Python's `QuantumPolicy.from_run` read).

pub mod config;
mod hparams;
mod one;
mod pictures;
mod run;
pub mod spec;
mod trained;

pub use config::{EvalConfig, MlpSmallConfig, PolicySection, RunConfig};
pub use hparams::{HPARAMS_METRICS, RUN_HPARAMS, hparams_metrics, run_hparams};
pub use one::{RunError, RunRequest, TENSORBOARD_DIR, run_one};
pub use pictures::{draw_run_pictures, write_side_by_side};
pub use run::{
    build_algorithm, eval_envs, evaluate_run, evaluate_run_with, finished_summary, identity_of,
    run_training,
};
pub use spec::{Network, PolicyKind, RunSpec, RunWhat};
pub use trained::{ActorError, TrainedActor, trained_quantum_actor};
pub use trainer::{ConfigError, Override};
