//! The `[ppo]` section: every constant of IPPO and MAPPO (MARL.md) — the PPO-clip update, GAE,
//! the rollout and the critic (`[ppo.critic]`). The defaults are the MAPPO paper's (Yu et al.
//! 2022, `marlbenchmark/on-policy`'s `config.py`) where this loop has the same knob; the gradient
//! clip and Adam's constants are `[train]`'s (`max_grad_norm`, default 10 as MAPPO's), the
//! actors' learning rates the policy sections' (as every algorithm's).

use serde::{Deserialize, Serialize};

use super::CheckError;
use crate::loss::Loss;

/// The `[ppo]` section, shared by `ippo` and `mappo`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Discount γ, default 0.99 (MAPPO's; PPO does not read `train.gamma`).
    pub gamma: f64,
    /// GAE's λ, default 0.95.
    pub gae_lambda: f64,
    /// The ratio clip ε of the surrogate, `clip(ρ, 1 − ε, 1 + ε)`, default 0.2.
    pub clip: f64,
    /// The value clip: `V_old + clip(V − V_old, −c, c)`, default 0.2 (MAPPO clips values with
    /// its `clip_param`); `inf` or `"off"`: the plain value loss.
    #[serde(deserialize_with = "super::norm_or_off")]
    pub value_clip: f64,
    /// Entropy bonus coefficient, default 0.01.
    pub entropy_coef: f64,
    /// Weight of the critic's loss, default 1 (MAPPO's `value_loss_coef`).
    pub value_coef: f64,
    /// The critic's loss ℓ of `V − R`, default `{ kind = "huber", delta = 10.0 }` (MAPPO's).
    pub value_loss: Loss,
    /// Passes over each rollout, default 15 (MAPPO's `ppo_epoch`).
    pub epochs: usize,
    /// Minibatches per pass, default 1 (MAPPO's `num_mini_batch`).
    pub minibatches: usize,
    /// Environment steps per rollout (one update per rollout), default 200 (MAPPO's
    /// `episode_length` with one rollout thread); a rollout may end inside an episode, whose
    /// last step then bootstraps from the critic.
    pub rollout_steps: usize,
    /// Normalise the advantages over the rollout's acting rows (mean 0, std 1, `+ 1e-5`),
    /// default true (MAPPO's).
    pub normalize_advantages: bool,
    /// The critic.
    pub critic: PpoCriticConfig,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            value_clip: 0.2,
            entropy_coef: 0.01,
            value_coef: 1.0,
            value_loss: Loss::Huber { delta: 10.0 },
            epochs: 15,
            minibatches: 1,
            rollout_steps: 200,
            normalize_advantages: true,
            critic: PpoCriticConfig::default(),
        }
    }
}

/// `[ppo.critic] network`: which network the critic is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CriticNetwork {
    /// The actors' kind: the quantum critic for quantum actors, the MLP critic for MLP ones
    /// (QMACN's rule); the default.
    #[default]
    Actor,
    /// The quantum critic (QMACN.md's: `[policy.quantum]`'s layers on `qubits` qubits, readout
    /// `V = w · ⟨Z⟩ + b`, exact and in f64) whatever the actors are.
    Quantum,
    /// The MLP critic (`hidden`, ReLU, one linear output) whatever the actors are.
    Mlp,
}

/// `[ppo.critic]`: the value network — IPPO's per agent on its observation, MAPPO's one on
/// `state()`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoCriticConfig {
    /// Which network, default `"actor"` (the actors' kind).
    pub network: CriticNetwork,
    /// Qubits of the quantum critic, default 4.
    pub qubits: usize,
    /// Initial readout weight `w` of the quantum critic on every qubit, default 10.
    pub scale: f64,
    /// Learning rate of the quantum critic, default 1e-2 (the quantum policy's).
    pub learning_rate: f64,
    /// Hidden widths of the MLP critic, default `[64, 64]` (MAPPO's `hidden_size` 64).
    pub hidden: Vec<usize>,
    /// Learning rate of the MLP critic, default 5e-4 (MAPPO's `critic_lr`).
    pub mlp_learning_rate: f64,
}

impl Default for PpoCriticConfig {
    fn default() -> Self {
        Self {
            network: CriticNetwork::Actor,
            qubits: 4,
            scale: 10.0,
            learning_rate: 1e-2,
            hidden: vec![64, 64],
            mlp_learning_rate: 5e-4,
        }
    }
}

impl PpoConfig {
    /// Check every value range; the error names the key (`ppo.…`) and what was expected.
    pub fn check(&self) -> Result<(), CheckError> {
        let bad = |k: &str, v: String, exp: &str| {
            Err((
                format!("ppo.{k}"),
                format!("{v} is out of range: expected {exp}"),
            ))
        };
        let positive = |x: f64| x.is_finite() && x > 0.0;
        for (k, v) in [("gamma", self.gamma), ("gae_lambda", self.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return bad(k, v.to_string(), "a number in [0, 1]");
            }
        }
        if !positive(self.clip) {
            return bad("clip", self.clip.to_string(), "a finite number > 0");
        }
        if self.value_clip.is_nan() || self.value_clip <= 0.0 {
            return bad(
                "value_clip",
                self.value_clip.to_string(),
                "a number > 0 (inf or \"off\" disables clipping)",
            );
        }
        for (k, v) in [
            ("entropy_coef", self.entropy_coef),
            ("value_coef", self.value_coef),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, v.to_string(), "a finite number ≥ 0");
            }
        }
        if let Loss::Huber { delta } = self.value_loss
            && !positive(delta)
        {
            return bad("value_loss.delta", delta.to_string(), "a finite number > 0");
        }
        for (k, v) in [
            ("epochs", self.epochs),
            ("minibatches", self.minibatches),
            ("rollout_steps", self.rollout_steps),
        ] {
            if v == 0 {
                return bad(k, "0".into(), "an integer ≥ 1");
            }
        }
        let c = &self.critic;
        super::check_critic(
            "ppo",
            super::CriticKeys {
                qubits: c.qubits,
                scale: c.scale,
                learning_rate: c.learning_rate,
                mlp_learning_rate: c.mlp_learning_rate,
                hidden: &c.hidden,
            },
        )
    }
}
