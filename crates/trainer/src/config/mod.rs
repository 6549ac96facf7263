//! The generic core's configuration: the `[train]` section ([`TrainConfig`]), the algorithm
//! choice ([`AlgorithmKind`]), QMACN's constants ([`QmacnConfig`]), VDN's and QMIX's
//! ([`VdnConfig`], [`QmixConfig`]) and IPPO's and MAPPO's ([`PpoConfig`]), with their range
//! checks; [`ConfigError`] and [`Override`]; and [`load_layered`], which reads any
//! application's configuration as built-in defaults ← file ← overrides with errors that name
//! file, key and line. An application's whole configuration (the drone runs': `drone_run::RunConfig`)
//! embeds these sections.

use mdrl::Exploration;
use serde::{Deserialize, Serialize};

mod layered;
mod ppo;
mod valuemix;

pub use layered::{CheckError, line_of, load_layered};
pub use ppo::{CriticNetwork, PpoConfig, PpoCriticConfig};
pub use valuemix::{QmixConfig, VdnConfig};

use crate::loss::Loss;
use crate::optim::{AdamConfig, TargetUpdate};

/// The `[train]` section; defaults are TRAINING.md's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// The training algorithm, default `"qmdrl"` (the paper's independent learners).
    pub algorithm: AlgorithmKind,
    /// Epochs (one episode each), default 1 000.
    pub epochs: usize,
    /// Discount γ, default 0.95.
    pub gamma: f64,
    /// Minibatch size, default 32 (per drone; with parameter sharing each ready drone adds one).
    pub batch_size: usize,
    /// Replay capacity per drone, default 50 000.
    pub buffer_capacity: usize,
    /// Transitions a drone's buffer must hold before that drone trains, default 500.
    pub warmup: usize,
    /// Train every this many environment steps, default 1.
    pub train_every: usize,
    /// Target update rule, default `{ kind = "hard", every = 200 }`.
    pub target_update: TargetUpdate,
    /// TD loss, default `{ kind = "mse" }`.
    pub loss: Loss,
    /// Global L2 gradient-norm clip, default 10 (`inf` or `"off"` disables).
    #[serde(deserialize_with = "norm_or_off")]
    pub max_grad_norm: f64,
    /// Adam constants.
    pub adam: AdamConfig,
    /// Exploration, default ε-greedy 1.0 → 0.05 over the first half of the epochs.
    pub exploration: Exploration,
    /// One actor shared by every drone (each keeps its own buffer), default false.
    pub parameter_sharing: bool,
    /// VDN, QMIX, IPPO and MAPPO: one network for all agents, each agent's observation followed by the
    /// one-hot of its index (MARL.md), default false. Written only when true, so the
    /// identities of runs that never set it are unchanged.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub share_parameters: bool,
    /// Evaluate after every epoch `e` with `(e + 1) % eval_every == 0`, default 25.
    pub eval_every: usize,
    /// Evaluation episodes, default 10.
    pub eval_episodes: usize,
    /// The evaluation episodes' seeds are the draws of stream 1 of this seed, default 1 000 000
    /// (the same for every policy and run; see docs/training.md, "Random streams").
    pub eval_seed: u64,
    /// Checkpoint every this many epochs, default 50.
    pub checkpoint_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            algorithm: AlgorithmKind::Qmdrl,
            epochs: 1000,
            gamma: 0.95,
            batch_size: 32,
            buffer_capacity: 50_000,
            warmup: 500,
            train_every: 1,
            target_update: TargetUpdate::default(),
            loss: Loss::Mse,
            max_grad_norm: 10.0,
            adam: AdamConfig::default(),
            exploration: Exploration::default(),
            parameter_sharing: false,
            share_parameters: false,
            eval_every: 25,
            eval_episodes: 10,
            eval_seed: 1_000_000,
            checkpoint_every: 50,
        }
    }
}

impl TrainConfig {
    /// Check every value range; the error names the key (`train.…`) and what was expected.
    pub fn check(&self) -> Result<(), CheckError> {
        let t = self;
        let bad = |k: &str, v: String, exp: &str| {
            Err((
                format!("train.{k}"),
                format!("{v} is out of range: expected {exp}"),
            ))
        };
        if t.epochs == 0 {
            return bad("epochs", "0".into(), "an integer ≥ 1");
        }
        if !(0.0..=1.0).contains(&t.gamma) {
            return bad("gamma", t.gamma.to_string(), "a number in [0, 1]");
        }
        for (k, v) in [
            ("batch_size", t.batch_size),
            ("buffer_capacity", t.buffer_capacity),
            ("warmup", t.warmup),
            ("train_every", t.train_every),
            ("eval_every", t.eval_every),
            ("eval_episodes", t.eval_episodes),
            ("checkpoint_every", t.checkpoint_every),
        ] {
            if v == 0 {
                return bad(k, "0".into(), "an integer ≥ 1");
            }
        }
        if t.warmup > t.buffer_capacity {
            return bad(
                "warmup",
                t.warmup.to_string(),
                "at most train.buffer_capacity",
            );
        }
        match t.target_update {
            TargetUpdate::Hard { every: 0 } => {
                return bad("target_update.every", "0".into(), "an integer ≥ 1");
            }
            TargetUpdate::Soft { tau } if !(tau > 0.0 && tau <= 1.0) => {
                return bad("target_update.tau", tau.to_string(), "a number in (0, 1]");
            }
            _ => {}
        }
        if let Loss::Huber { delta } = t.loss
            && !(delta.is_finite() && delta > 0.0)
        {
            return bad("loss.delta", delta.to_string(), "a finite number > 0");
        }
        if t.max_grad_norm.is_nan() || t.max_grad_norm <= 0.0 {
            return bad(
                "max_grad_norm",
                t.max_grad_norm.to_string(),
                "a number > 0 (inf disables clipping)",
            );
        }
        let a = &t.adam;
        if !(0.0..1.0).contains(&a.beta1) {
            return bad("adam.beta1", a.beta1.to_string(), "a number in [0, 1)");
        }
        if !(0.0..1.0).contains(&a.beta2) {
            return bad("adam.beta2", a.beta2.to_string(), "a number in [0, 1)");
        }
        if !(a.eps.is_finite() && a.eps > 0.0) {
            return bad("adam.eps", a.eps.to_string(), "a finite number > 0");
        }
        match t.exploration {
            Exploration::EpsilonGreedy { schedule: s } => {
                if !(0.0..=1.0).contains(&s.start) {
                    return bad(
                        "exploration.schedule.start",
                        s.start.to_string(),
                        "a number in [0, 1]",
                    );
                }
                if !(0.0..=1.0).contains(&s.end) {
                    return bad(
                        "exploration.schedule.end",
                        s.end.to_string(),
                        "a number in [0, 1]",
                    );
                }
                if !(0.0..=1.0).contains(&s.fraction) {
                    return bad(
                        "exploration.schedule.fraction",
                        s.fraction.to_string(),
                        "a number in [0, 1]",
                    );
                }
            }
            Exploration::Boltzmann { temperature } => {
                if !(temperature.is_finite() && temperature > 0.0) {
                    return bad(
                        "exploration.temperature",
                        temperature.to_string(),
                        "a finite number > 0",
                    );
                }
            }
        }
        Ok(())
    }
}

/// `train.algorithm`: which training algorithm a run uses.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AlgorithmKind {
    /// The paper's loop: independent ε-greedy Q-learners with replay and target actors.
    #[default]
    Qmdrl,
    /// QMACN.md: per-drone actors trained on-policy against one centralised critic of the
    /// global state (`[qmacn]`).
    Qmacn,
    /// VDN (MARL.md): per-agent Q-networks trained on the team reward through
    /// `Q_tot = Σ_i Q_i` (`[vdn]`).
    Vdn,
    /// QMIX (MARL.md): per-agent Q-networks mixed into `Q_tot` by a monotonic network whose
    /// weights come from hypernetworks on `state()` (`[qmix]`).
    Qmix,
    /// IPPO (MARL.md): PPO-clip actors, each agent with its own critic on its observation
    /// (`[ppo]`).
    Ippo,
    /// MAPPO (MARL.md): PPO-clip actors and one centralised critic on `state()` (`[ppo]`).
    Mappo,
}

impl AlgorithmKind {
    /// The configuration name.
    pub fn name(self) -> &'static str {
        match self {
            AlgorithmKind::Qmdrl => "qmdrl",
            AlgorithmKind::Qmacn => "qmacn",
            AlgorithmKind::Vdn => "vdn",
            AlgorithmKind::Qmix => "qmix",
            AlgorithmKind::Ippo => "ippo",
            AlgorithmKind::Mappo => "mappo",
        }
    }
}

/// The `[qmacn]` section: every constant of QMACN.md, with the spec's defaults. Used only by
/// runs whose algorithm is `qmacn` (and only those runs' identities cover it). The discount,
/// the gradient-norm clip and the Adam constants are the `[train]` ones (`gamma`,
/// `max_grad_norm`, `adam`), as in the paper's loop; the actors' learning rates are the
/// policy sections'.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QmacnConfig {
    /// Inverse temperature β of the actors' softmax `π = softmax(β · f(o))`, default 1.
    pub beta: f64,
    /// Entropy bonus coefficient `c_H`, default 0.01.
    pub entropy_coef: f64,
    /// Hard-copy the critic into the target critic after every epoch `e` with
    /// `(e + 1) % target_every_epochs == 0`, default 10.
    pub target_every_epochs: usize,
    /// Adam steps of the critic and of each actor on every episode, default 1.
    pub updates_per_epoch: usize,
    /// The critic.
    pub critic: QmacnCriticConfig,
}

impl Default for QmacnConfig {
    fn default() -> Self {
        Self {
            beta: 1.0,
            entropy_coef: 0.01,
            target_every_epochs: 10,
            updates_per_epoch: 1,
            critic: QmacnCriticConfig::default(),
        }
    }
}

/// `[qmacn.critic]`: the centralised critic `V(state)`. Quantum actors get the quantum
/// critic (re-uploading circuit on `qubits` qubits with `[policy.quantum]`'s layers, encoder
/// and angle initialisation, readout `V = w · ⟨Z⟩ + b`), MLP actors the MLP critic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QmacnCriticConfig {
    /// Qubits of the quantum critic, default 4.
    pub qubits: usize,
    /// Initial readout weight `w` of the quantum critic on every qubit, default 10.
    pub scale: f64,
    /// Learning rate of the quantum critic, default 1e-2.
    pub learning_rate: f64,
    /// Hidden widths of the MLP critic, default `[64, 64]`.
    pub hidden: Vec<usize>,
    /// Learning rate of the MLP critic, default 1e-3.
    pub mlp_learning_rate: f64,
}

impl Default for QmacnCriticConfig {
    fn default() -> Self {
        Self {
            qubits: 4,
            scale: 10.0,
            learning_rate: 1e-2,
            hidden: vec![64, 64],
            mlp_learning_rate: 1e-3,
        }
    }
}

impl QmacnConfig {
    /// Check every value range; the error names the key (`qmacn.…`) and what was expected.
    pub fn check(&self) -> Result<(), CheckError> {
        let bad = |k: &str, v: String, exp: &str| {
            Err((
                format!("qmacn.{k}"),
                format!("{v} is out of range: expected {exp}"),
            ))
        };
        let positive = |x: f64| x.is_finite() && x > 0.0;
        if !positive(self.beta) {
            return bad("beta", self.beta.to_string(), "a finite number > 0");
        }
        if !(self.entropy_coef.is_finite() && self.entropy_coef >= 0.0) {
            return bad(
                "entropy_coef",
                self.entropy_coef.to_string(),
                "a finite number ≥ 0",
            );
        }
        if self.target_every_epochs == 0 {
            return bad("target_every_epochs", "0".into(), "an integer ≥ 1");
        }
        if self.updates_per_epoch == 0 {
            return bad("updates_per_epoch", "0".into(), "an integer ≥ 1");
        }
        let c = &self.critic;
        check_critic(
            "qmacn",
            CriticKeys {
                qubits: c.qubits,
                scale: c.scale,
                learning_rate: c.learning_rate,
                mlp_learning_rate: c.mlp_learning_rate,
                hidden: &c.hidden,
            },
        )
    }
}

/// The critic keys of `[qmacn.critic]` and `[ppo.critic]`.
pub(crate) struct CriticKeys<'a> {
    pub qubits: usize,
    pub scale: f64,
    pub learning_rate: f64,
    pub mlp_learning_rate: f64,
    pub hidden: &'a [usize],
}

/// Check the critic keys of section `section` (`qmacn`, `ppo`) one way; the error names the
/// key (`{section}.critic.…`) and what was expected.
pub(crate) fn check_critic(section: &str, c: CriticKeys<'_>) -> Result<(), CheckError> {
    let bad = |k: &str, v: String, exp: &str| {
        Err((
            format!("{section}.critic.{k}"),
            format!("{v} is out of range: expected {exp}"),
        ))
    };
    if c.qubits == 0 {
        return bad("qubits", "0".into(), "an integer ≥ 1");
    }
    if !c.scale.is_finite() {
        return bad("scale", c.scale.to_string(), "a finite number");
    }
    for (k, v) in [
        ("learning_rate", c.learning_rate),
        ("mlp_learning_rate", c.mlp_learning_rate),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return bad(k, v.to_string(), "a finite number > 0");
        }
    }
    if c.hidden.contains(&0) {
        return bad(
            "hidden",
            format!("{:?}", c.hidden),
            "widths ≥ 1 (an empty list is a linear critic)",
        );
    }
    Ok(())
}

/// A configuration error: where it came from, which key, which line, and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ConfigError {
    /// The file path, the override's origin (e.g. `--set`), or `built-in defaults`.
    pub origin: String,
    /// The dotted key, when known.
    pub key: Option<String>,
    /// 1-based line in the file, when known.
    pub line: Option<usize>,
    /// What went wrong and what was expected.
    pub message: String,
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.origin)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(k) = &self.key {
            write!(f, ": key `{k}`")?;
        }
        write!(f, ": {}", self.message)
    }
}

/// One `key = value` override on top of the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// Dotted key, e.g. `train.epochs`.
    pub key: String,
    /// The value.
    pub value: toml::Value,
    /// Where it came from, e.g. `--set` or `sweep file paper.toml`.
    pub origin: String,
}

impl Override {
    /// Parse `key=value` as given to `--set` (the value is TOML; a bare word is a string).
    pub fn parse_cli(s: &str) -> Result<Override, ConfigError> {
        let err = |m: String| ConfigError {
            origin: "--set".into(),
            key: None,
            line: None,
            message: m,
        };
        let (k, v) = s
            .split_once('=')
            .ok_or_else(|| err(format!("`{s}`: expected key=value")))?;
        let key = k.trim().to_string();
        if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
            return Err(err(format!(
                "`{s}`: expected a dotted key such as train.epochs"
            )));
        }
        let v = v.trim();
        let value = match toml::from_str::<toml::Table>(&format!("v = {v}")) {
            Ok(mut t) => t
                .remove("v")
                .unwrap_or_else(|| toml::Value::String(v.to_string())),
            Err(_) => toml::Value::String(v.to_string()),
        };
        Ok(Override {
            key,
            value,
            origin: "--set".into(),
        })
    }
}

/// `max_grad_norm`: a number, or the word `"off"` for no clipping (`inf`).
fn norm_or_off<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    // binary formats (postcard checkpoints) carry the number; only text formats accept the word
    if !d.is_human_readable() {
        return f64::deserialize(d);
    }
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Norm {
        Number(f64),
        Word(String),
    }
    match Norm::deserialize(d)? {
        Norm::Number(x) => Ok(x),
        Norm::Word(w) if w == "off" => Ok(f64::INFINITY),
        Norm::Word(w) => Err(serde::de::Error::custom(format!(
            "`{w}`: expected a number > 0, inf or \"off\""
        ))),
    }
}
