//! What a run is, in one grammar: a **network** (`quantum`, `mlp`, `mlp-small`) trained by an
//! **algorithm** (`train.algorithm`: `qmdrl`, `qmacn`, `vdn`, `qmix`, `ippo`, `mappo`), or a
//! **scripted controller** named by the environment (`random`, `greedy`, `greedy_replan`:
//! [`marl_env::TrainEnv::scripted_names`]).
//!
//! A run's policy name ([`PolicyKind`], what the command line, sweep files and run folders
//! say) is resolved once, against the configuration, into a [`RunSpec`]; everything that
//! depends on what the run is (validation, the policy sections its identity covers, the
//! network it builds, the algorithm) reads the `RunSpec`, never the name.
//!
//! Kept for existing sweep files, run folders and golden curves: the names `qmacn-quantum` and
//! `qmacn-mlp` (QMACN with that network, whatever `train.algorithm` says — the spelling is
//! the run's label, so its folder and identity do not change), and both spellings of the
//! word separators (`mlp_small` = `mlp-small`, `greedy-replan` = `greedy_replan`; the
//! historical spelling is the label).

use drone_env::DroneEnv;
use marl_env::TrainEnv;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use trainer::{AlgorithmKind, ConfigError};

/// A trainable network of the drone runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Network {
    /// The quantum policy of `[policy.quantum]` (QMDRL's Q-policy).
    Quantum,
    /// The MLP of `[policy.mlp]`.
    Mlp,
    /// The MLP whose parameter count matches the quantum policy (`[policy.mlp_small]`).
    MlpSmall,
}

impl Network {
    /// Every network, in the order quantum, mlp, mlp-small.
    pub const ALL: [Network; 3] = [Network::Quantum, Network::Mlp, Network::MlpSmall];

    /// The name on the command line, in sweep files and run folders.
    pub fn name(self) -> &'static str {
        match self {
            Network::Quantum => "quantum",
            Network::Mlp => "mlp",
            Network::MlpSmall => "mlp-small",
        }
    }

    /// The `[policy.*]` sections a run of this network depends on (`mlp-small` is matched to
    /// the quantum policy, so it depends on `[policy.quantum]` too).
    pub fn sections(self) -> &'static [&'static str] {
        match self {
            Network::Quantum => &["quantum"],
            Network::Mlp => &["mlp"],
            Network::MlpSmall => &["mlp_small", "quantum"],
        }
    }
}

/// A run's policy as named: a network, QMACN with a network (the legacy `qmacn-*` names),
/// or one of the drone environment's scripted controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PolicyKind {
    /// A network, trained by `train.algorithm`.
    Network(Network),
    /// `qmacn-quantum` / `qmacn-mlp`: QMACN with this network, whatever `train.algorithm` says.
    Qmacn(Network),
    /// A scripted controller of the drone environment (no learning).
    Scripted(&'static str),
}

impl PolicyKind {
    /// `quantum`.
    pub const QUANTUM: PolicyKind = PolicyKind::Network(Network::Quantum);
    /// `mlp`.
    pub const MLP: PolicyKind = PolicyKind::Network(Network::Mlp);
    /// `mlp-small`.
    pub const MLP_SMALL: PolicyKind = PolicyKind::Network(Network::MlpSmall);
    /// `qmacn-quantum`.
    pub const QMACN_QUANTUM: PolicyKind = PolicyKind::Qmacn(Network::Quantum);
    /// `qmacn-mlp`.
    pub const QMACN_MLP: PolicyKind = PolicyKind::Qmacn(Network::Mlp);

    /// Every name a run may have: the networks, the legacy QMACN names, then the drone
    /// environment's scripted controllers.
    pub fn every() -> impl Iterator<Item = PolicyKind> {
        Network::ALL
            .into_iter()
            .map(PolicyKind::Network)
            .chain([PolicyKind::QMACN_QUANTUM, PolicyKind::QMACN_MLP])
            .chain(
                DroneEnv::scripted_names()
                    .iter()
                    .map(|n| PolicyKind::Scripted(n)),
            )
    }

    /// The scripted controller `name` of the drone environment (either separator spelling).
    pub fn scripted(name: &str) -> Option<PolicyKind> {
        let wanted = normalise(name);
        DroneEnv::scripted_names()
            .iter()
            .find(|n| normalise(n) == wanted)
            .map(|n| PolicyKind::Scripted(n))
    }

    /// The name used on the command line, in run folders and summaries.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Network(n) => n.name(),
            PolicyKind::Qmacn(Network::Quantum) => "qmacn-quantum",
            PolicyKind::Qmacn(Network::Mlp) => "qmacn-mlp",
            PolicyKind::Qmacn(Network::MlpSmall) => "qmacn-mlp-small",
            PolicyKind::Scripted(name) => name,
        }
    }

    /// Whether it learns (scripted controllers do not).
    pub fn learns(self) -> bool {
        !matches!(self, PolicyKind::Scripted(_))
    }

    /// The network it trains (`None` for a scripted controller).
    pub fn network(self) -> Option<Network> {
        match self {
            PolicyKind::Network(n) | PolicyKind::Qmacn(n) => Some(n),
            PolicyKind::Scripted(_) => None,
        }
    }
}

/// `mlp_small` and `mlp-small` are one name.
fn normalise(name: &str) -> String {
    name.replace('_', "-")
}

impl std::fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for PolicyKind {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let wanted = normalise(s);
        let legacy = [PolicyKind::QMACN_QUANTUM, PolicyKind::QMACN_MLP];
        Network::ALL
            .into_iter()
            .map(PolicyKind::Network)
            .chain(legacy)
            .find(|k| normalise(k.name()) == wanted)
            .or_else(|| PolicyKind::scripted(s))
            .ok_or_else(|| ConfigError {
                origin: "policy name".into(),
                key: None,
                line: None,
                message: format!("unknown policy `{s}`: expected {}", expected_names()),
            })
    }
}

/// The accepted names, for error messages.
pub fn expected_names() -> String {
    let networks: Vec<&str> = Network::ALL.iter().map(|n| n.name()).collect();
    format!(
        "a network ({}; trained by train.algorithm), a scripted controller ({}), or \
         qmacn-quantum / qmacn-mlp (QMACN with that network)",
        networks.join(", "),
        DroneEnv::scripted_names().join(", ")
    )
}

impl Serialize for PolicyKind {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for PolicyKind {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// What a run does, resolved once from its policy name and the configuration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RunWhat {
    /// `network` trained by `algorithm`.
    Learned {
        /// The network.
        network: Network,
        /// The algorithm.
        algorithm: AlgorithmKind,
    },
    /// A scripted controller of the environment.
    Scripted(&'static str),
}

/// A run's resolved kind: its label (the policy name it was asked for, used in folder names,
/// identities and summaries) and what it does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RunSpec {
    /// The policy name, as asked for.
    pub policy: PolicyKind,
    /// What the run does.
    pub what: RunWhat,
}

impl RunSpec {
    /// Resolve `policy` against `train.algorithm` (`configured`).
    pub fn resolve(policy: PolicyKind, configured: AlgorithmKind) -> RunSpec {
        let what = match policy {
            PolicyKind::Network(network) => RunWhat::Learned {
                network,
                algorithm: configured,
            },
            PolicyKind::Qmacn(network) => RunWhat::Learned {
                network,
                algorithm: AlgorithmKind::Qmacn,
            },
            PolicyKind::Scripted(name) => RunWhat::Scripted(name),
        };
        RunSpec { policy, what }
    }

    /// The network it trains (`None`: scripted).
    pub fn network(&self) -> Option<Network> {
        match self.what {
            RunWhat::Learned { network, .. } => Some(network),
            RunWhat::Scripted(_) => None,
        }
    }

    /// The algorithm that trains it (`None`: scripted).
    pub fn algorithm(&self) -> Option<AlgorithmKind> {
        match self.what {
            RunWhat::Learned { algorithm, .. } => Some(algorithm),
            RunWhat::Scripted(_) => None,
        }
    }

    /// The algorithm's name as the run's `summary.json` gives it: the training algorithm's
    /// (`qmdrl`, `qmacn`, `vdn`, `qmix`, `ippo`, `mappo`), or the scripted controller's.
    pub fn algorithm_name(&self) -> &'static str {
        match self.what {
            RunWhat::Learned { algorithm, .. } => algorithm.name(),
            RunWhat::Scripted(name) => name,
        }
    }

    /// Whether it learns.
    pub fn learns(&self) -> bool {
        self.network().is_some()
    }

    /// The `[policy.*]` sections its identity covers (none for a scripted controller).
    pub fn policy_sections(&self) -> &'static [&'static str] {
        self.network().map_or(&[], Network::sections)
    }
}
