//! Per-step episode records: what pictures, replay pages and independent checks are drawn from.

use crate::api::StepMetrics;
use serde::{Deserialize, Serialize};

/// The actions' names, by id (see [`crate::ACTION_COUNT`]).
pub const ACTION_NAMES: [&str; crate::ACTION_COUNT] = ["hover", "north", "south", "east", "west"];

/// Where the user counts sit in a drone's observation row (docs/environment.md): after its own
/// position and the other drones' offsets and alive flags come the fractions of all users that
/// are unserved in each quadrant around it, then the fraction it serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ObservationLayout {
    /// Indices of the unserved fractions in the quadrants NE, NW, SW, SE.
    pub unserved_quadrants: [usize; 4],
    /// Index of the fraction of all users the drone serves.
    pub served: usize,
}

impl ObservationLayout {
    /// The layout of an observation row with `n_drones` drones.
    pub fn of(n_drones: usize) -> Self {
        let k = 2 + 3 * n_drones.saturating_sub(1);
        Self {
            unserved_quadrants: [k, k + 1, k + 2, k + 3],
            served: k + 4,
        }
    }
}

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
