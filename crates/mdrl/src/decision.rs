//! Decision records: what each agent's network saw and output at every step of an episode,
//! and which action it chose — the "why" beside an environment's record of "where".
//!
//! A record is data only: the algorithm that acted fills it from the very forward pass that
//! chose the action (so recording draws no randomness and changes no action), and readers
//! (pictures, the replay page, Python) never run a network.

use serde::{Deserialize, Serialize};

/// What a decision's `values` are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ValueKind {
    /// Action values `Q(o, a)` (the arg-max is the greedy action).
    QValues,
    /// An actor's action probabilities `π(a | o)` (the arg-max is the greedy action).
    Probabilities,
}

/// One agent's decision at one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// The agent's id (its index in the environment).
    pub agent: usize,
    /// The observation row the agent acted on.
    pub obs: Vec<f64>,
    /// The network's outputs, one per action ([`DecisionRecord::values`] says what they are).
    pub values: Vec<f64>,
    /// The action taken.
    pub action: usize,
    /// Whether `action` is the greedy one (the arg-max of `values`, lowest index on ties).
    pub greedy: bool,
    /// The network's readout before its head (the quantum policy's measured `⟨Z_k⟩`); empty
    /// for a network without one.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub readout: Vec<f64>,
}

impl Decision {
    /// The decision of agent `agent` that chose `action` from `values` on `obs`.
    pub fn new(agent: usize, obs: &[f64], values: &[f64], readout: &[f64], action: usize) -> Self {
        Self {
            agent,
            obs: obs.to_vec(),
            values: values.to_vec(),
            action,
            greedy: action == qpolicy::greedy_action(values),
            readout: readout.to_vec(),
        }
    }

    /// The best value minus the second best (0 with fewer than two values): how clearly the
    /// network preferred its favourite action.
    pub fn margin(&self) -> f64 {
        let (mut best, mut second) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for &v in &self.values {
            if v > best {
                second = best;
                best = v;
            } else if v > second {
                second = v;
            }
        }
        if second.is_finite() {
            best - second
        } else {
            0.0
        }
    }
}

/// An episode's decisions: `steps[t − 1]` holds the decisions that led from state `t − 1` to
/// state `t` (`t = 1..=T`), one per agent alive before the step, in id order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionRecord {
    /// What every decision's `values` are.
    pub values: ValueKind,
    /// Per step, the alive agents' decisions.
    pub steps: Vec<Vec<Decision>>,
}

/// Characters of one `f64` in JSON at most: serde_json writes the shortest round-trip form,
/// at most 17 significant digits, a sign, a point and an exponent `e-308` (24), plus a comma.
const F64_JSON_CHARS: usize = 25;

/// Characters of one decision's fixed part at most: the keys, the braces, the agent id and
/// action (20 digits each) and `"greedy":false`.
const DECISION_JSON_OVERHEAD: usize = 160;

impl DecisionRecord {
    /// An empty record of `values`.
    pub fn new(values: ValueKind) -> Self {
        Self {
            values,
            steps: Vec::new(),
        }
    }

    /// The bound on the JSON size of a record of `steps` steps with at most `agents`
    /// decisions each, observations of `obs_dim` entries, `actions` values and a readout of
    /// at most `readout` entries: `steps · (2 + agents · (160 + 25 · (obs_dim + actions +
    /// readout))) + 64` bytes. A record holds at most one decision per agent and step, so its
    /// size is linear in the episode length and fixed by the shapes.
    pub fn json_bound(
        steps: usize,
        agents: usize,
        obs_dim: usize,
        actions: usize,
        readout: usize,
    ) -> usize {
        let per_decision = DECISION_JSON_OVERHEAD + F64_JSON_CHARS * (obs_dim + actions + readout);
        steps * (2 + agents * per_decision) + 64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn margin_is_best_minus_second_best() {
        let check = |values: &[f64], expected: f64| {
            let d = Decision::new(0, &[], values, &[], 0);
            assert_eq!(d.margin(), expected, "{values:?}");
        };
        check(&[1.0, 3.0, 2.5], 0.5);
        check(&[3.0, 3.0, 1.0], 0.0);
        check(&[-1.0, -4.0], 3.0);
        check(&[2.0], 0.0);
        check(&[], 0.0);
    }

    #[test]
    fn greedy_is_the_arg_max_with_the_lowest_index_on_ties() {
        assert!(Decision::new(0, &[], &[1.0, 2.0, 2.0], &[], 1).greedy);
        assert!(!Decision::new(0, &[], &[1.0, 2.0, 2.0], &[], 2).greedy);
    }

    /// Every value at its longest JSON form stays within the bound.
    #[test]
    fn the_longest_record_of_a_shape_is_within_its_bound() {
        let long = -1.234_567_890_123_456_7e-300;
        let (steps, agents, obs, actions, readout) = (7, 3, 13, 5, 5);
        let decision = Decision {
            agent: usize::MAX,
            obs: vec![long; obs],
            values: vec![long; actions],
            action: usize::MAX,
            greedy: false,
            readout: vec![long; readout],
        };
        let record = DecisionRecord {
            values: ValueKind::Probabilities,
            steps: vec![vec![decision; agents]; steps],
        };
        let bytes = serde_json::to_vec(&record).expect("json").len();
        let bound = DecisionRecord::json_bound(steps, agents, obs, actions, readout);
        assert!(bytes <= bound, "{bytes} > {bound}");
    }
}
