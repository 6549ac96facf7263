//! The `[vdn]` and `[qmix]` sections: the constants of the value-decomposition learners
//! (MARL.md) beyond the replay constants they share with the paper's loop (`[train]`: γ,
//! batch size, buffer capacity, warmup, `train_every`, loss, target update, gradient clip,
//! Adam, exploration).

use serde::{Deserialize, Serialize};

use super::CheckError;

/// The `[vdn]` section: VDN's own constants (Sunehag et al. 2018).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VdnConfig {
    /// Double Q-learning: the next joint action is the online agents' arg-max, valued by the
    /// targets (van Hasselt et al. 2016); default false (the plain max of the targets, as the
    /// paper's loop).
    pub double_q: bool,
}

/// The `[qmix]` section: QMIX's constants (Rashid et al. 2018); the defaults are PyMARL's
/// (`mixing_embed_dim = 32`, two-layer hypernetworks of width 64, lr 5e-4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QmixConfig {
    /// Double Q-learning, as `[vdn]`'s; default false.
    pub double_q: bool,
    /// Width `E` of the mixer's hidden layer, default 32.
    pub embed_dim: usize,
    /// Hidden widths of the hypernetworks that give the mixing weights `W₁` and `W₂` from
    /// `state()` (ReLU), default `[64]` (an empty list: linear hypernetworks).
    pub hypernet_hidden: Vec<usize>,
    /// Learning rate of the mixer (all four hypernetworks), default 5e-4.
    pub learning_rate: f64,
}

impl Default for QmixConfig {
    fn default() -> Self {
        Self {
            double_q: false,
            embed_dim: 32,
            hypernet_hidden: vec![64],
            learning_rate: 5e-4,
        }
    }
}

impl QmixConfig {
    /// Check every value range; the error names the key (`qmix.…`) and what was expected.
    pub fn check(&self) -> Result<(), CheckError> {
        let bad = |k: &str, v: String, exp: &str| {
            Err((
                format!("qmix.{k}"),
                format!("{v} is out of range: expected {exp}"),
            ))
        };
        if self.embed_dim == 0 {
            return bad("embed_dim", "0".into(), "an integer ≥ 1");
        }
        if self.hypernet_hidden.contains(&0) {
            return bad(
                "hypernet_hidden",
                format!("{:?}", self.hypernet_hidden),
                "widths ≥ 1 (an empty list is a linear hypernetwork)",
            );
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            return bad(
                "learning_rate",
                self.learning_rate.to_string(),
                "a finite number > 0",
            );
        }
        Ok(())
    }
}
