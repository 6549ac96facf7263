//! [`DroneEnv`]: the world, its dynamics, association, metrics, rewards, failures and
//! observations, in the step order of ENVIRONMENT.md.

use crate::api::{Step, StepInfo, StepMetrics};
use crate::record::{Frame, WorldInfo};
use crate::scenario::{FailureEvent, Scenario, ScenarioError, StartLayout, UserConfig, UserLayout};
use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Number of discrete actions: 0 hover, 1 north (+y), 2 south (−y), 3 east (+x), 4 west (−x).
pub const ACTION_COUNT: usize = 5;

/// Action id: stay in place.
pub const HOVER: usize = 0;
/// Action id: move +y.
pub const NORTH: usize = 1;
/// Action id: move −y.
pub const SOUTH: usize = 2;
/// Action id: move +x.
pub const EAST: usize = 3;
/// Action id: move −x.
pub const WEST: usize = 4;

/// Unit displacement of an action id (< [`ACTION_COUNT`]).
pub fn action_direction(action: usize) -> DVec2 {
    match action {
        NORTH => DVec2::Y,
        SOUTH => DVec2::NEG_Y,
        EAST => DVec2::X,
        WEST => DVec2::NEG_X,
        _ => DVec2::ZERO,
    }
}

/// Errors of the drone environment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EnvError {
    /// The scenario failed validation.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// `step` was given a number of actions different from the number of drones.
    #[error("expected {expected} actions (one per drone), got {got}")]
    ActionCount {
        /// Number of drones.
        expected: usize,
        /// Number of actions given.
        got: usize,
    },
    /// An action id is not one of the 5 actions.
    #[error("action {action} of drone {drone} is out of range: expected an id < {count}")]
    ActionOutOfRange {
        /// The drone the action was meant for.
        drone: usize,
        /// The offending action id.
        action: usize,
        /// The number of actions.
        count: usize,
    },
    /// `step` was called after the time limit without a `reset`.
    #[error("the episode was truncated at t = {t}; call reset before stepping again")]
    EpisodeOver {
        /// The step counter (equal to `T`).
        t: usize,
    },
}

/// A Gaussian user hotspot: its centre and how many users were drawn around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hotspot {
    /// Centre, metres.
    pub centre: DVec2,
    /// Number of users drawn into it (`floor(share · M)`).
    pub users: usize,
}

/// The multi-drone mobile-access environment of ENVIRONMENT.md.
///
/// Built ready to step (the constructor performs `reset(Some(seed))`). All randomness comes
/// from one `ChaCha8Rng` (episode stream) plus, for the `fixed` layout, one seeded from
/// `users.seed` at construction.
#[derive(Debug, Clone)]
pub struct DroneEnv {
    sc: Scenario,
    rng: ChaCha8Rng,
    n: usize,
    m: usize,
    area: f64,
    h2: f64,
    coverage_radius: f64,
    snr_budget_db: f64,
    /// SNR (dB) above which `log2(1 + SNR) > η_max` for sure (a 1e-9 dB margin), so the cap
    /// decides without evaluating the logarithm.
    eta_cap_snr_db: f64,
    fixed_hotspots: Vec<Hotspot>,
    fixed_users: Vec<DVec2>,
    hotspots: Vec<Hotspot>,
    drones: Vec<DVec2>,
    users: Vec<DVec2>,
    alive: Vec<bool>,
    schedule: Vec<FailureEvent>,
    t: usize,
    serving: Vec<Option<usize>>,
    snr_db: Vec<f64>,
    /// Per user: the bits of the squared horizontal distance the SNR was last evaluated at,
    /// and that SNR. The SNR is a pure function of it, so a hovering drone's users skip the
    /// logarithm with bit-identical results.
    snr_memo: Vec<(u64, f64)>,
    rate_bps: Vec<f64>,
    satisfaction: Vec<f64>,
    load: Vec<usize>,
    metrics: StepMetrics,
    boundary_hit: Vec<bool>,
    collision: Vec<bool>,
    last_actions: Vec<Option<usize>>,
    last_rewards: Vec<f64>,
    last_newly_failed: Vec<usize>,
}

impl DroneEnv {
    /// Validates `scenario`, draws the `fixed` layout (from `users.seed`) and resets with `seed`.
    pub fn new(scenario: Scenario, seed: u64) -> Result<Self, EnvError> {
        scenario.validate()?;
        let n = scenario.drones.count;
        let m = scenario.users.count;
        let area = scenario.world.area_m;
        let h = scenario.drones.altitude_m;
        let (fixed_hotspots, fixed_users) = match scenario.users.layout {
            UserLayout::Fixed => {
                let mut rng = ChaCha8Rng::seed_from_u64(scenario.users.seed);
                draw_users(&scenario.users, area, &mut rng)
            }
            UserLayout::Explicit => (
                Vec::new(),
                scenario
                    .users
                    .positions
                    .iter()
                    .map(|p| DVec2::from_array(*p))
                    .collect(),
            ),
            UserLayout::PerEpisode => (Vec::new(), Vec::new()),
        };
        let coverage_radius = scenario.link.coverage_radius_m(h);
        let snr_budget_db = scenario.link.snr_budget_db();
        let eta_cap_snr_db = 10.0 * libm::log10(libm::exp2(scenario.link.eta_max) - 1.0) + 1e-9;
        let mut env = Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
            n,
            m,
            area,
            h2: h * h,
            coverage_radius,
            snr_budget_db,
            eta_cap_snr_db,
            fixed_hotspots,
            fixed_users,
            hotspots: Vec::new(),
            drones: vec![DVec2::ZERO; n],
            users: vec![DVec2::ZERO; m],
            alive: vec![true; n],
            schedule: Vec::new(),
            t: 0,
            serving: vec![None; m],
            snr_db: vec![f64::NEG_INFINITY; m],
            snr_memo: vec![(f64::NAN.to_bits(), f64::NEG_INFINITY); m],
            rate_bps: vec![0.0; m],
            satisfaction: vec![0.0; m],
            load: vec![0; n],
            metrics: StepMetrics::default(),
            boundary_hit: vec![false; n],
            collision: vec![false; n],
            last_actions: vec![None; n],
            last_rewards: vec![0.0; n],
            last_newly_failed: Vec::with_capacity(n),
            sc: scenario,
        };
        env.reset(Some(seed));
        Ok(env)
    }

    /// Starts an episode; `Some(seed)` restarts the RNG stream, `None` continues it.
    /// Returns the observations (`N × D`, row-major) and the info of the reset state (`t = 0`).
    pub fn reset(&mut self, seed: Option<u64>) -> (Vec<f64>, StepInfo) {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        // users (and hotspots)
        if self.sc.users.layout == UserLayout::PerEpisode {
            let (h, u) = draw_users(&self.sc.users, self.area, &mut self.rng);
            self.hotspots = h;
            self.users = u;
        } else {
            self.hotspots.clone_from(&self.fixed_hotspots);
            self.users.clone_from(&self.fixed_users);
        }
        // drones
        let d = &self.sc.drones;
        for i in 0..self.n {
            self.drones[i] = match d.start {
                StartLayout::Depot => DVec2::new(
                    0.5 * self.area + (i as f64 - (self.n as f64 - 1.0) / 2.0) * d.depot_spacing_m,
                    d.depot_y * self.area,
                )
                .clamp(DVec2::ZERO, DVec2::splat(self.area)),
                StartLayout::Random => DVec2::new(
                    self.rng.random::<f64>() * self.area,
                    self.rng.random::<f64>() * self.area,
                ),
                StartLayout::Explicit => DVec2::from_array(d.positions[i]),
            };
        }
        // failure schedule of this episode
        self.schedule.clear();
        let mal = &self.sc.malfunction;
        if !mal.events.is_empty() {
            self.schedule.extend_from_slice(&mal.events);
        } else if mal.prob > 0.0 && self.rng.random::<f64>() < mal.prob {
            let [a, b] = mal.steps;
            let mut candidates: Vec<usize> = (0..self.n).collect();
            for _ in 0..mal.count {
                let step = self.rng.random_range(a..=b);
                let k = self.rng.random_range(0..candidates.len());
                let drone = candidates.remove(k);
                self.schedule.push(FailureEvent { drone, step });
            }
        }
        self.alive.fill(true);
        self.t = 0;
        self.last_actions.fill(None);
        self.last_rewards.fill(0.0);
        self.last_newly_failed.clear();
        self.boundary_hit.fill(false);
        self.associate();
        self.flag_collisions();
        let mut info = StepInfo::default();
        self.info_into(&mut info);
        (self.observations(), info)
    }

    /// A clone of the environment's episode RNG stream, for a trainer checkpoint.
    ///
    /// The training environment is reset with `seed = None` each epoch; after restoring the
    /// stream with [`Self::set_rng_state`], the next `reset(None)` continues exactly as the
    /// original would have.
    ///
    /// The RNG is the only state that persists across resets, so it is all a checkpoint needs:
    /// `reset` redraws everything else from the scenario and this stream — the `fixed` layout's
    /// users and hotspots are drawn once at construction from `users.seed` (a function of the
    /// scenario alone) and copied in at every reset; `per_episode` layouts, `random` starts,
    /// the failure schedule and the users' walk are drawn from this stream; positions, alive
    /// flags, `t` and the last step's actions/rewards are overwritten by `reset`.
    pub fn rng_state(&self) -> ChaCha8Rng {
        self.rng.clone()
    }

    /// Replaces the environment's episode RNG stream (see [`Self::rng_state`]). Only the
    /// stream changes; call `reset(None)` to start the next episode from it.
    pub fn set_rng_state(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }

    /// Advances every drone by its action, in the order of ENVIRONMENT.md ("One step").
    ///
    /// `actions` holds one id `< 5` per drone (a failed drone's action is checked, then ignored).
    /// Allocates a fresh [`Step`]; [`Self::step_into`] reuses one.
    pub fn step(&mut self, actions: &[usize]) -> Result<Step, EnvError> {
        let mut out = Step::default();
        self.step_into(actions, &mut out)?;
        Ok(out)
    }

    /// [`Self::step`] writing into `out`, reusing its vectors (and those of `out.info`): after
    /// the first call with a given `out`, a step allocates nothing. Every field of `out` is
    /// overwritten, whatever it held before (e.g. a `Step::default()`). On error nothing has
    /// changed, neither the environment nor `out`.
    #[allow(clippy::needless_range_loop)] // the move loop updates four per-drone arrays
    pub fn step_into(&mut self, actions: &[usize], out: &mut Step) -> Result<(), EnvError> {
        if actions.len() != self.n {
            return Err(EnvError::ActionCount {
                expected: self.n,
                got: actions.len(),
            });
        }
        if let Some((drone, &action)) = actions
            .iter()
            .enumerate()
            .find(|(_, a)| **a >= ACTION_COUNT)
        {
            return Err(EnvError::ActionOutOfRange {
                drone,
                action,
                count: ACTION_COUNT,
            });
        }
        let t_max = self.sc.world.episode_steps;
        if self.t >= t_max {
            return Err(EnvError::EpisodeOver { t: self.t });
        }
        let t = self.t + 1;
        // 1. failures due at this step
        self.last_newly_failed.clear();
        for e in &self.schedule {
            if e.step == t && self.alive[e.drone] {
                self.alive[e.drone] = false;
                self.last_newly_failed.push(e.drone);
            }
        }
        self.last_newly_failed.sort_unstable();
        // 2. alive drones move (clipped, boundary hits)
        let v = self.sc.drones.speed;
        let hi = DVec2::splat(self.area);
        for i in 0..self.n {
            self.boundary_hit[i] = false;
            if !self.alive[i] {
                self.last_actions[i] = None;
                continue;
            }
            self.last_actions[i] = Some(actions[i]);
            let target = self.drones[i] + v * action_direction(actions[i]);
            let clipped = target.clamp(DVec2::ZERO, hi);
            self.boundary_hit[i] = clipped != target;
            self.drones[i] = clipped;
        }
        // 3. users walk
        let us = self.sc.users.speed;
        if us > 0.0 {
            for u in &mut self.users {
                let theta = std::f64::consts::TAU * self.rng.random::<f64>();
                let (s, c) = libm::sincos(theta);
                *u = (*u + us * DVec2::new(c, s)).clamp(DVec2::ZERO, hi);
            }
        }
        // 4. association, rates, metrics
        self.associate();
        // 5. rewards
        self.flag_collisions();
        let r = &self.sc.reward;
        for i in 0..self.n {
            self.last_rewards[i] = if self.alive[i] {
                self.metrics.qos
                    - r.c_bnd * f64::from(u8::from(self.boundary_hit[i]))
                    - r.c_col * f64::from(u8::from(self.collision[i]))
            } else {
                0.0
            };
        }
        // 6. observations, time limit
        self.t = t;
        out.rewards.clone_from(&self.last_rewards);
        out.truncated.clear();
        out.truncated.resize(self.n, t == t_max);
        out.terminated.clear();
        out.terminated.extend(self.alive.iter().map(|a| !a));
        self.info_into(&mut out.info);
        out.observations.clear();
        out.observations
            .resize(self.n * self.observation_dim(), 0.0);
        self.observe_into(&mut out.observations);
        Ok(())
    }

    /// The info of the current state (newly failed = those of the last step).
    fn info_into(&self, info: &mut StepInfo) {
        info.t = self.t;
        info.metrics = self.metrics;
        // capacity N up front, so a failure later in the episode does not allocate
        info.newly_failed.clear();
        info.newly_failed.reserve(self.n);
        info.newly_failed.extend_from_slice(&self.last_newly_failed);
        info.failed.clear();
        info.failed.reserve(self.n);
        info.failed.extend((0..self.n).filter(|&i| !self.alive[i]));
        info.boundary_hit.clone_from(&self.boundary_hit);
        info.collision.clone_from(&self.collision);
    }

    /// Best-SNR association over alive drones, equal bandwidth sharing, capped Shannon rate,
    /// satisfaction and the step metrics, for the current positions.
    fn associate(&mut self) {
        let link = &self.sc.link;
        self.load.fill(0);
        for (u, user) in self.users.iter().enumerate() {
            // The path loss grows strictly with distance, so the highest SNR is the nearest
            // drone; strict `<` sends ties to the lower id.
            let mut best: Option<(usize, f64)> = None;
            for (i, drone) in self.drones.iter().enumerate() {
                if !self.alive[i] {
                    continue;
                }
                let d2 = drone.distance_squared(*user);
                if best.is_none_or(|(_, b)| d2 < b) {
                    best = Some((i, d2));
                }
            }
            self.serving[u] = None;
            self.snr_db[u] = f64::NEG_INFINITY;
            if let Some((i, d2)) = best {
                let memo = &mut self.snr_memo[u];
                if memo.0 != d2.to_bits() {
                    let d = (d2 + self.h2).sqrt();
                    *memo = (d2.to_bits(), self.snr_budget_db - link.path_loss_db(d));
                }
                let snr = memo.1;
                self.snr_db[u] = snr;
                if snr >= link.snr_min_db {
                    self.serving[u] = Some(i);
                    self.load[i] += 1;
                }
            }
        }
        let (mut served, mut q_sum, mut rate_sum) = (0usize, 0.0, 0.0);
        for u in 0..self.m {
            match self.serving[u] {
                Some(i) => {
                    let snr = self.snr_db[u];
                    let rate = if snr >= self.eta_cap_snr_db {
                        link.bandwidth_hz / self.load[i] as f64 * link.eta_max
                    } else {
                        link.rate_bps(snr, self.load[i])
                    };
                    let q = link.satisfaction(rate);
                    self.rate_bps[u] = rate;
                    self.satisfaction[u] = q;
                    served += 1;
                    q_sum += q;
                    rate_sum += rate;
                }
                None => {
                    self.rate_bps[u] = 0.0;
                    self.satisfaction[u] = 0.0;
                }
            }
        }
        let m = self.m as f64;
        let overlap_d = link.overlap_distance_m;
        let overlap_d2 = overlap_d * overlap_d;
        let mut overlap = 0;
        for i in 0..self.n {
            for j in i + 1..self.n {
                if self.alive[i]
                    && self.alive[j]
                    && self.drones[i].distance_squared(self.drones[j]) < overlap_d2
                {
                    overlap += 1;
                }
            }
        }
        self.metrics = StepMetrics {
            support_rate: served as f64 / m,
            qos: q_sum / m,
            served_qos: if served > 0 {
                q_sum / served as f64
            } else {
                0.0
            },
            mean_rate_gbps: if served > 0 {
                rate_sum / served as f64 / 1e9
            } else {
                0.0
            },
            coverage_overlap: overlap,
        };
    }

    fn flag_collisions(&mut self) {
        let d2 = self.sc.reward.d_min_m * self.sc.reward.d_min_m;
        self.collision.fill(false);
        for i in 0..self.n {
            for j in i + 1..self.n {
                if self.alive[i]
                    && self.alive[j]
                    && self.drones[i].distance_squared(self.drones[j]) < d2
                {
                    self.collision[i] = true;
                    self.collision[j] = true;
                }
            }
        }
    }

    /// Writes the observations of every drone (`N × D`, row-major) into `out`.
    ///
    /// # Panics
    /// When `out.len() != n_agents() · observation_dim()` (a programming error, not user data).
    pub fn observe_into(&self, out: &mut [f64]) {
        let dim = self.observation_dim();
        assert_eq!(
            out.len(),
            self.n * dim,
            "observation buffer has the wrong length"
        );
        out.fill(0.0);
        let l = self.area;
        let m = self.m as f64;
        for i in 0..self.n {
            if !self.alive[i] {
                continue;
            }
            let row = &mut out[i * dim..(i + 1) * dim];
            let p = self.drones[i];
            row[0] = p.x / l;
            row[1] = p.y / l;
            let mut k = 2;
            for j in 0..self.n {
                if j == i {
                    continue;
                }
                let rel = (self.drones[j] - p) / l;
                row[k] = rel.x;
                row[k + 1] = rel.y;
                row[k + 2] = f64::from(u8::from(self.alive[j]));
                k += 3;
            }
            let mut quad = [0usize; 4];
            for (u, user) in self.users.iter().enumerate() {
                if self.serving[u].is_some() {
                    continue;
                }
                let d = *user - p;
                let q = match (d.x >= 0.0, d.y >= 0.0) {
                    (true, true) => 0,   // NE
                    (false, true) => 1,  // NW
                    (false, false) => 2, // SW
                    (true, false) => 3,  // SE
                };
                quad[q] += 1;
            }
            let layout = crate::record::ObservationLayout::of(self.n);
            debug_assert_eq!(layout.unserved_quadrants[0], k);
            for (&c, count) in layout.unserved_quadrants.iter().zip(quad) {
                row[c] = count as f64 / m;
            }
            row[layout.served] = self.load[i] as f64 / m;
        }
    }

    /// The observations of every drone in the current state (`N × D`, row-major).
    pub fn observations(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.n * self.observation_dim()];
        self.observe_into(&mut out);
        out
    }

    /// Writes the global state into `out` (length [`Self::state_dim`]): per drone `x/L, y/L,
    /// alive`, then the fraction of all users that are unserved in each cell of a `G × G` grid
    /// (row-major from the south-west cell, x fastest).
    ///
    /// # Panics
    /// When `out.len() != state_dim()`.
    pub fn state_into(&self, out: &mut [f64]) {
        assert_eq!(
            out.len(),
            self.state_dim(),
            "state buffer has the wrong length"
        );
        out.fill(0.0);
        let l = self.area;
        for i in 0..self.n {
            out[3 * i] = self.drones[i].x / l;
            out[3 * i + 1] = self.drones[i].y / l;
            out[3 * i + 2] = f64::from(u8::from(self.alive[i]));
        }
        let g = self.sc.world.state_grid;
        let base = 3 * self.n;
        let inc = 1.0 / self.m as f64;
        for (u, user) in self.users.iter().enumerate() {
            if self.serving[u].is_some() {
                continue;
            }
            let cell = |c: f64| ((c / l * g as f64) as usize).min(g - 1);
            out[base + cell(user.y) * g + cell(user.x)] += inc;
        }
    }

    /// Number of drones `N`.
    pub fn n_agents(&self) -> usize {
        self.n
    }

    /// Observation dimension `D = 3N + 4`.
    pub fn observation_dim(&self) -> usize {
        self.sc.observation_dim()
    }

    /// Dimension of `state()`: `3N + G²`.
    pub fn state_dim(&self) -> usize {
        self.sc.state_dim()
    }

    /// The global state (see [`Self::state_into`]).
    pub fn state(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.state_dim()];
        self.state_into(&mut out);
        out
    }

    /// Alive flags in id order.
    pub fn alive(&self) -> &[bool] {
        &self.alive
    }

    /// The scenario the environment was built from.
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// Step counter: 0 after reset, `1..=T` after each step.
    pub fn t(&self) -> usize {
        self.t
    }

    /// Whether the time limit has been reached (`t = T`).
    pub fn is_truncated(&self) -> bool {
        self.t >= self.sc.world.episode_steps
    }

    /// Drone positions in id order, metres.
    pub fn drone_positions(&self) -> &[DVec2] {
        &self.drones
    }

    /// User positions, metres.
    pub fn user_positions(&self) -> &[DVec2] {
        &self.users
    }

    /// The hotspots of the current episode (empty for an explicit layout).
    pub fn hotspots(&self) -> &[Hotspot] {
        &self.hotspots
    }

    /// Serving drone of every user in the current state.
    pub fn serving(&self) -> &[Option<usize>] {
        &self.serving
    }

    /// SNR (dB) of every user to its best alive drone (−∞ when no drone is alive).
    pub fn user_snr_db(&self) -> &[f64] {
        &self.snr_db
    }

    /// Rate of every user, bit/s (0 when unserved).
    pub fn user_rate_bps(&self) -> &[f64] {
        &self.rate_bps
    }

    /// Satisfaction `q_m` of every user.
    pub fn user_satisfaction(&self) -> &[f64] {
        &self.satisfaction
    }

    /// Number of users each drone serves.
    pub fn drone_load(&self) -> &[usize] {
        &self.load
    }

    /// Metrics of the current state.
    pub fn metrics(&self) -> StepMetrics {
        self.metrics
    }

    /// Failures scheduled for the current episode (drawn or explicit).
    pub fn failure_schedule(&self) -> &[FailureEvent] {
        &self.schedule
    }

    /// Horizontal coverage radius at which the SNR equals `snr_min`, metres.
    pub fn coverage_radius_m(&self) -> f64 {
        self.coverage_radius
    }

    /// Static facts of the world of the current episode (hotspots may change per episode with
    /// `layout = "per_episode"`).
    pub fn world_info(&self) -> WorldInfo {
        WorldInfo {
            area_m: self.area,
            altitude_m: self.sc.drones.altitude_m,
            coverage_radius_m: self.coverage_radius,
            hotspots: self.hotspots.iter().map(|h| h.centre.to_array()).collect(),
            n_drones: self.n,
            n_users: self.m,
        }
    }

    /// The current state as a record frame, with the last step's actions and rewards.
    pub fn frame(&self) -> Frame {
        Frame {
            t: self.t,
            drones: self.drones.iter().map(|p| p.to_array()).collect(),
            users: self.users.iter().map(|p| p.to_array()).collect(),
            actions: self.last_actions.clone(),
            serving: self.serving.clone(),
            alive: self.alive.clone(),
            newly_failed: self.last_newly_failed.clone(),
            rewards: self.last_rewards.clone(),
            metrics: self.metrics,
        }
    }
}

/// Draws hotspot centres and users (hotspot users first, in hotspot order, then the uniform
/// rest), all clipped to the area.
fn draw_users(cfg: &UserConfig, area: f64, rng: &mut ChaCha8Rng) -> (Vec<Hotspot>, Vec<DVec2>) {
    let [lo, hi] = cfg.hotspot_range;
    let (lo, span) = (lo * area, (hi - lo) * area);
    let sep = cfg.hotspot_min_separation * area;
    let sep2 = sep * sep;
    let m = cfg.count;
    let mut hotspots: Vec<Hotspot> = Vec::with_capacity(cfg.hotspot_shares.len());
    let mut remaining = m;
    for share in &cfg.hotspot_shares {
        // Rejection sampling; if 10 000 tries find no centre far enough from the others, the
        // candidate farthest from its nearest neighbour is taken (documented choice).
        let mut best = (DVec2::ZERO, f64::NEG_INFINITY);
        for _ in 0..10_000 {
            let c = DVec2::new(
                lo + span * rng.random::<f64>(),
                lo + span * rng.random::<f64>(),
            );
            let nearest = hotspots
                .iter()
                .map(|h| h.centre.distance_squared(c))
                .fold(f64::INFINITY, f64::min);
            if nearest > best.1 {
                best = (c, nearest);
            }
            if nearest >= sep2 {
                break;
            }
        }
        // `+ 1e-9` guards floor against shares like 0.15 · 40 = 5.999…
        let count = ((share * m as f64 + 1e-9).floor() as usize).min(remaining);
        remaining -= count;
        hotspots.push(Hotspot {
            centre: best.0,
            users: count,
        });
    }
    let hi = DVec2::splat(area);
    let mut users = Vec::with_capacity(m);
    for h in &hotspots {
        for _ in 0..h.users {
            // Box–Muller: one pair of standard normals per user.
            let u1 = 1.0 - rng.random::<f64>(); // (0, 1]
            let u2 = rng.random::<f64>();
            let r = (-2.0 * libm::log(u1)).sqrt();
            let (s, c) = libm::sincos(std::f64::consts::TAU * u2);
            let p = h.centre + cfg.hotspot_sigma_m * r * DVec2::new(c, s);
            users.push(p.clamp(DVec2::ZERO, hi));
        }
    }
    while users.len() < m {
        users.push(DVec2::new(
            rng.random::<f64>() * area,
            rng.random::<f64>() * area,
        ));
    }
    (hotspots, users)
}
