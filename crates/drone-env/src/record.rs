//! Per-step episode records: what pictures, replay pages and independent checks are drawn from.

use crate::api::StepMetrics;
use serde::{Deserialize, Serialize};

/// Static facts about the world an episode ran in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldInfo {
    /// Side `L` of the square area `[0, L]²`, metres.
    pub area_m: f64,
    /// Drone altitude `h`, metres.
    pub altitude_m: f64,
    /// Horizontal radius at which the SNR equals `snr_min` (the coverage disk), metres.
    pub coverage_radius_m: f64,
    /// Hotspot centres `[x, y]`, metres.
    pub hotspots: Vec<[f64; 2]>,
    /// Number of drones `N`.
    pub n_drones: usize,
    /// Number of users `M`.
    pub n_users: usize,
}

/// One state of an episode: `t = 0` is the reset state, `t = 1..=T` follow each step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Step counter.
    pub t: usize,
    /// Drone positions `[x, y]` in id order, metres.
    pub drones: Vec<[f64; 2]>,
    /// User positions `[x, y]`, metres.
    pub users: Vec<[f64; 2]>,
    /// The action each drone was given at this step (`None` at `t = 0` and for failed drones).
    pub actions: Vec<Option<usize>>,
    /// Serving drone of every user (`None` when unserved).
    pub serving: Vec<Option<usize>>,
    /// Alive flags in id order.
    pub alive: Vec<bool>,
    /// Drones that failed at this step.
    pub newly_failed: Vec<usize>,
    /// Per-drone reward of this step (0 at `t = 0`).
    pub rewards: Vec<f64>,
    /// Metrics of this state.
    pub metrics: StepMetrics,
}

/// A whole episode, frame by frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// The world the episode ran in.
    pub world: WorldInfo,
    /// The seed the episode was reset with, when known.
    pub seed: Option<u64>,
    /// Frames `t = 0..=T`.
    pub frames: Vec<Frame>,
}
