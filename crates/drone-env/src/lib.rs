//! `drone-env`: the multi-drone mobile-access environment of `spec/ENVIRONMENT.md`.
//!
//! Drones fly at a fixed altitude over a square area as 60 GHz base stations for ground users
//! clustered in Gaussian hotspots. Each step every alive drone takes one of 5 discrete actions;
//! users associate to the best-SNR alive drone above `snr_min`, share its bandwidth equally and
//! get a capped Shannon rate; the team reward is the QoS, minus boundary and collision
//! penalties. Drones may fail (randomly or on a schedule) and then serve nobody.
//!
//! What it is not: it knows nothing about quantum circuits, learning, or files (a scenario
//! arrives as a serde value; records leave as serde values). It depends on no workspace crate but `marl-env`, the
//! small trait crate whose [`MultiAgentEnv`] and [`TrainEnv`] it implements.
//!
//! Invariants it owns:
//! - every constant is a field of [`Scenario`] (defaults = the spec's values), validated by
//!   [`Scenario::validate`] with errors naming the key path;
//! - drones stay in `[0, L]²`; a failed drone never moves, serves nobody and gets reward 0;
//! - every served user has an SNR ≥ `snr_min` to its serving drone; metrics lie in `[0, 1]`;
//! - determinism: all randomness comes from `ChaCha8Rng`s seeded explicitly; two environments
//!   with one scenario and seed give bit-identical episodes;
//! - bit-identical on any x86-64: every transcendental function that feeds results (`log10`,
//!   `pow`, `log2`, `exp2`, `log`, `sincos`) is the pure-Rust `libm` crate's, never std's
//!   (glibc's libm picks FMA variants at load time via ifunc); `sqrt`, `+ − × ÷` are
//!   IEEE-exact and stay std;
//! - bad input (actions, scenario values) is a typed error, never a panic.
//!
//! Entry points: [`DroneEnv::new`], the [`MultiAgentEnv`] trait (api.rs), the scripted
//! [`Controller`]s, [`run_episode`] / [`EpisodeStats`], and [`EpisodeRecorder`].
#![warn(missing_docs)]

pub mod api;
pub mod controller;
pub mod env;
mod link;
pub mod record;
pub mod scenario;
pub mod stats;

pub use api::{METRICS, MultiAgentEnv, SCRIPTED, Step, StepInfo, StepMetrics, TrainEnv};
pub use controller::{Controller, ControllerKind, Greedy, GreedyReplan, RandomController};
pub use env::{ACTION_COUNT, DroneEnv, EnvError, Hotspot, action_direction};
pub use marl_env;
pub use record::{ACTION_NAMES, EpisodeRecord, Frame, ObservationLayout, WorldInfo};
pub use scenario::{
    DroneConfig, FailureEvent, LinkConfig, MalfunctionConfig, RewardConfig, Scenario,
    ScenarioError, StartLayout, UserConfig, UserLayout, WorldConfig,
};
pub use stats::{EpisodeRecorder, EpisodeStats, run_episode, run_episode_recorded};
