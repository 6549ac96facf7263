//! The layered run configuration: built-in defaults ← scenario file ← overrides, validated once.
//!
//! One TOML file holds `name`, the environment (`[env]`, a [`drone_env::Scenario`]), the
//! training section (`[train]`, [`TrainConfig`]), the policy sections (`[policy.quantum]`,
//! `[policy.mlp]`, `[policy.mlp_small]`) and QMACN's constants (`[qmacn]`, [`QmacnConfig`]).
//! Every struct is `deny_unknown_fields` with defaults,
//! so a partial file fills the rest from the built-in values; every error names the file (or
//! the override's origin), the dotted key, the line, and what was expected.

use std::path::Path;

use drone_env::Scenario;
use mdrl::Exploration;
use qpolicy::{MlpConfig, MlpMatchedConfig, PolicyConfig, QuantumConfig};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use toml::Spanned;
use toml::de::{DeTable, DeValue};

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
    /// Global L2 gradient-norm clip, default 10 (`inf` disables).
    pub max_grad_norm: f64,
    /// Adam constants.
    pub adam: AdamConfig,
    /// Exploration, default ε-greedy 1.0 → 0.05 over the first half of the epochs.
    pub exploration: Exploration,
    /// One actor shared by every drone (each keeps its own buffer), default false.
    pub parameter_sharing: bool,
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
            eval_every: 25,
            eval_episodes: 10,
            eval_seed: 1_000_000,
            checkpoint_every: 50,
        }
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
}

impl AlgorithmKind {
    /// The configuration name.
    pub fn name(self) -> &'static str {
        match self {
            AlgorithmKind::Qmdrl => "qmdrl",
            AlgorithmKind::Qmacn => "qmacn",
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
    /// Check every value range; the error is (key below `qmacn.`, message).
    fn check(&self) -> Result<(), (String, String)> {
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
        if c.qubits == 0 {
            return bad("critic.qubits", "0".into(), "an integer ≥ 1");
        }
        if !c.scale.is_finite() {
            return bad("critic.scale", c.scale.to_string(), "a finite number");
        }
        if !positive(c.learning_rate) {
            return bad(
                "critic.learning_rate",
                c.learning_rate.to_string(),
                "a finite number > 0",
            );
        }
        if !positive(c.mlp_learning_rate) {
            return bad(
                "critic.mlp_learning_rate",
                c.mlp_learning_rate.to_string(),
                "a finite number > 0",
            );
        }
        if c.hidden.contains(&0) {
            return bad(
                "critic.hidden",
                format!("{:?}", c.hidden),
                "widths ≥ 1 (an empty list is a linear critic)",
            );
        }
        Ok(())
    }
}

/// `[policy.mlp_small]`: the MLP whose parameter count matches the configured quantum policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MlpSmallConfig {
    /// Learning rate, default 1e-3.
    pub learning_rate: f64,
}

impl Default for MlpSmallConfig {
    fn default() -> Self {
        Self {
            learning_rate: 1e-3,
        }
    }
}

/// `[eval]`: generalisation — the held-out layouts every evaluation also runs on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Number of held-out user layouts, default 10 (0: none).
    pub held_out_layouts: usize,
    /// Held-out layout k is the `fixed` layout drawn from `users.seed = held_out_seed + k`,
    /// default 1 000.
    pub held_out_seed: u64,
}

impl Default for EvalConfig {
    fn default() -> Self {
        Self {
            held_out_layouts: 10,
            held_out_seed: 1000,
        }
    }
}

impl EvalConfig {
    /// The `users.seed` values of the held-out layouts.
    pub fn held_out_seeds(&self) -> impl Iterator<Item = u64> + '_ {
        (0..self.held_out_layouts as u64).map(|k| self.held_out_seed + k)
    }
}

/// The `[policy.*]` sections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct PolicySection {
    /// `[policy.quantum]`.
    pub quantum: QuantumConfig,
    /// `[policy.mlp]`.
    pub mlp: MlpConfig,
    /// `[policy.mlp_small]`.
    pub mlp_small: MlpSmallConfig,
}

/// A whole run configuration (everything but the policy kind and the seed).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// Scenario name (run folders and summaries use it); defaults to the file stem.
    pub name: String,
    /// The environment.
    pub env: Scenario,
    /// Training.
    pub train: TrainConfig,
    /// Evaluation on held-out layouts.
    pub eval: EvalConfig,
    /// Policies.
    pub policy: PolicySection,
    /// QMACN's constants (runs of algorithm `qmacn` only).
    pub qmacn: QmacnConfig,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            name: "default".into(),
            env: Scenario::default(),
            train: TrainConfig::default(),
            eval: EvalConfig::default(),
            policy: PolicySection::default(),
            qmacn: QmacnConfig::default(),
        }
    }
}

/// Which policy (or scripted controller) a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// The quantum policy (QMDRL).
    Quantum,
    /// The MLP of `[policy.mlp]`.
    Mlp,
    /// The MLP parameter-matched to the quantum policy.
    MlpSmall,
    /// The scripted random controller (no learning).
    Random,
    /// The scripted greedy controller (no learning).
    Greedy,
    /// The scripted greedy controller that re-plans when a drone fails (no learning).
    #[serde(rename = "greedy_replan")]
    GreedyReplan,
    /// QMACN (QMACN.md) with quantum actors (`[policy.quantum]`) and the quantum critic,
    /// whatever `train.algorithm` says.
    QmacnQuantum,
    /// QMACN with MLP actors (`[policy.mlp]`) and the MLP critic, whatever `train.algorithm`
    /// says.
    QmacnMlp,
}

impl PolicyKind {
    /// The paper's kinds, in the order quantum, mlp, mlp-small, random, greedy,
    /// greedy_replan (the QMACN kinds are [`PolicyKind::QMACN`]; [`PolicyKind::every`] gives
    /// both).
    pub const ALL: [PolicyKind; 6] = [
        PolicyKind::Quantum,
        PolicyKind::Mlp,
        PolicyKind::MlpSmall,
        PolicyKind::Random,
        PolicyKind::Greedy,
        PolicyKind::GreedyReplan,
    ];

    /// The kinds named for QMACN and its networks: `qmacn-quantum`, `qmacn-mlp`.
    pub const QMACN: [PolicyKind; 2] = [PolicyKind::QmacnQuantum, PolicyKind::QmacnMlp];

    /// Every kind: [`PolicyKind::ALL`], then [`PolicyKind::QMACN`].
    pub fn every() -> impl Iterator<Item = PolicyKind> {
        Self::ALL.into_iter().chain(Self::QMACN)
    }

    /// The algorithm this kind fixes (`qmacn` for the QMACN kinds); `None`: the
    /// configuration's `train.algorithm` decides (scripted kinds have none).
    pub fn algorithm(self) -> Option<AlgorithmKind> {
        match self {
            PolicyKind::QmacnQuantum | PolicyKind::QmacnMlp => Some(AlgorithmKind::Qmacn),
            _ => None,
        }
    }

    /// The network kind behind this kind: `quantum` for `qmacn-quantum`, `mlp` for
    /// `qmacn-mlp`, itself otherwise.
    pub fn network(self) -> PolicyKind {
        match self {
            PolicyKind::QmacnQuantum => PolicyKind::Quantum,
            PolicyKind::QmacnMlp => PolicyKind::Mlp,
            other => other,
        }
    }

    /// The name used on the command line and in run folders.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Quantum => "quantum",
            PolicyKind::Mlp => "mlp",
            PolicyKind::MlpSmall => "mlp-small",
            PolicyKind::Random => "random",
            PolicyKind::Greedy => "greedy",
            PolicyKind::GreedyReplan => "greedy_replan",
            PolicyKind::QmacnQuantum => "qmacn-quantum",
            PolicyKind::QmacnMlp => "qmacn-mlp",
        }
    }

    /// Whether it learns (the scripted controllers do not).
    pub fn learns(self) -> bool {
        self.scripted().is_none()
    }

    /// The environment's scripted controller this kind names (`None`: it learns).
    pub fn scripted(self) -> Option<&'static str> {
        match self {
            PolicyKind::Random => Some("random"),
            PolicyKind::Greedy => Some("greedy"),
            PolicyKind::GreedyReplan => Some("greedy_replan"),
            _ => None,
        }
    }
}

impl std::fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PolicyKind {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        PolicyKind::every()
            .find(|k| k.name() == s)
            .ok_or_else(|| ConfigError {
                origin: "policy name".into(),
                key: None,
                line: None,
                message: format!(
                    "unknown policy `{s}`: expected one of quantum, mlp, mlp-small, random, greedy, greedy_replan, qmacn-quantum, qmacn-mlp"
                ),
            })
    }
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

/// The 1-based line of byte `offset` in `text` (for errors that name a line).
pub fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// The dotted key path whose key or value span contains `offset`. Section tables
/// (`[train]`) do not span their bodies, so every child table is searched.
fn key_at(table: &DeTable<'_>, offset: usize, path: &mut Vec<String>) -> bool {
    for (k, v) in table.iter() {
        path.push(k.get_ref().to_string());
        if k.span().contains(&offset) || descend(v, offset, path) {
            return true;
        }
        if v.span().contains(&offset)
            && !matches!(v.get_ref(), DeValue::Table(_) | DeValue::Array(_))
        {
            return true;
        }
        path.pop();
    }
    false
}

fn descend(v: &Spanned<DeValue<'_>>, offset: usize, path: &mut Vec<String>) -> bool {
    match v.get_ref() {
        DeValue::Table(t) => key_at(t, offset, path) || v.span().contains(&offset),
        DeValue::Array(a) => {
            for (i, item) in a.iter().enumerate() {
                let mark = path.last().cloned();
                if let Some(last) = path.last_mut() {
                    last.push_str(&format!("[{i}]"));
                }
                if descend(item, offset, path) || item.span().contains(&offset) {
                    return true;
                }
                if let (Some(last), Some(m)) = (path.last_mut(), mark) {
                    *last = m;
                }
            }
            v.span().contains(&offset)
        }
        _ => false,
    }
}

/// The line of dotted key `key` (`a.b[2].c`) in the document, falling back to its nearest
/// present ancestor.
fn line_of_key(text: &str, root: &DeTable<'_>, key: &str) -> Option<usize> {
    let mut table = root;
    let mut line = None;
    for seg in key.split('.') {
        let (name, idx) = match seg.split_once('[') {
            Some((n, rest)) => (n, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (seg, None),
        };
        let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == name)?;
        line = Some(line_of(text, k.span().start));
        let mut v = v;
        if let Some(i) = idx
            && let DeValue::Array(a) = v.get_ref()
            && let Some(item) = a.get(i)
        {
            line = Some(line_of(text, item.span().start));
            v = item;
        }
        match v.get_ref() {
            DeValue::Table(t) => table = t,
            _ => break,
        }
    }
    line
}

/// Set dotted `key` in `table` (creating intermediate tables).
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), String> {
    let parts: Vec<&str> = key.split('.').collect();
    let mut t = table;
    for (i, p) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            t.insert((*p).to_string(), value);
            return Ok(());
        }
        let entry = t
            .entry((*p).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry.as_table_mut().ok_or_else(|| {
            format!(
                "`{}` is not a table, so `{key}` cannot be set",
                parts[..=i].join(".")
            )
        })?;
    }
    Ok(())
}

impl RunConfig {
    /// Load `path` on top of the built-in defaults, apply `overrides` in order, validate.
    pub fn load(path: &Path, overrides: &[Override]) -> Result<RunConfig, ConfigError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            origin: origin.clone(),
            key: None,
            line: None,
            message: format!("cannot read: {e}"),
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::from_str_with(&text, &origin, &stem, overrides)
    }

    /// [`RunConfig::load`] on text already read (`origin` names it in errors; `default_name`
    /// is used when the text sets no `name`).
    pub fn from_str_with(
        text: &str,
        origin: &str,
        default_name: &str,
        overrides: &[Override],
    ) -> Result<RunConfig, ConfigError> {
        let doc = DeTable::parse(text).map_err(|e| ConfigError {
            origin: origin.into(),
            key: None,
            line: e.span().map(|s| line_of(text, s.start)),
            message: e.message().to_string(),
        })?;
        let file_err = |e: toml::de::Error| {
            let (key, line) = match e.span() {
                Some(s) => {
                    let mut path = Vec::new();
                    key_at(doc.get_ref(), s.start, &mut path);
                    (
                        if path.is_empty() {
                            None
                        } else {
                            Some(path.join("."))
                        },
                        Some(line_of(text, s.start)),
                    )
                }
                None => (None, None),
            };
            ConfigError {
                origin: origin.into(),
                key,
                line,
                message: e.message().to_string(),
            }
        };
        let mut cfg: RunConfig = toml::from_str(text).map_err(file_err)?;
        let named_in_file = doc
            .get_ref()
            .iter()
            .any(|(k, _)| k.get_ref().as_ref() == "name");
        if !overrides.is_empty() {
            let base: toml::Table = toml::from_str(text).map_err(file_err)?;
            let mut table = base.clone();
            for o in overrides {
                set_key(&mut table, &o.key, o.value.clone()).map_err(|m| ConfigError {
                    origin: o.origin.clone(),
                    key: Some(o.key.clone()),
                    line: None,
                    message: m,
                })?;
            }
            cfg = match toml::Value::Table(table).try_into::<RunConfig>() {
                Ok(c) => c,
                Err(e) => {
                    // name the first override that does not deserialise on its own
                    let mut blame = None;
                    for o in overrides {
                        let mut t = base.clone();
                        if set_key(&mut t, &o.key, o.value.clone()).is_ok()
                            && toml::Value::Table(t).try_into::<RunConfig>().is_err()
                        {
                            blame = Some(o);
                            break;
                        }
                    }
                    let o = blame.unwrap_or(&overrides[overrides.len() - 1]);
                    return Err(ConfigError {
                        origin: o.origin.clone(),
                        key: Some(o.key.clone()),
                        line: None,
                        message: format!("{} (value {})", e.message().trim(), o.value),
                    });
                }
            };
        }
        let name_overridden = overrides.iter().any(|o| o.key == "name");
        if !named_in_file && !name_overridden {
            cfg.name = default_name.to_string();
        }
        if let Err((key, message)) = cfg.check() {
            let o = overrides.iter().rev().find(|o| {
                key == o.key
                    || key.starts_with(&format!("{}.", o.key))
                    || key.starts_with(&format!("{}[", o.key))
                    || o.key.starts_with(&format!("{key}."))
            });
            return Err(match o {
                Some(o) => ConfigError {
                    origin: o.origin.clone(),
                    key: Some(key),
                    line: None,
                    message,
                },
                None => match line_of_key(text, doc.get_ref(), &key) {
                    Some(line) => ConfigError {
                        origin: origin.into(),
                        key: Some(key),
                        line: Some(line),
                        message,
                    },
                    None => ConfigError {
                        origin: "built-in defaults".into(),
                        key: Some(key),
                        line: None,
                        message,
                    },
                },
            });
        }
        Ok(cfg)
    }

    /// Validate every value range; the error names the dotted key (with the `env.` /
    /// `train.` / `policy.` prefix) and what was expected.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check().map_err(|(key, message)| ConfigError {
            origin: "configuration".into(),
            key: Some(key),
            line: None,
            message,
        })
    }

    /// A `fixed` training layout must lie outside the held-out set.
    fn check_held_out(&self) -> Result<(), (String, String)> {
        let u = &self.env.users;
        let e = &self.eval;
        if u.layout == drone_env::UserLayout::Fixed && e.held_out_seeds().any(|s| s == u.seed) {
            return Err((
                "env.users.seed".into(),
                format!(
                    "{} is one of the held-out layouts (eval.held_out_seed = {} with {} layouts): \
                     expected a training layout outside {}..={}",
                    u.seed,
                    e.held_out_seed,
                    e.held_out_layouts,
                    e.held_out_seed,
                    e.held_out_seed + e.held_out_layouts as u64 - 1
                ),
            ));
        }
        Ok(())
    }

    fn check(&self) -> Result<(), (String, String)> {
        self.check_held_out()?;
        if self.name.is_empty() || self.name.contains(['/', '\\']) {
            return Err((
                "name".into(),
                format!(
                    "`{}`: expected a non-empty name without path separators",
                    self.name
                ),
            ));
        }
        self.env.validate().map_err(|e| {
            (
                format!("env.{}", e.key),
                format!("{} is out of range: expected {}", e.value, e.expected),
            )
        })?;
        let t = &self.train;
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
        self.qmacn.check()?;
        let (d, a) = self.dims();
        self.policy
            .quantum
            .validate(d, a)
            .map_err(|e| ("policy.quantum".to_string(), e.to_string()))?;
        self.policy
            .mlp
            .validate(d, a)
            .map_err(|e| ("policy.mlp".to_string(), e.to_string()))?;
        let lr = self.policy.mlp_small.learning_rate;
        if !(lr.is_finite() && lr > 0.0) {
            return Err((
                "policy.mlp_small.learning_rate".into(),
                format!("{lr} is out of range: expected a finite number > 0"),
            ));
        }
        Ok(())
    }

    /// [`RunConfig::validate`], plus what only the selected policy needs: for `mlp-small`,
    /// that an MLP matching the quantum policy's parameter count exists (other policies do not
    /// care whether `[policy.mlp_small]` can be matched).
    pub fn validate_for(&self, kind: PolicyKind) -> Result<(), ConfigError> {
        self.validate()?;
        if self.algorithm_for(kind) == Some(AlgorithmKind::Qmacn) {
            self.check_qmacn(kind)?;
        }
        if kind == PolicyKind::MlpSmall {
            let (d, a) = self.dims();
            self.policy_config(kind)
                .and_then(|c| c.resolve(d, a).map(|_| ()))
                .map_err(|e| ConfigError {
                    origin: "configuration".into(),
                    key: Some("policy.mlp_small".into()),
                    line: None,
                    message: e.to_string(),
                })?;
        }
        Ok(())
    }

    /// The algorithm a run of `kind` uses: the kind's own ([`PolicyKind::algorithm`]), else
    /// `train.algorithm`; `None` for scripted kinds.
    pub fn algorithm_for(&self, kind: PolicyKind) -> Option<AlgorithmKind> {
        if kind.scripted().is_some() {
            return None;
        }
        Some(kind.algorithm().unwrap_or(self.train.algorithm))
    }

    /// What a QMACN run needs beyond [`RunConfig::validate`]: per-drone actors (no parameter
    /// sharing), an actor network it can read as logits (quantum or MLP), and a quantum critic
    /// that can be built on `state()`.
    fn check_qmacn(&self, kind: PolicyKind) -> Result<(), ConfigError> {
        let err = |key: &str, message: String| ConfigError {
            origin: "configuration".into(),
            key: Some(key.into()),
            line: None,
            message,
        };
        if self.train.parameter_sharing {
            return Err(err(
                "train.parameter_sharing",
                "true is not supported by train.algorithm = \"qmacn\": its actors are per drone"
                    .into(),
            ));
        }
        match kind.network() {
            PolicyKind::Quantum => {
                let mut critic = self.policy.quantum.clone();
                critic.head = qpolicy::Head::Fixed { scale: 1.0 };
                critic.learning_rate = self.qmacn.critic.learning_rate;
                critic
                    .validate(self.state_dim(), self.qmacn.critic.qubits)
                    .map_err(|e| err("qmacn.critic", e.to_string()))
            }
            PolicyKind::Mlp => Ok(()),
            other => Err(err(
                "train.algorithm",
                format!(
                    "\"qmacn\" trains quantum or mlp actors, not `{other}` (use qmacn-quantum or qmacn-mlp)"
                ),
            )),
        }
    }

    /// Dimension of the drone environment's global `state()`: `3N + G²` (`G` =
    /// `env.world.state_grid`; `3N + 16` by default).
    pub fn state_dim(&self) -> usize {
        3 * self.env.drones.count + self.env.world.state_grid * self.env.world.state_grid
    }

    /// Observation dimension and action count of the configured environment
    /// (`3N + 4` and [`drone_env::ACTION_COUNT`]).
    pub fn dims(&self) -> (usize, usize) {
        (3 * self.env.drones.count + 4, drone_env::ACTION_COUNT)
    }

    /// The policy configuration a learning kind stands for (scripted kinds, which have no
    /// network, get the parameter-matched MLP; it is used only to validate the section).
    pub fn policy_config(&self, kind: PolicyKind) -> Result<PolicyConfig, qpolicy::PolicyError> {
        Ok(match kind.network() {
            PolicyKind::Quantum => PolicyConfig::Quantum(self.policy.quantum.clone()),
            PolicyKind::Mlp => PolicyConfig::Mlp(self.policy.mlp.clone()),
            // scripted kinds have no network; the matched MLP stands in only for validation
            PolicyKind::MlpSmall
            | PolicyKind::QmacnQuantum
            | PolicyKind::QmacnMlp
            | PolicyKind::Random
            | PolicyKind::Greedy
            | PolicyKind::GreedyReplan => PolicyConfig::MlpMatched(MlpMatchedConfig {
                quantum: self.policy.quantum.clone(),
                learning_rate: self.policy.mlp_small.learning_rate,
            }),
        })
    }

    /// The fully resolved configuration as TOML (what `config.toml` holds).
    pub fn to_toml_string(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError {
            origin: "configuration".into(),
            key: None,
            line: None,
            message: format!("cannot encode as TOML: {e}"),
        })
    }

    /// SHA-256 (hex) of [`RunConfig::to_toml_string`], covering the whole resolved
    /// configuration including every `[policy.*]` section: equal hashes mean equal resolved
    /// configs. Not a run's identity (see [`RunConfig::hash_for`]).
    pub fn hash(&self) -> Result<String, ConfigError> {
        Ok(hex(&Sha256::digest(self.to_toml_string()?.as_bytes())))
    }

    /// The `[policy.*]` sections a run of `kind` depends on: `quantum`, `mlp`, `mlp_small`
    /// and `quantum` (its widths are matched to the quantum policy), none for the scripted
    /// `random` / `greedy`; the QMACN kinds those of their network (the top-level `[qmacn]`
    /// section is covered by [`RunConfig::hash_for`] for every run of algorithm `qmacn`).
    pub fn policy_sections(kind: PolicyKind) -> &'static [&'static str] {
        match kind.network() {
            PolicyKind::Quantum => &["quantum"],
            PolicyKind::Mlp => &["mlp"],
            PolicyKind::MlpSmall => &["mlp_small", "quantum"],
            PolicyKind::Random
            | PolicyKind::Greedy
            | PolicyKind::GreedyReplan
            | PolicyKind::QmacnQuantum
            | PolicyKind::QmacnMlp => &[],
        }
    }

    /// The identity hash of a run of `kind` (SHA-256 hex; what `config.toml`'s identity line,
    /// checkpoints and `summary.json`'s `config_hash` hold): it covers `name`, `[env]`,
    /// `[train]` and only the policy sections of [`RunConfig::policy_sections`], so editing
    /// another policy's section leaves finished runs of `kind` valid; `[qmacn]` only when the
    /// run's algorithm is `qmacn` ([`RunConfig::algorithm_for`]), so the paper's runs keep
    /// their identities.
    pub fn hash_for(&self, kind: PolicyKind) -> Result<String, ConfigError> {
        let err = |m: String| ConfigError {
            origin: "configuration".into(),
            key: None,
            line: None,
            message: format!("cannot encode as TOML: {m}"),
        };
        let mut table = match toml::Value::try_from(self).map_err(|e| err(e.to_string()))? {
            toml::Value::Table(t) => t,
            _ => return Err(err("not a table".into())),
        };
        let mut all = match table.remove("policy") {
            Some(toml::Value::Table(t)) => t,
            _ => toml::Table::new(),
        };
        if self.algorithm_for(kind) != Some(AlgorithmKind::Qmacn) {
            table.remove("qmacn");
        }
        let mut kept = toml::Table::new();
        for &k in Self::policy_sections(kind) {
            if let Some(v) = all.remove(k) {
                kept.insert(k.to_string(), v);
            }
        }
        if !kept.is_empty() {
            table.insert("policy".into(), toml::Value::Table(kept));
        }
        let text = toml::to_string(&table).map_err(|e| err(e.to_string()))?;
        Ok(hex(&Sha256::digest(text.as_bytes())))
    }
}

/// Lower-case hex of bytes.
pub(crate) fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
