//! The scenario: every constant of the model (ENVIRONMENT.md), as serde structs whose
//! defaults are the spec's values.
//!
//! Every section is `#[serde(default, deny_unknown_fields)]`, so a partial TOML table fills the
//! rest from the defaults and a misspelt key is an error naming it. [`Scenario::validate`]
//! checks value ranges and names the offending key path (e.g. `drones.speed`).

use serde::{Deserialize, Serialize};

/// A complete environment scenario. `Scenario::default()` is the spec's `nominal` scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Area and episode length.
    pub world: WorldConfig,
    /// Drone count, altitude, step length and start layout.
    pub drones: DroneConfig,
    /// User count, hotspot layout and mobility.
    pub users: UserConfig,
    /// Link budget, association threshold and rate model.
    pub link: LinkConfig,
    /// Reward penalty terms.
    pub reward: RewardConfig,
    /// Random or scheduled drone failures.
    pub malfunction: MalfunctionConfig,
}

impl Scenario {
    /// The spec's `nominal` scenario (no failures); the same as `Scenario::default()`.
    pub fn nominal() -> Self {
        Self::default()
    }

    /// The spec's `malfunction` scenario: one random failure in every episode
    /// (`malfunction.prob = 1`), steps drawn from `[10, 20]`.
    pub fn malfunction() -> Self {
        let mut s = Self::default();
        s.malfunction.prob = 1.0;
        s
    }

    /// Observation dimension of one drone, `D = 3N + 4` (`N` = `drones.count`).
    pub fn observation_dim(&self) -> usize {
        3 * self.drones.count + 4
    }

    /// Dimension of the global `state()`: `3N + G²` (`G` = `world.state_grid`).
    pub fn state_dim(&self) -> usize {
        3 * self.drones.count + self.world.state_grid * self.world.state_grid
    }

    /// Checks every value range; the error names the key path and the expected value.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let w = &self.world;
        positive("world.area_m", w.area_m)?;
        if w.episode_steps == 0 {
            return Err(ScenarioError::new(
                "world.episode_steps",
                0,
                "an integer ≥ 1",
            ));
        }
        if w.state_grid == 0 {
            return Err(ScenarioError::new("world.state_grid", 0, "an integer ≥ 1"));
        }

        let d = &self.drones;
        if d.count == 0 {
            return Err(ScenarioError::new("drones.count", 0, "an integer ≥ 1"));
        }
        positive("drones.altitude_m", d.altitude_m)?;
        non_negative("drones.speed", d.speed)?;
        non_negative("drones.depot_spacing_m", d.depot_spacing_m)?;
        unit_interval("drones.depot_y", d.depot_y)?;
        match d.start {
            StartLayout::Explicit => {
                if d.positions.len() != d.count {
                    return Err(ScenarioError::new(
                        "drones.positions",
                        format!("{} positions", d.positions.len()),
                        format!(
                            "drones.count = {} positions for start = \"explicit\"",
                            d.count
                        ),
                    ));
                }
                for (i, p) in d.positions.iter().enumerate() {
                    inside(&format!("drones.positions[{i}]"), *p, w.area_m)?;
                }
            }
            _ => {
                if !d.positions.is_empty() {
                    return Err(ScenarioError::new(
                        "drones.positions",
                        format!("{} positions", d.positions.len()),
                        "empty unless drones.start = \"explicit\"",
                    ));
                }
            }
        }

        let u = &self.users;
        if u.count == 0 {
            return Err(ScenarioError::new("users.count", 0, "an integer ≥ 1"));
        }
        non_negative("users.speed", u.speed)?;
        non_negative("users.hotspot_sigma_m", u.hotspot_sigma_m)?;
        let mut share_sum = 0.0;
        for (i, s) in u.hotspot_shares.iter().enumerate() {
            unit_interval(&format!("users.hotspot_shares[{i}]"), *s)?;
            share_sum += s;
        }
        if share_sum > 1.0 + 1e-12 {
            return Err(ScenarioError::new(
                "users.hotspot_shares",
                format!("sum {share_sum}"),
                "shares summing to at most 1",
            ));
        }
        let [lo, hi] = u.hotspot_range;
        unit_interval("users.hotspot_range[0]", lo)?;
        unit_interval("users.hotspot_range[1]", hi)?;
        if lo > hi {
            return Err(ScenarioError::new(
                "users.hotspot_range",
                format!("[{lo}, {hi}]"),
                "lower bound ≤ upper bound",
            ));
        }
        non_negative("users.hotspot_min_separation", u.hotspot_min_separation)?;
        match u.layout {
            UserLayout::Explicit => {
                if u.positions.len() != u.count {
                    return Err(ScenarioError::new(
                        "users.positions",
                        format!("{} positions", u.positions.len()),
                        format!(
                            "users.count = {} positions for layout = \"explicit\"",
                            u.count
                        ),
                    ));
                }
                for (i, p) in u.positions.iter().enumerate() {
                    inside(&format!("users.positions[{i}]"), *p, w.area_m)?;
                }
            }
            _ => {
                if !u.positions.is_empty() {
                    return Err(ScenarioError::new(
                        "users.positions",
                        format!("{} positions", u.positions.len()),
                        "empty unless users.layout = \"explicit\"",
                    ));
                }
            }
        }

        let l = &self.link;
        finite("link.tx_power_dbm", l.tx_power_dbm)?;
        finite("link.tx_gain_dbi", l.tx_gain_dbi)?;
        finite("link.rx_gain_dbi", l.rx_gain_dbi)?;
        positive("link.bandwidth_hz", l.bandwidth_hz)?;
        finite("link.noise_figure_db", l.noise_figure_db)?;
        finite("link.thermal_noise_dbm_hz", l.thermal_noise_dbm_hz)?;
        finite("link.path_loss_ref_db", l.path_loss_ref_db)?;
        non_negative("link.path_loss_log_coeff", l.path_loss_log_coeff)?;
        non_negative("link.oxygen_db_per_m", l.oxygen_db_per_m)?;
        if l.path_loss_log_coeff == 0.0 && l.oxygen_db_per_m == 0.0 {
            return Err(ScenarioError::new(
                "link.path_loss_log_coeff",
                0.0,
                "a path loss that grows with distance (log coefficient or oxygen term > 0)",
            ));
        }
        finite("link.snr_min_db", l.snr_min_db)?;
        positive("link.eta_max", l.eta_max)?;
        positive("link.rate_req_bps", l.rate_req_bps)?;
        non_negative("link.overlap_distance_m", l.overlap_distance_m)?;

        let r = &self.reward;
        non_negative("reward.c_bnd", r.c_bnd)?;
        non_negative("reward.c_col", r.c_col)?;
        non_negative("reward.d_min_m", r.d_min_m)?;

        let m = &self.malfunction;
        unit_interval("malfunction.prob", m.prob)?;
        if m.count > d.count {
            return Err(ScenarioError::new(
                "malfunction.count",
                m.count,
                format!("at most drones.count = {}", d.count),
            ));
        }
        let [a, b] = m.steps;
        if a == 0 || a > b || b > w.episode_steps {
            return Err(ScenarioError::new(
                "malfunction.steps",
                format!("[{a}, {b}]"),
                format!(
                    "1 ≤ first ≤ last ≤ world.episode_steps = {}",
                    w.episode_steps
                ),
            ));
        }
        for (i, e) in m.events.iter().enumerate() {
            if e.drone >= d.count {
                return Err(ScenarioError::new(
                    format!("malfunction.events[{i}].drone"),
                    e.drone,
                    format!("a drone id < drones.count = {}", d.count),
                ));
            }
            if e.step == 0 || e.step > w.episode_steps {
                return Err(ScenarioError::new(
                    format!("malfunction.events[{i}].step"),
                    e.step,
                    format!("1 ≤ step ≤ world.episode_steps = {}", w.episode_steps),
                ));
            }
        }
        Ok(())
    }
}

/// A scenario value out of range: the key path, the value and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scenario key `{key}` = {value}: expected {expected}")]
pub struct ScenarioError {
    /// Dotted key path inside the scenario, e.g. `drones.speed` or `malfunction.events[0].drone`.
    pub key: String,
    /// The offending value, rendered.
    pub value: String,
    /// What would have been accepted.
    pub expected: String,
}

impl ScenarioError {
    fn new(key: impl Into<String>, value: impl ToString, expected: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }
}

fn finite(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::new(key, v, "a finite number"))
    }
}

fn positive(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::new(key, v, "a finite number > 0"))
    }
}

fn non_negative(key: &str, v: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ScenarioError::new(key, v, "a finite number ≥ 0"))
    }
}

fn unit_interval(key: &str, v: f64) -> Result<(), ScenarioError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ScenarioError::new(key, v, "a number in [0, 1]"))
    }
}

fn inside(key: &str, p: [f64; 2], area: f64) -> Result<(), ScenarioError> {
    if p.iter().all(|c| (0.0..=area).contains(c)) {
        Ok(())
    } else {
        Err(ScenarioError::new(
            key,
            format!("[{}, {}]", p[0], p[1]),
            format!("a point inside [0, {area}]²"),
        ))
    }
}

/// `[world]`: the square area and the episode length.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Side `L` of the square area `[0, L]²`, metres (default 100).
    pub area_m: f64,
    /// Episode length `T` in steps; the episode is truncated at `t = T` (default 40).
    pub episode_steps: usize,
    /// Cells per side of the grid of unserved fractions in `state()` (default 4, i.e. 4×4).
    pub state_grid: usize,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            area_m: 100.0,
            episode_steps: 40,
            state_grid: 4,
        }
    }
}

/// How the drones are placed at reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum StartLayout {
    /// Drone i at `x = 0.5 L + (i − (N−1)/2) · depot_spacing_m`, `y = depot_y · L`.
    #[default]
    Depot,
    /// Uniform in the area, from the episode's RNG.
    Random,
    /// `drones.positions`, one per drone.
    Explicit,
}

/// `[drones]`: count, altitude, step length and start layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DroneConfig {
    /// Number of drones `N` (default 4).
    pub count: usize,
    /// Fixed altitude `h`, metres (default 20).
    pub altitude_m: f64,
    /// Step length `v` of one move, metres (default 8).
    pub speed: f64,
    /// Start layout (default `"depot"`).
    pub start: StartLayout,
    /// Depot spacing between neighbouring drones along x, metres (default 6).
    pub depot_spacing_m: f64,
    /// Depot row as a fraction of `L` (default 0.1).
    pub depot_y: f64,
    /// Explicit start positions `[x, y]` in metres (only with `start = "explicit"`).
    pub positions: Vec<[f64; 2]>,
}

impl Default for DroneConfig {
    fn default() -> Self {
        Self {
            count: 4,
            altitude_m: 20.0,
            speed: 8.0,
            start: StartLayout::Depot,
            depot_spacing_m: 6.0,
            depot_y: 0.1,
            positions: Vec::new(),
        }
    }
}

/// How (and when) the users are placed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum UserLayout {
    /// Hotspots drawn once per scenario from `users.seed`.
    #[default]
    Fixed,
    /// Hotspots drawn at every reset from the episode's RNG.
    PerEpisode,
    /// `users.positions`, one per user; no hotspots.
    Explicit,
}

/// `[users]`: count, hotspot layout and mobility.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UserConfig {
    /// Number of users `M` (default 40).
    pub count: usize,
    /// Layout mode (default `"fixed"`).
    pub layout: UserLayout,
    /// Seed of the `fixed` layout (default 0).
    pub seed: u64,
    /// Random-walk step length per env step, metres (default 0: static users).
    pub speed: f64,
    /// Share of `M` in each Gaussian hotspot; hotspot k holds `floor(share_k · M)` users
    /// (default 0.30, 0.20, 0.15, 0.15); the rest are uniform in the area.
    pub hotspot_shares: Vec<f64>,
    /// Standard deviation of a hotspot, metres (default 6).
    pub hotspot_sigma_m: f64,
    /// Hotspot centres are uniform in `[lo · L, hi · L]²` (default `[0.15, 0.85]`).
    pub hotspot_range: [f64; 2],
    /// Minimum distance between hotspot centres as a fraction of `L` (default 0.3).
    pub hotspot_min_separation: f64,
    /// Explicit user positions `[x, y]` in metres (only with `layout = "explicit"`).
    pub positions: Vec<[f64; 2]>,
}

impl Default for UserConfig {
    fn default() -> Self {
        Self {
            count: 40,
            layout: UserLayout::Fixed,
            seed: 0,
            speed: 0.0,
            hotspot_shares: vec![0.30, 0.20, 0.15, 0.15],
            hotspot_sigma_m: 6.0,
            hotspot_range: [0.15, 0.85],
            hotspot_min_separation: 0.3,
            positions: Vec::new(),
        }
    }
}

/// `[link]`: the 60 GHz air-to-ground link budget and the rate model.
///
/// `PL(d) = path_loss_ref_db + path_loss_log_coeff · log10(d) + oxygen_db_per_m · d` dB,
/// `SNR = tx_power_dbm + tx_gain_dbi + rx_gain_dbi − PL − N0`,
/// `N0 = thermal_noise_dbm_hz + 10 log10(bandwidth_hz) + noise_figure_db` dBm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkConfig {
    /// Transmit power `Pt`, dBm (default 20).
    pub tx_power_dbm: f64,
    /// Transmit antenna gain `Gt`, dBi (default 10).
    pub tx_gain_dbi: f64,
    /// Receive antenna gain `Gr`, dBi (default 10).
    pub rx_gain_dbi: f64,
    /// Channel bandwidth `B`, Hz (default 2.16e9).
    pub bandwidth_hz: f64,
    /// Receiver noise figure `NF`, dB (default 10).
    pub noise_figure_db: f64,
    /// Thermal noise density, dBm/Hz (default −174).
    pub thermal_noise_dbm_hz: f64,
    /// Path loss at 1 m, dB (default 68.0: free space at λ = 5 mm).
    pub path_loss_ref_db: f64,
    /// Coefficient of `log10(d)` in the path loss (default 20).
    pub path_loss_log_coeff: f64,
    /// Oxygen absorption, dB/m (default 0.015).
    pub oxygen_db_per_m: f64,
    /// Association threshold `snr_min`, dB (default 12).
    pub snr_min_db: f64,
    /// Spectral-efficiency cap `η_max`, bit/s/Hz (default 2.14).
    pub eta_max: f64,
    /// Required rate `R_req` of a user, bit/s (default 0.5e9).
    pub rate_req_bps: f64,
    /// Distance below which two alive drones count as one `coverage_overlap` pair, m
    /// (default 50: the spec's "closer than 2 · 25 m", a literal, not twice the computed
    /// coverage radius of 25.3 m).
    pub overlap_distance_m: f64,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            tx_power_dbm: 20.0,
            tx_gain_dbi: 10.0,
            rx_gain_dbi: 10.0,
            bandwidth_hz: 2.16e9,
            noise_figure_db: 10.0,
            thermal_noise_dbm_hz: -174.0,
            path_loss_ref_db: 68.0,
            path_loss_log_coeff: 20.0,
            oxygen_db_per_m: 0.015,
            snr_min_db: 12.0,
            eta_max: 2.14,
            rate_req_bps: 0.5e9,
            overlap_distance_m: 50.0,
        }
    }
}

/// `[reward]`: the per-drone penalty terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Cost of a clipped (boundary) move (default 0.05).
    pub c_bnd: f64,
    /// Cost of being closer than `d_min_m` to another alive drone (default 0.1).
    pub c_col: f64,
    /// Collision distance `d_min`, metres (default 5).
    pub d_min_m: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            c_bnd: 0.05,
            c_col: 0.1,
            d_min_m: 5.0,
        }
    }
}

/// One scheduled failure: `drone` fails at the start of the `step`-th call of `step()`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureEvent {
    /// The failing drone's id.
    pub drone: usize,
    /// The step (counted from 1) at whose start it fails.
    pub step: usize,
}

/// `[malfunction]`: random failures, or an explicit schedule that wins over them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MalfunctionConfig {
    /// Probability that an episode has failures (default 0; 1 in the `malfunction` scenario).
    pub prob: f64,
    /// Number of failing drones in such an episode (default 1).
    pub count: usize,
    /// Inclusive range the failure step is drawn from (default `[10, 20]`).
    pub steps: [usize; 2],
    /// Explicit failures; when non-empty the random draw is skipped.
    pub events: Vec<FailureEvent>,
}

impl Default for MalfunctionConfig {
    fn default() -> Self {
        Self {
            prob: 0.0,
            count: 1,
            steps: [10, 20],
            events: Vec::new(),
        }
    }
}
