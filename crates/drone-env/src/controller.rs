//! Scripted reference controllers of ENVIRONMENT.md: `random`, `greedy`, `greedy_replan`.
//!
//! They read the environment's internals (hotspot centres, alive flags), so they are
//! controllers, not learned policies.

use crate::env::{ACTION_COUNT, DroneEnv, EAST, HOVER, NORTH, SOUTH, WEST};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A scripted controller: one action per drone, from the environment's state.
pub trait Controller {
    /// Called after every `env.reset`, before the first `actions`.
    fn reset(&mut self, env: &DroneEnv);
    /// One action id (< 5) per drone, in id order (a failed drone gets `HOVER`).
    fn actions(&mut self, env: &DroneEnv) -> Vec<usize>;
    /// [`Self::actions`] written into `out` (cleared first), so a caller can reuse one
    /// buffer. The default calls `actions`; the controllers of this crate override it and
    /// allocate nothing once `out` has grown to N entries.
    fn actions_into(&mut self, env: &DroneEnv, out: &mut Vec<usize>) {
        let a = self.actions(env);
        out.clear();
        out.extend_from_slice(&a);
    }
    /// Short name (`random`, `greedy`, `greedy_replan`).
    fn name(&self) -> &'static str;
}

/// The scripted controllers by name, e.g. for a config file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// [`RandomController`].
    Random,
    /// [`Greedy`].
    Greedy,
    /// [`GreedyReplan`].
    GreedyReplan,
}

impl ControllerKind {
    /// All kinds, in the order `random`, `greedy`, `greedy_replan`.
    pub const ALL: [ControllerKind; 3] = [
        ControllerKind::Random,
        ControllerKind::Greedy,
        ControllerKind::GreedyReplan,
    ];

    /// Builds the controller (`seed` is used by `random` only).
    pub fn build(self, seed: u64) -> Box<dyn Controller> {
        match self {
            ControllerKind::Random => Box::new(RandomController::new(seed)),
            ControllerKind::Greedy => Box::new(Greedy::new()),
            ControllerKind::GreedyReplan => Box::new(GreedyReplan::new()),
        }
    }

    /// The controller's name.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Random => "random",
            ControllerKind::Greedy => "greedy",
            ControllerKind::GreedyReplan => "greedy_replan",
        }
    }
}

/// `random`: every alive drone picks one of the 5 actions uniformly from its own seeded RNG
/// (failed drones draw nothing and get `HOVER`). The stream continues across episodes.
#[derive(Debug, Clone)]
pub struct RandomController {
    rng: ChaCha8Rng,
}

impl RandomController {
    /// A random controller with its own `ChaCha8Rng` seeded from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl Controller for RandomController {
    fn reset(&mut self, _env: &DroneEnv) {}

    fn actions(&mut self, env: &DroneEnv) -> Vec<usize> {
        let mut out = Vec::with_capacity(env.n_agents());
        self.actions_into(env, &mut out);
        out
    }

    fn actions_into(&mut self, env: &DroneEnv, out: &mut Vec<usize>) {
        out.clear();
        out.extend(env.alive().iter().map(|&a| {
            if a {
                self.rng.random_range(0..ACTION_COUNT)
            } else {
                HOVER
            }
        }));
    }

    fn name(&self) -> &'static str {
        "random"
    }
}

/// `greedy`: at reset, repeatedly assign the nearest (drone, hotspot centre) pair among the
/// unassigned ones; each step a drone moves along the axis of its larger remaining offset to
/// its centre (x on ties) and hovers once both offsets are within `v/2`.
#[derive(Debug, Clone, Default)]
pub struct Greedy {
    plan: Plan,
}

impl Greedy {
    /// A greedy controller (plan made at `reset`).
    pub fn new() -> Self {
        Self::default()
    }

    /// Hotspot index each drone is heading to (`None`: no hotspot left for it).
    pub fn targets(&self) -> &[Option<usize>] {
        &self.plan.targets
    }
}

impl Controller for Greedy {
    fn reset(&mut self, env: &DroneEnv) {
        self.plan.assign(env);
    }

    fn actions(&mut self, env: &DroneEnv) -> Vec<usize> {
        let mut out = Vec::with_capacity(env.n_agents());
        self.actions_into(env, &mut out);
        out
    }

    fn actions_into(&mut self, env: &DroneEnv, out: &mut Vec<usize>) {
        if self.plan.targets.len() != env.n_agents() {
            self.plan.assign(env); // `reset` was not called for this environment
        }
        self.plan.actions_into(env, out);
    }

    fn name(&self) -> &'static str {
        "greedy"
    }
}

/// `greedy_replan`: [`Greedy`], and when a drone fails while holding a hotspot with more users
/// than the smallest hotspot still held, the drone holding that smallest hotspot (ties: nearest
/// to the freed centre, then lower id) takes the freed one. An alive drone holding no hotspot
/// (more drones than hotspots) takes a freed hotspot first (nearest such drone).
#[derive(Debug, Clone, Default)]
pub struct GreedyReplan {
    plan: Plan,
    known_alive: Vec<bool>,
}

impl GreedyReplan {
    /// A re-planning greedy controller.
    pub fn new() -> Self {
        Self::default()
    }

    /// Hotspot index each drone is heading to (`None`: no hotspot, or failed).
    pub fn targets(&self) -> &[Option<usize>] {
        &self.plan.targets
    }
}

impl Controller for GreedyReplan {
    fn reset(&mut self, env: &DroneEnv) {
        self.plan.assign(env);
        self.known_alive.clear();
        self.known_alive.extend_from_slice(env.alive());
    }

    fn actions(&mut self, env: &DroneEnv) -> Vec<usize> {
        let mut out = Vec::with_capacity(env.n_agents());
        self.actions_into(env, &mut out);
        out
    }

    fn actions_into(&mut self, env: &DroneEnv, out: &mut Vec<usize>) {
        if self.known_alive.len() != env.n_agents() {
            self.reset(env); // `reset` was not called for this environment
        }
        for (f, &alive) in env.alive().iter().enumerate() {
            if self.known_alive[f] && !alive {
                self.known_alive[f] = false;
                if let Some(k) = self.plan.targets[f].take() {
                    self.plan.replan(env, k);
                }
            }
        }
        self.plan.actions_into(env, out);
    }

    fn name(&self) -> &'static str {
        "greedy_replan"
    }
}

#[derive(Debug, Clone, Default)]
struct Plan {
    targets: Vec<Option<usize>>,
}

impl Plan {
    fn assign(&mut self, env: &DroneEnv) {
        let drones = env.drone_positions();
        let hotspots = env.hotspots();
        let alive = env.alive();
        self.targets = vec![None; drones.len()];
        let mut taken = vec![false; hotspots.len()];
        loop {
            let mut best: Option<(usize, usize, f64)> = None;
            for (i, p) in drones.iter().enumerate() {
                if !alive[i] || self.targets[i].is_some() {
                    continue;
                }
                for (k, h) in hotspots.iter().enumerate() {
                    if taken[k] {
                        continue;
                    }
                    let d2 = p.distance_squared(h.centre);
                    if best.is_none_or(|(_, _, b)| d2 < b) {
                        best = Some((i, k, d2));
                    }
                }
            }
            match best {
                Some((i, k, _)) => {
                    self.targets[i] = Some(k);
                    taken[k] = true;
                }
                None => break,
            }
        }
    }

    /// Hotspot `freed` lost its drone; move the holder of the smallest held hotspot onto it
    /// when `freed` holds more users.
    fn replan(&mut self, env: &DroneEnv, freed: usize) {
        let hotspots = env.hotspots();
        let alive = env.alive();
        let drones = env.drone_positions();
        let c = hotspots[freed].centre;
        let nearest = |cands: &mut dyn Iterator<Item = usize>| -> Option<usize> {
            let mut best: Option<(usize, f64)> = None;
            for i in cands {
                let d2 = drones[i].distance_squared(c);
                if best.is_none_or(|(_, b)| d2 < b) {
                    best = Some((i, d2));
                }
            }
            best.map(|(i, _)| i)
        };
        let idle =
            nearest(&mut (0..drones.len()).filter(|&i| alive[i] && self.targets[i].is_none()));
        if let Some(i) = idle {
            self.targets[i] = Some(freed);
            return;
        }
        let smallest = (0..drones.len())
            .filter(|&i| alive[i])
            .filter_map(|i| self.targets[i].map(|k| hotspots[k].users))
            .min();
        let Some(smallest) = smallest else { return };
        if hotspots[freed].users <= smallest {
            return;
        }
        let holder = nearest(&mut (0..drones.len()).filter(|&i| {
            alive[i] && self.targets[i].is_some_and(|k| hotspots[k].users == smallest)
        }));
        if let Some(i) = holder {
            self.targets[i] = Some(freed);
        }
    }

    fn actions_into(&self, env: &DroneEnv, out: &mut Vec<usize>) {
        let half = 0.5 * env.scenario().drones.speed;
        let hotspots = env.hotspots();
        out.clear();
        out.extend(
            env.drone_positions()
                .iter()
                .zip(env.alive())
                .zip(&self.targets)
                .map(|((p, &alive), target)| match (alive, target) {
                    (true, Some(k)) => {
                        let off = hotspots[*k].centre - *p;
                        if off.x.abs().max(off.y.abs()) <= half {
                            HOVER
                        } else if off.x.abs() >= off.y.abs() {
                            if off.x >= 0.0 { EAST } else { WEST }
                        } else if off.y >= 0.0 {
                            NORTH
                        } else {
                            SOUTH
                        }
                    }
                    _ => HOVER,
                }),
        );
    }
}
