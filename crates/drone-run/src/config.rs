//! The drone runs' layered configuration: built-in defaults ← scenario file ← overrides,
//! validated once ([`trainer::config::load_layered`]).
//!
//! One TOML file holds `name`, the environment (`[env]`, a [`drone_env::Scenario`]), the
//! training section (`[train]`, [`TrainConfig`]), the held-out layouts (`[eval]`), the
//! policy sections (`[policy.quantum]`, `[policy.mlp]`, `[policy.mlp_small]`), QMACN's
//! constants (`[qmacn]`, [`QmacnConfig`]), VDN's and QMIX's (`[vdn]`, `[qmix]`) and IPPO's and
//! MAPPO's (`[ppo]`, [`PpoConfig`]). Every struct is `deny_unknown_fields` with
//! defaults, so a partial file fills the rest from the built-in values; every error names the
//! file (or the override's origin), the dotted key, the line, and what was expected.

use std::path::Path;

use drone_env::Scenario;
use qpolicy::{MlpConfig, MlpMatchedConfig, PolicyConfig, QuantumConfig};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use trainer::algorithm::{Critic, Dims, PpoKind, critic_inputs, ppo_critic};
use trainer::config::{CheckError, load_layered};
use trainer::{
    AlgorithmKind, ConfigError, Override, PpoConfig, QmacnConfig, QmixConfig, TrainConfig,
    VdnConfig,
};

use crate::spec::{Network, PolicyKind, RunSpec, RunWhat};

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
    /// The `users.seed` values of the held-out layouts (the range is checked by
    /// [`RunConfig::validate`] not to overflow).
    pub fn held_out_seeds(&self) -> impl Iterator<Item = u64> + '_ {
        (0..self.held_out_layouts as u64).map(|k| self.held_out_seed.saturating_add(k))
    }

    /// The last held-out seed, `None` when there are no layouts or the range overflows.
    fn last_seed(&self) -> Option<u64> {
        let n = u64::try_from(self.held_out_layouts).ok()?;
        self.held_out_seed.checked_add(n.checked_sub(1)?)
    }

    fn check(&self) -> Result<(), CheckError> {
        if self.held_out_layouts > 0 && self.last_seed().is_none() {
            return Err((
                "eval.held_out_seed".into(),
                format!(
                    "{} is out of range: expected held_out_seed + held_out_layouts - 1 ≤ {} \
                     (with {} layouts)",
                    self.held_out_seed,
                    u64::MAX,
                    self.held_out_layouts
                ),
            ));
        }
        Ok(())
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

/// A whole run configuration (everything but the policy and the seed).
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
    /// VDN's constants (runs of algorithm `vdn` only).
    pub vdn: VdnConfig,
    /// QMIX's constants (runs of algorithm `qmix` only).
    pub qmix: QmixConfig,
    /// IPPO's and MAPPO's constants (runs of algorithm `ippo` or `mappo` only).
    pub ppo: PpoConfig,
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
            vdn: VdnConfig::default(),
            qmix: QmixConfig::default(),
            ppo: PpoConfig::default(),
        }
    }
}

fn configuration_error(key: &str, message: String) -> ConfigError {
    ConfigError {
        origin: "configuration".into(),
        key: Some(key.into()),
        line: None,
        message,
    }
}

/// A quantum configuration's error under `section`: a device error names its own key
/// (`policy.quantum.device.name`, `policy.quantum.noise.depolarizing`, …) so its line is found.
fn quantum_error(section: &str, e: qpolicy::PolicyError) -> (String, String) {
    match &e {
        qpolicy::PolicyError::DeviceConfig { key, message } => {
            (format!("{section}.{key}"), message.clone())
        }
        _ => (section.to_string(), e.to_string()),
    }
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
    /// is used when neither the text nor an override sets `name`).
    pub fn from_str_with(
        text: &str,
        origin: &str,
        default_name: &str,
        overrides: &[Override],
    ) -> Result<RunConfig, ConfigError> {
        load_layered(
            text,
            origin,
            overrides,
            |cfg: &mut RunConfig, is_set| {
                if !is_set("name") {
                    cfg.name = default_name.to_string();
                }
            },
            RunConfig::check,
        )
    }

    /// Validate every value range; the error names the dotted key (with the `env.` /
    /// `train.` / `policy.` prefix) and what was expected.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check()
            .map_err(|(key, message)| configuration_error(&key, message))
    }

    fn check(&self) -> Result<(), CheckError> {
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
        self.train.check()?;
        self.eval.check()?;
        self.qmacn.check()?;
        self.qmix.check()?;
        self.ppo.check()?;
        let (d, a) = self.dims();
        self.policy
            .quantum
            .validate(d, a)
            .map_err(|e| quantum_error("policy.quantum", e))?;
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

    /// A training run's `fixed` layout must lie outside the held-out set (a bare environment,
    /// e.g. one a user builds to evaluate an agent on a held-out layout, may use any).
    fn check_held_out(&self) -> Result<(), ConfigError> {
        let u = &self.env.users;
        let e = &self.eval;
        if u.layout == drone_env::UserLayout::Fixed && e.held_out_seeds().any(|s| s == u.seed) {
            return Err(configuration_error(
                "env.users.seed",
                format!(
                    "{} is one of the held-out layouts (eval.held_out_seed = {} with {} layouts): \
                     expected a training layout outside {}..={}",
                    u.seed,
                    e.held_out_seed,
                    e.held_out_layouts,
                    e.held_out_seed,
                    e.last_seed().unwrap_or(u64::MAX)
                ),
            ));
        }
        Ok(())
    }

    /// Resolve a run's policy name into what the run is, once, and validate everything that
    /// run needs beyond [`RunConfig::validate`]: a training layout outside the held-out set;
    /// for QMACN, per-drone actors and a critic that can be built on `state()`; for
    /// `mlp-small`, that an MLP matching the quantum policy's parameter count exists.
    pub fn resolve(&self, policy: PolicyKind) -> Result<RunSpec, ConfigError> {
        self.validate()?;
        self.check_held_out()?;
        let spec = self.spec(policy);
        if let RunWhat::Learned { network, algorithm } = spec.what {
            if algorithm == AlgorithmKind::Qmacn {
                self.check_qmacn(network)?;
            }
            if let Some(kind) = ppo_kind(algorithm) {
                self.check_ppo_critic(network, kind)?;
            }
            self.check_sharing(network, algorithm)?;
            if network == Network::MlpSmall {
                let (d, a) = self.dims();
                self.policy_config(network)
                    .resolve(d, a)
                    .map_err(|e| configuration_error("policy.mlp_small", e.to_string()))?;
            }
        }
        Ok(spec)
    }

    /// What a run of `policy` is under this configuration, without validation.
    pub fn spec(&self, policy: PolicyKind) -> RunSpec {
        RunSpec::resolve(policy, self.train.algorithm)
    }

    /// What a QMACN run needs: per-drone actors (no parameter sharing), an actor network it
    /// can read as logits (quantum or MLP), and a critic that can be built on `state()`.
    fn check_qmacn(&self, network: Network) -> Result<(), ConfigError> {
        if self.train.parameter_sharing {
            return Err(configuration_error(
                "train.parameter_sharing",
                "true is not supported by train.algorithm = \"qmacn\": its actors are per drone"
                    .into(),
            ));
        }
        match network {
            Network::Quantum => {
                Critic::for_actors(&self.policy_config(network), &self.qmacn.critic)
                    .validate(self.state_dim())
                    .map_err(|e| configuration_error("qmacn.critic", e.to_string()))
            }
            Network::Mlp => Ok(()),
            Network::MlpSmall => Err(configuration_error(
                "train.algorithm",
                "\"qmacn\" trains quantum or mlp actors, not `mlp-small` (use qmacn-quantum or \
                 qmacn-mlp)"
                    .into(),
            )),
        }
    }

    /// IPPO's and MAPPO's critic (`[ppo.critic]`) must be buildable on its input: the state
    /// (MAPPO) or the observation, with the agent's one-hot when shared (IPPO).
    fn check_ppo_critic(&self, network: Network, kind: PpoKind) -> Result<(), ConfigError> {
        let critic = ppo_critic(
            &self.ppo.critic,
            &self.policy_config(network),
            &self.policy.quantum,
        );
        let inputs = critic_inputs(kind, self.agent_dims(), self.train.share_parameters);
        critic
            .validate(inputs)
            .map_err(|e| configuration_error("ppo.critic", format!("on {inputs} inputs: {e}")))
    }

    /// The sizes a multi-agent learner is built for.
    pub fn agent_dims(&self) -> Dims {
        Dims {
            agents: self.env.drones.count,
            obs_dim: self.dims().0,
            state_dim: self.state_dim(),
        }
    }

    /// Parameter sharing: `train.share_parameters` (one network, the agent's one-hot after
    /// its observation) is VDN's, QMIX's, IPPO's and MAPPO's, and its network must take the
    /// longer input; `train.parameter_sharing` (the paper's, without the index) is the paper
    /// loop's.
    fn check_sharing(&self, network: Network, algorithm: AlgorithmKind) -> Result<(), ConfigError> {
        let one_hot = matches!(
            algorithm,
            AlgorithmKind::Vdn | AlgorithmKind::Qmix | AlgorithmKind::Ippo | AlgorithmKind::Mappo
        );
        let name = algorithm.name();
        if self.train.share_parameters && !one_hot {
            return Err(configuration_error(
                "train.share_parameters",
                format!(
                    "true is supported by train.algorithm = \"vdn\", \"qmix\", \"ippo\" or \
                     \"mappo\", not \"{name}\" (the paper's loop shares with \
                     train.parameter_sharing)"
                ),
            ));
        }
        if self.train.parameter_sharing && one_hot {
            return Err(configuration_error(
                "train.parameter_sharing",
                format!(
                    "true is the paper loop's sharing; \"{name}\" shares one network with the \
                     agent's one-hot by train.share_parameters = true"
                ),
            ));
        }
        if self.train.share_parameters {
            let (d, a) = self.dims();
            let inputs = d + self.env.drones.count;
            let checked = match self.policy_config(network) {
                PolicyConfig::Quantum(q) => q.validate(inputs, a),
                PolicyConfig::Mlp(m) => m.validate(inputs, a),
                PolicyConfig::MlpMatched(m) => m.resolve(inputs, a).map(|_| ()),
            };
            checked.map_err(|e| {
                configuration_error(
                    "train.share_parameters",
                    format!("the shared network on {inputs} inputs: {e}"),
                )
            })?;
        }
        Ok(())
    }

    /// Dimension of the drone environment's global `state()`.
    pub fn state_dim(&self) -> usize {
        self.env.state_dim()
    }

    /// Observation dimension and action count of the configured environment.
    pub fn dims(&self) -> (usize, usize) {
        (self.env.observation_dim(), drone_env::ACTION_COUNT)
    }

    /// The policy configuration of `network`.
    pub fn policy_config(&self, network: Network) -> PolicyConfig {
        match network {
            Network::Quantum => PolicyConfig::Quantum(self.policy.quantum.clone()),
            Network::Mlp => PolicyConfig::Mlp(self.policy.mlp.clone()),
            Network::MlpSmall => PolicyConfig::MlpMatched(MlpMatchedConfig {
                quantum: self.policy.quantum.clone(),
                learning_rate: self.policy.mlp_small.learning_rate,
            }),
        }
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

    /// The identity hash of a run of `policy` (SHA-256 hex; what `config.toml`'s identity
    /// line, checkpoints and `summary.json`'s `config_hash` hold): it covers `name`, `[env]`,
    /// `[train]`, `[eval]` and only the policy sections of [`RunSpec::policy_sections`], so
    /// editing another policy's section leaves finished runs valid; `[qmacn]`, `[vdn]` and
    /// `[qmix]` (and `[ppo]`, IPPO's and MAPPO's) only when the run's algorithm is theirs, so
    /// the paper's runs keep their
    /// identities; a scripted controller's does not depend on `train.algorithm`.
    pub fn hash_for(&self, policy: PolicyKind) -> Result<String, ConfigError> {
        self.identity_hash(&self.spec(policy))
    }

    /// [`RunConfig::hash_for`] of a resolved run.
    pub fn identity_hash(&self, spec: &RunSpec) -> Result<String, ConfigError> {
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
        // a scripted controller trains nothing: its identity is the same under any
        // train.algorithm (the default's, so existing identities hold), and a sweep's
        // algorithm axis runs it once
        if !spec.learns()
            && let Some(toml::Value::Table(train)) = table.get_mut("train")
        {
            let default = AlgorithmKind::default().name();
            train.insert("algorithm".into(), toml::Value::String(default.into()));
        }
        for (kind, section) in [
            (AlgorithmKind::Qmacn, "qmacn"),
            (AlgorithmKind::Vdn, "vdn"),
            (AlgorithmKind::Qmix, "qmix"),
        ] {
            if spec.algorithm() != Some(kind) {
                table.remove(section);
            }
        }
        if spec.algorithm().and_then(ppo_kind).is_none() {
            table.remove("ppo");
        }
        let mut kept = toml::Table::new();
        for &k in spec.policy_sections() {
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

/// IPPO or MAPPO, when `algorithm` is one of them.
pub fn ppo_kind(algorithm: AlgorithmKind) -> Option<PpoKind> {
    match algorithm {
        AlgorithmKind::Ippo => Some(PpoKind::Ippo),
        AlgorithmKind::Mappo => Some(PpoKind::Mappo),
        _ => None,
    }
}

/// Lower-case hex of bytes.
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}
