//! `mdrl`: the multi-drone side of QMDRL — agents, replay buffers and exploration.
//!
//! An [`Agent`] holds an actor and a target actor of any [`qpolicy::Policy`] and the drones
//! that act with it: without parameter sharing (the paper's default) one agent per drone, each
//! with its id, its own [`UniformReplay`] buffer and its own exploration and replay generators;
//! with sharing one agent whose actor every drone uses, each drone still keeping its own buffer.
//! A [`Team`] is all agents of a run; it can describe every choice as a [`Decision`] (the
//! observation, the network's values and readout, the action), taken from the forward pass
//! that chose the action. [`Exploration`] is ε-greedy with the linear schedule of
//! TRAINING.md, or Boltzmann sampling of the softmax.
//!
//! What it is not: `mdrl` knows nothing of the environment and never asks whether a policy is
//! quantum or classical; losses, optimisers and the training loop live in `trainer`.
//!
//! Invariants it owns:
//! - every random draw comes from a generator derived from the run seed by [`stream_rng`] with
//!   a number from the one stream table of every algorithm ([`streams`]; TRAINING.md's
//!   numbers: initialisation of agent i `100 + i`, exploration of drone i `200 + i`, replay of
//!   drone i `300 + i`), distinct for any agent count; so no result depends on which thread
//!   serves which drone;
//! - replay buffers keep `terminated` apart from time-limit truncation;
//! - the greedy action is the arg-max of the softmax (lowest index on ties) and uses no
//!   randomness.
#![warn(missing_docs)]

pub mod agent;
pub mod decision;
pub mod explore;
pub mod linear;
pub mod replay;
pub mod streams;

pub use agent::{Agent, Drone, Team};
pub use decision::{Decision, DecisionRecord, ValueKind};
pub use explore::{EpsilonSchedule, Exploration};
pub use linear::LinearQ;
pub use replay::{Batch, ReplayBuffer, ReplayParts, Transition, UniformReplay};
pub use streams::{PerAgent, stream_rng};

/// Errors of agents, buffers and action selection.
#[derive(Debug, thiserror::Error)]
pub enum MdrlError {
    /// A replay buffer of capacity 0.
    #[error("replay buffer capacity must be at least 1")]
    ZeroCapacity,
    /// Sampling from an empty buffer.
    #[error("cannot sample from an empty replay buffer")]
    EmptyBuffer,
    /// A deserialised buffer whose lengths do not match its capacity.
    #[error("replay buffer contents are inconsistent with its capacity")]
    CorruptBuffer,
    /// An observation slice of the wrong length.
    #[error("observation has length {got}, expected {expected}")]
    ObsLength {
        /// expected length
        expected: usize,
        /// given length
        got: usize,
    },
    /// An action id that does not fit the buffer's storage.
    #[error("action {action} is out of range")]
    ActionRange {
        /// the action
        action: usize,
    },
    /// A restored replay buffer whose capacity is not the configured one.
    #[error("drone {drone}'s replay buffer has capacity {found}, the configuration {expected}")]
    CapacityMismatch {
        /// The drone.
        drone: usize,
        /// Configured capacity.
        expected: usize,
        /// Stored capacity.
        found: usize,
    },
    /// A restored replay buffer holding an action the policy does not have.
    #[error("drone {drone}'s replay buffer holds action {action}, but there are {action_count}")]
    StoredActionRange {
        /// The drone.
        drone: usize,
        /// The stored action.
        action: usize,
        /// Number of actions.
        action_count: usize,
    },
    /// A team of zero drones.
    #[error("a team needs at least one drone")]
    NoDrones,
    /// More drones than the stream table keeps apart.
    #[error("{count} drones: at most {max} have random streams of their own")]
    TooManyDrones {
        /// The drones asked for.
        count: usize,
        /// [`streams::MAX_AGENTS`].
        max: usize,
    },
    /// Per-drone slices of the wrong length.
    #[error("expected {expected} drones, got {got}")]
    DroneCount {
        /// number of drones of the team
        expected: usize,
        /// number given
        got: usize,
    },
    /// A deserialised team that does not fit the environment or policy shape.
    #[error("team does not match the environment or policy shape")]
    Shape,
    /// The policy failed.
    #[error(transparent)]
    Policy(#[from] qpolicy::PolicyError),
}
