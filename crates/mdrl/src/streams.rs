//! The stream table: every random stream a run draws from, for every algorithm, one number
//! each (TRAINING.md; QMACN.md adds the critic's).
//!
//! A generator is `ChaCha8Rng::seed_from_u64(run_seed)` then `set_stream(n)` ([`stream_rng`]).
//! Run-wide purposes have one stream each (the constants); per-agent purposes
//! ([`PerAgent`]) have one per agent: agent `i < 100` uses TRAINING.md's `base + i`
//! (`100 + i`, `200 + i`, …), agent `i ≥ 100` uses `1000 + 5 (i − 100) + k`, `k` the
//! purpose's place in [`PerAgent::ALL`]. So every stream of a run is distinct for any agent
//! count up to [`MAX_AGENTS`] (checked by [`check_agent_count`]), and runs of fewer than 100
//! agents keep their numbers.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::MdrlError;

/// The training environment.
pub const ENV: u64 = 0;
/// The evaluation environment (reset with explicit seeds; stream kept for completeness).
pub const EVAL: u64 = 1;
/// Initialisation of QMACN's critic (QMACN.md); its target starts as a copy.
pub const CRITIC_INIT: u64 = 2;
/// Finite-shot sampling of QMACN's critic (a critic with shots).
pub const CRITIC_SHOTS: u64 = 3;
/// Finite-shot sampling of QMACN's target critic.
pub const TARGET_CRITIC_SHOTS: u64 = 4;
/// Replay sampling of the joint buffer of VDN and QMIX (MARL.md).
pub const JOINT_REPLAY: u64 = 5;
/// Initialisation of QMIX's mixer (its target starts as a copy).
pub const MIXER_INIT: u64 = 6;
/// Minibatch shuffles of IPPO and MAPPO (MARL.md).
pub const PPO_MINIBATCH: u64 = 7;
/// Scripted controllers (random) of the reference runs.
pub const CONTROLLER: u64 = 400;

/// The run-wide streams, each used once per run.
pub const RUN_WIDE: [u64; 9] = [
    ENV,
    EVAL,
    CRITIC_INIT,
    CRITIC_SHOTS,
    TARGET_CRITIC_SHOTS,
    JOINT_REPLAY,
    MIXER_INIT,
    PPO_MINIBATCH,
    CONTROLLER,
];

/// The largest agent count whose streams are all distinct (far beyond what fits in memory).
pub const MAX_AGENTS: usize = 1 << 32;

/// First stream of agents from index [`NUMBERED_AGENTS`] on.
const WIDE_BASE: u64 = 1000;

/// Agents `0 … NUMBERED_AGENTS − 1` keep TRAINING.md's `base + i`.
pub const NUMBERED_AGENTS: usize = 100;

/// A purpose with one stream per agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PerAgent {
    /// Initialisation of agent i's network (the shared agent uses agent 0's).
    Init,
    /// Exploration (the paper's loop) or action sampling (QMACN) of drone i.
    Explore,
    /// Replay sampling of drone i.
    Replay,
    /// Finite-shot sampling of agent i's actor (policies with shots).
    Shots,
    /// Finite-shot sampling of agent i's target network.
    TargetShots,
}

impl PerAgent {
    /// Every per-agent purpose, in the order of their wide streams.
    pub const ALL: [PerAgent; 5] = [
        PerAgent::Init,
        PerAgent::Explore,
        PerAgent::Replay,
        PerAgent::Shots,
        PerAgent::TargetShots,
    ];

    /// TRAINING.md's base: agent `i < 100` uses `base + i`.
    pub const fn base(self) -> u64 {
        match self {
            PerAgent::Init => 100,
            PerAgent::Explore => 200,
            PerAgent::Replay => 300,
            PerAgent::Shots => 500,
            PerAgent::TargetShots => 600,
        }
    }

    /// The stream of agent `agent` (`agent < MAX_AGENTS`).
    pub fn stream(self, agent: usize) -> u64 {
        debug_assert!(agent < MAX_AGENTS, "agent {agent} beyond the stream table");
        if agent < NUMBERED_AGENTS {
            self.base() + agent as u64
        } else {
            // the declaration order is ALL's: Init 0, Explore 1, …
            WIDE_BASE + PerAgent::ALL.len() as u64 * (agent - NUMBERED_AGENTS) as u64 + self as u64
        }
    }

    /// The generator of agent `agent`'s stream of `run_seed`.
    pub fn rng(self, run_seed: u64, agent: usize) -> ChaCha8Rng {
        stream_rng(run_seed, self.stream(agent))
    }
}

/// The generator of stream `stream` derived from `run_seed`.
pub fn stream_rng(run_seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(run_seed);
    rng.set_stream(stream);
    rng
}

/// Refuse more agents than the stream table keeps apart.
pub fn check_agent_count(n_agents: usize) -> Result<(), MdrlError> {
    if n_agents > MAX_AGENTS {
        return Err(MdrlError::TooManyDrones {
            count: n_agents,
            max: MAX_AGENTS,
        });
    }
    Ok(())
}

/// Every stream a run of `n_agents` agents may use: the run-wide ones, then each per-agent
/// purpose's for every agent.
pub fn all(n_agents: usize) -> impl Iterator<Item = u64> {
    RUN_WIDE.into_iter().chain(
        PerAgent::ALL
            .into_iter()
            .flat_map(move |p| (0..n_agents).map(move |i| p.stream(i))),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_hundred_agents_keep_training_md_numbers() {
        // TRAINING.md: initialisation 100 + i, exploration 200 + i, replay 300 + i; the shot
        // streams 500 + i and 600 + i; QMACN.md: critic 2
        for i in [0usize, 1, 57, 99] {
            let n = i as u64;
            assert_eq!(PerAgent::Init.stream(i), 100 + n);
            assert_eq!(PerAgent::Explore.stream(i), 200 + n);
            assert_eq!(PerAgent::Replay.stream(i), 300 + n);
            assert_eq!(PerAgent::Shots.stream(i), 500 + n);
            assert_eq!(PerAgent::TargetShots.stream(i), 600 + n);
        }
        assert_eq!((ENV, EVAL, CRITIC_INIT, CONTROLLER), (0, 1, 2, 400));
        // agents from 100 on: 1000 + 5 (i − 100) + k, k the purpose's place in ALL
        for (k, p) in PerAgent::ALL.into_iter().enumerate() {
            assert_eq!(p.stream(100), 1000 + k as u64);
            assert_eq!(p.stream(103), 1015 + k as u64);
        }
    }

    fn assert_distinct(n_agents: usize) {
        let mut seen = std::collections::HashMap::new();
        for s in all(n_agents) {
            if let Some(()) = seen.insert(s, ()) {
                panic!("{n_agents} agents: stream {s} is used twice");
            }
        }
    }

    #[test]
    fn every_stream_is_distinct_for_any_agent_count() {
        for n in [1, 2, 99, 100, 101, 250, 1000, 5000] {
            assert_distinct(n);
        }
        // the last agents the table keeps apart
        let last = MAX_AGENTS - 1;
        assert!(PerAgent::TargetShots.stream(last) > PerAgent::Init.stream(last));
        assert_eq!(
            PerAgent::Init.stream(last) - PerAgent::TargetShots.stream(last - 1),
            1
        );
        assert!(check_agent_count(MAX_AGENTS).is_ok());
        assert!(matches!(
            check_agent_count(MAX_AGENTS + 1),
            Err(MdrlError::TooManyDrones { count, max }) if count == MAX_AGENTS + 1 && max == MAX_AGENTS
        ));
    }
}
