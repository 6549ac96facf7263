//! Agents: an actor and a target actor of any [`Policy`], and per drone an id, a replay buffer
//! and its own exploration and replay generators.

use qpolicy::Policy;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::MdrlError;
use crate::decision::Decision;
use crate::explore::Exploration;
use crate::replay::{Batch, ReplayBuffer, Transition, UniformReplay};
use crate::streams::{self, PerAgent};

/// What one drone owns: its id, its replay buffer and its exploration and replay generators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Drone {
    /// The drone's id (its index in the environment).
    pub id: usize,
    /// Its replay buffer.
    pub replay: UniformReplay,
    /// Its [`PerAgent::Explore`] stream.
    pub explore_rng: ChaCha8Rng,
    /// Its [`PerAgent::Replay`] stream.
    pub replay_rng: ChaCha8Rng,
}

/// A learner: actor `Q`, target actor `Q⁻`, the count of its gradient steps, and the drones
/// that act with it — exactly one drone without parameter sharing (the paper's agent), every
/// drone with sharing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Agent<P> {
    /// The actor network.
    pub actor: P,
    /// The target actor (same architecture).
    pub target: P,
    /// Gradient steps taken by this agent (what `target_every` counts).
    pub grad_steps: u64,
    /// The drones acting with this agent's actor, in id order.
    pub drones: Vec<Drone>,
}

impl<P: Policy> Agent<P> {
    /// Fill `out` with a minibatch: `batch` transitions from every member drone whose buffer
    /// holds at least `warmup` (each from that drone's replay stream, in id order). Returns
    /// how many drones contributed (0: no update this step).
    pub fn sample_ready(
        &mut self,
        batch: usize,
        warmup: usize,
        out: &mut Batch,
    ) -> Result<usize, MdrlError> {
        out.clear(self.actor.obs_dim());
        let mut k = 0;
        for d in &mut self.drones {
            if d.replay.len() >= warmup.max(1) {
                d.replay.sample_into(&mut d.replay_rng, batch, out)?;
                k += 1;
            }
        }
        Ok(k)
    }
}

/// All agents of a run, with a map from drone id to (agent, member).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Team<P> {
    /// The agents (one per drone, or one shared).
    pub agents: Vec<Agent<P>>,
    /// `index[id] = (agent, member)`.
    index: Vec<(usize, usize)>,
    /// Whether the parameters are shared across drones.
    pub sharing: bool,
    #[serde(skip)]
    values: Vec<f64>,
    #[serde(skip)]
    scratch: Vec<f64>,
    /// The alive drones' observations (acting with some drones down).
    #[serde(skip)]
    obs_alive: Vec<f64>,
}

impl<P: Policy + Clone> Team<P> {
    /// Build the team of `n_drones` drones (at most [`streams::MAX_AGENTS`]). `make_policy`
    /// builds an actor from its initialisation generator ([`PerAgent::Init`] of agent i; the
    /// shared agent uses agent 0's); the target starts as a copy of the actor.
    pub fn new<E>(
        n_drones: usize,
        sharing: bool,
        capacity: usize,
        run_seed: u64,
        mut make_policy: impl FnMut(&mut ChaCha8Rng) -> Result<P, E>,
    ) -> Result<Self, E>
    where
        E: From<MdrlError>,
    {
        if n_drones == 0 {
            return Err(MdrlError::NoDrones.into());
        }
        streams::check_agent_count(n_drones)?;
        let n_agents = if sharing { 1 } else { n_drones };
        let mut agents = Vec::with_capacity(n_agents);
        for a in 0..n_agents {
            let mut init = PerAgent::Init.rng(run_seed, a);
            let actor = make_policy(&mut init)?;
            let target = actor.clone();
            agents.push(Agent {
                actor,
                target,
                grad_steps: 0,
                drones: Vec::new(),
            });
        }
        let mut index = Vec::with_capacity(n_drones);
        for id in 0..n_drones {
            let a = if sharing { 0 } else { id };
            let obs_dim = agents[a].actor.obs_dim();
            let drone = Drone {
                id,
                replay: UniformReplay::new(capacity, obs_dim)?,
                explore_rng: PerAgent::Explore.rng(run_seed, id),
                replay_rng: PerAgent::Replay.rng(run_seed, id),
            };
            index.push((a, agents[a].drones.len()));
            agents[a].drones.push(drone);
        }
        Ok(Self {
            agents,
            index,
            sharing,
            values: Vec::new(),
            scratch: Vec::new(),
            obs_alive: Vec::new(),
        })
    }
}

impl<P: Policy> Team<P> {
    /// Number of drones.
    pub fn n_drones(&self) -> usize {
        self.index.len()
    }

    /// Which agent drone `id` acts with.
    pub fn agent_of(&self, id: usize) -> Option<usize> {
        self.index.get(id).map(|&(a, _)| a)
    }

    /// Drone `id`'s own state.
    pub fn drone(&self, id: usize) -> Option<&Drone> {
        let &(a, m) = self.index.get(id)?;
        self.agents.get(a)?.drones.get(m)
    }

    /// Check that a deserialised team is consistent with `n_drones` drones of observation
    /// width `obs_dim`, `action_count` actions and replay capacity `capacity`: shapes, the
    /// drone index, every buffer's lengths and capacity, and every stored action
    /// (`< action_count`, so the TD loss never indexes past a row of values).
    pub fn check(
        &self,
        n_drones: usize,
        obs_dim: usize,
        action_count: usize,
        capacity: usize,
    ) -> Result<(), MdrlError> {
        let shape_ok = self.index.len() == n_drones
            && self.agents.iter().map(|a| a.drones.len()).sum::<usize>() == n_drones
            && self.agents.iter().all(|a| {
                a.actor.obs_dim() == obs_dim
                    && a.actor.action_count() == action_count
                    && a.target.params().len() == a.actor.params().len()
            });
        if !shape_ok {
            return Err(MdrlError::Shape);
        }
        for (id, &(a, m)) in self.index.iter().enumerate() {
            let d = self
                .agents
                .get(a)
                .and_then(|ag| ag.drones.get(m))
                .ok_or(MdrlError::Shape)?;
            if d.id != id {
                return Err(MdrlError::Shape);
            }
            d.replay
                .check_against(id, capacity, obs_dim, action_count)?;
        }
        Ok(())
    }

    /// Choose one action per drone from row-major observations `obs` (`n × D`).
    ///
    /// Drones with `alive[i] == false` get action 0 and use no randomness. With
    /// `exploration = None` every alive drone acts greedily (the arg-max of the softmax of its
    /// action values) and no generator is touched; otherwise drone i draws from its own
    /// exploration stream, so the choice does not depend on any other drone. With
    /// `decisions`, it is cleared and gets one [`Decision`] per alive drone, in id order, from
    /// the same forward pass (no extra pass, no randomness).
    pub fn act(
        &mut self,
        obs: &[f64],
        alive: &[bool],
        exploration: Option<(&Exploration, f64)>,
        actions: &mut [usize],
        mut decisions: Option<&mut Vec<Decision>>,
    ) -> Result<(), MdrlError> {
        if let Some(out) = decisions.as_deref_mut() {
            out.clear();
        }
        let n = self.index.len();
        if actions.len() != n || alive.len() != n {
            return Err(MdrlError::DroneCount {
                expected: n,
                got: actions.len().min(alive.len()),
            });
        }
        let d = self.agents[0].actor.obs_dim();
        if obs.len() != n * d {
            return Err(MdrlError::ObsLength {
                expected: n * d,
                got: obs.len(),
            });
        }
        let a_count = self.agents[0].actor.action_count();
        self.scratch.resize(a_count, 0.0);
        let k = self.alive_values(obs, alive, d, a_count)?;
        let mut row = 0;
        for id in 0..n {
            if !alive[id] {
                actions[id] = 0;
                continue;
            }
            let (a, m) = self.index[id];
            let values = &self.values[row * a_count..(row + 1) * a_count];
            row += 1;
            actions[id] = match exploration {
                None => qpolicy::greedy_action(values),
                Some((x, eps)) => x.select(
                    values,
                    eps,
                    &mut self.agents[a].drones[m].explore_rng,
                    &mut self.scratch,
                ),
            };
            if let Some(out) = decisions.as_deref_mut() {
                let readout = self.readout_of(a, row - 1, k);
                let x = &obs[id * d..(id + 1) * d];
                out.push(Decision::new(id, x, values, readout, actions[id]));
            }
        }
        debug_assert_eq!(row, k);
        Ok(())
    }

    /// The action values of every alive drone, in id order, into `values` (row per alive
    /// drone; returns how many): one [`Policy::forward_rows`] of the shared actor, or one
    /// [`Policy::forward_each`] over the alive drones' actors — bit for bit one `forward` per
    /// drone, in one simulator call for a quantum policy.
    fn alive_values(
        &mut self,
        obs: &[f64],
        alive: &[bool],
        d: usize,
        a_count: usize,
    ) -> Result<usize, MdrlError> {
        let k = alive.iter().filter(|&&x| x).count();
        self.values.resize(k * a_count, 0.0);
        if k == 0 {
            return Ok(0);
        }
        let rows: &[f64] = if k == alive.len() {
            obs
        } else {
            self.obs_alive.clear();
            for (id, _) in alive.iter().enumerate().filter(|(_, x)| **x) {
                self.obs_alive.extend_from_slice(&obs[id * d..(id + 1) * d]);
            }
            &self.obs_alive
        };
        let values = &mut self.values[..k * a_count];
        if self.sharing {
            self.agents[0].actor.forward_rows(rows, k, values)?;
        } else {
            let mut nets: Vec<&mut P> = self
                .agents
                .iter_mut()
                .zip(alive)
                .filter(|(_, x)| **x)
                .map(|(a, _)| &mut a.actor)
                .collect();
            P::forward_each(&mut nets, rows, values)?;
        }
        Ok(k)
    }

    /// The readout (`Policy::last_readout`) behind alive row `row` of the last
    /// [`Team::alive_values`] over `k` rows, from agent `a`: with sharing, that row of the
    /// shared actor's `k` rows; otherwise agent `a`'s actor ran that row alone.
    fn readout_of(&self, a: usize, row: usize, k: usize) -> &[f64] {
        let all = self.agents[a].actor.last_readout();
        if !self.sharing {
            return all;
        }
        let w = all.len() / k;
        &all[row * w..(row + 1) * w]
    }

    /// Store drone `id`'s transition in its own buffer.
    pub fn store(&mut self, id: usize, t: &Transition<'_>) -> Result<(), MdrlError> {
        let &(a, m) = self.index.get(id).ok_or(MdrlError::DroneCount {
            expected: self.index.len(),
            got: id + 1,
        })?;
        self.agents[a].drones[m].replay.push(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear::LinearQ;
    use crate::streams::stream_rng;

    fn team(n: usize, sharing: bool) -> Team<LinearQ> {
        Team::new(n, sharing, 100, 9, |rng: &mut ChaCha8Rng| {
            Ok::<_, MdrlError>(LinearQ::random(3, 4, rng))
        })
        .expect("team")
    }

    #[test]
    fn one_agent_per_drone_with_own_streams() {
        let t = team(3, false);
        assert_eq!(t.agents.len(), 3);
        for id in 0..3 {
            assert_eq!(t.agent_of(id), Some(id));
            assert_eq!(t.drone(id).expect("drone").id, id);
            // target starts equal to actor
            assert_eq!(t.agents[id].actor.params(), t.agents[id].target.params());
        }
        // initialisation streams differ per drone
        assert_ne!(t.agents[0].actor.params(), t.agents[1].actor.params());
        // exploration streams are TRAINING.md's: seed 9, stream 200 + id
        assert_eq!(t.drone(2).expect("d").explore_rng, stream_rng(9, 202));
        assert_eq!(t.drone(1).expect("d").replay_rng, stream_rng(9, 301));
        t.check(3, 3, 4, 100).expect("consistent");
        assert!(matches!(t.check(3, 2, 4, 100), Err(MdrlError::Shape)));
        assert!(matches!(
            t.check(3, 3, 4, 99),
            Err(MdrlError::CapacityMismatch {
                drone: 0,
                expected: 99,
                found: 100
            })
        ));
        // a drone moved to another agent's list is refused
        let mut moved = t.clone();
        let d = moved.agents[2].drones.pop().expect("drone");
        moved.agents[1].drones.push(d);
        assert!(matches!(moved.check(3, 3, 4, 100), Err(MdrlError::Shape)));
    }

    /// From 100 drones on, `base + i` made drone 100's exploration stream drone 0's replay
    /// stream (300): every drone's generators must differ from every other's.
    #[test]
    fn drones_draw_from_distinct_streams_beyond_a_hundred() {
        let t = team(150, true);
        let mut rngs: Vec<(String, ChaCha8Rng)> = Vec::new();
        for id in 0..150 {
            let d = t.drone(id).expect("drone");
            rngs.push((format!("explore {id}"), d.explore_rng.clone()));
            rngs.push((format!("replay {id}"), d.replay_rng.clone()));
        }
        for (i, (a, ra)) in rngs.iter().enumerate() {
            for (b, rb) in &rngs[i + 1..] {
                assert_ne!(ra, rb, "{a} and {b} share a stream");
            }
        }
    }

    #[test]
    fn sharing_gives_one_actor_and_separate_buffers() {
        let mut t = team(3, true);
        assert_eq!(t.agents.len(), 1);
        assert_eq!(t.agents[0].drones.len(), 3);
        let o = [0.1, 0.2, 0.3];
        for k in 0..5 {
            t.store(
                k % 3,
                &Transition {
                    obs: &o,
                    action: k % 4,
                    reward: 1.0,
                    next_obs: &o,
                    terminated: false,
                    truncated: false,
                },
            )
            .expect("store");
        }
        assert_eq!(t.drone(0).expect("d").replay.len(), 2);
        assert_eq!(t.drone(2).expect("d").replay.len(), 1);
        let mut b = Batch::default();
        // warmup 2: drones 0 and 1 are ready, drone 2 is not
        let k = t.agents[0].sample_ready(8, 2, &mut b).expect("sample");
        assert_eq!(k, 2);
        assert_eq!(b.len(), 16);
    }

    #[test]
    fn greedy_act_is_the_argmax_and_uses_no_rng() {
        let mut t = team(2, false);
        let obs = [0.5, -0.2, 0.9, 0.1, 0.4, -0.7];
        let mut actions = [9usize; 2];
        let before = t.clone();
        t.act(&obs, &[true, false], None, &mut actions, None)
            .expect("act");
        let mut v = [0.0; 4];
        t.agents[0]
            .actor
            .forward(&obs[..3], 1, &mut v)
            .expect("fwd");
        assert_eq!(actions[0], qpolicy::greedy_action(&v));
        assert_eq!(actions[1], 0);
        assert_eq!(
            t.drone(0).expect("d").explore_rng,
            before.drone(0).expect("d").explore_rng
        );
        // exploring with ε = 1 advances only the alive drone's stream
        let x = Exploration::default();
        t.act(&obs, &[true, false], Some((&x, 1.0)), &mut actions, None)
            .expect("act");
        assert_ne!(
            t.drone(0).expect("d").explore_rng,
            before.drone(0).expect("d").explore_rng
        );
        assert_eq!(
            t.drone(1).expect("d").explore_rng,
            before.drone(1).expect("d").explore_rng
        );
        assert!(matches!(
            t.act(&obs[..3], &[true, true], None, &mut actions, None),
            Err(MdrlError::ObsLength { .. })
        ));
    }

    /// `act` with a noisy quantum policy, some drones down, with and without sharing: the
    /// actions and the exploration streams of one forward and one selection per alive drone
    /// (the definition), though the forwards now share one simulator call; each recorded
    /// decision holds that drone's own values and readout bits.
    #[test]
    fn batched_acting_equals_one_forward_per_alive_drone() {
        use qpolicy::{NoiseConfig, QuantumConfig, QuantumPolicy};
        let config = QuantumConfig {
            noise: NoiseConfig {
                depolarizing: 0.01,
                ..NoiseConfig::default()
            },
            ..QuantumConfig::default()
        };
        let (n, d, a) = (4, 6, 3);
        let obs: Vec<f64> = (0..n * d).map(|i| (i as f64 * 0.37).sin()).collect();
        let alive = [true, false, true, true];
        let x = Exploration::default();
        for sharing in [false, true] {
            let mut t = Team::new(n, sharing, 10, 5, |rng: &mut ChaCha8Rng| {
                QuantumPolicy::new(config.clone(), d, a, rng).map_err(|_| MdrlError::NoDrones)
            })
            .expect("team");
            let mut want = t.clone();
            let mut expected = [0usize; 4];
            let mut v = vec![0.0; a];
            let mut readouts = Vec::new();
            for id in (0..n).filter(|&i| alive[i]) {
                let (ag, m) = want.index[id];
                let agent = &mut want.agents[ag];
                agent
                    .actor
                    .forward(&obs[id * d..(id + 1) * d], 1, &mut v)
                    .expect("fwd");
                readouts.push((v.clone(), agent.actor.last_readout().to_vec()));
                let mut scratch = vec![0.0; a];
                let rng = &mut agent.drones[m].explore_rng;
                expected[id] = x.select(&v, 0.5, rng, &mut scratch);
            }
            let mut actions = [9usize; 4];
            let mut decisions = Vec::new();
            t.act(
                &obs,
                &alive,
                Some((&x, 0.5)),
                &mut actions,
                Some(&mut decisions),
            )
            .expect("act");
            assert_eq!(actions, expected, "sharing {sharing}");
            assert_eq!(decisions.len(), readouts.len());
            for (dec, (v, z)) in decisions.iter().zip(&readouts) {
                let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&dec.values), bits(v), "sharing {sharing}");
                assert_eq!(z.len(), a);
                assert_eq!(bits(&dec.readout), bits(z), "sharing {sharing}");
            }
            for id in 0..n {
                assert_eq!(t.drone(id), want.drone(id), "drone {id}, sharing {sharing}");
            }
        }
    }

    /// Recording decisions changes no action and no generator, and each decision holds the
    /// alive drone's observation row and the values its actor computes on it.
    #[test]
    fn recorded_decisions_change_nothing_and_hold_the_forward_pass() {
        let obs = [0.5, -0.2, 0.9, 0.1, 0.4, -0.7, 0.3, 0.3, -0.1];
        let alive = [true, false, true];
        let x = Exploration::default();
        for explore in [None, Some((&x, 0.5))] {
            let (mut plain, mut recorded) = (team(3, false), team(3, false));
            let (mut a, mut b) = ([9usize; 3], [9usize; 3]);
            let mut decisions = vec![Decision::new(7, &[], &[], &[], 0)];
            for _ in 0..20 {
                plain.act(&obs, &alive, explore, &mut a, None).expect("act");
                recorded
                    .act(&obs, &alive, explore, &mut b, Some(&mut decisions))
                    .expect("act");
                assert_eq!(a, b);
                let ids: Vec<usize> = decisions.iter().map(|d| d.agent).collect();
                assert_eq!(ids, [0, 2]);
                for d in &decisions {
                    let mut v = [0.0; 4];
                    let row = &obs[d.agent * 3..d.agent * 3 + 3];
                    recorded.agents[d.agent]
                        .actor
                        .forward(row, 1, &mut v)
                        .expect("fwd");
                    assert_eq!(d.obs, row);
                    assert_eq!(d.values, v);
                    assert_eq!(d.action, b[d.agent]);
                    assert_eq!(d.greedy, d.action == qpolicy::greedy_action(&v));
                    assert!(d.readout.is_empty());
                }
            }
            assert_eq!(plain, recorded);
        }
    }
}
