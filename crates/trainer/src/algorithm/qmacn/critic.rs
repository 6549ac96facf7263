//! QMACN's centralised critic as the algorithm builds it: one description ([`Critic`]) that
//! building and validating a configuration both go through.

use qpolicy::{
    MlpConfig, MlpPolicy, Policy, PolicyConfig, PolicyError, QuantumCritic, QuantumCriticConfig,
};

use crate::config::QmacnCriticConfig;

/// The critic `V(state)` QMACN trains for its actors (QMACN.md): quantum actors get the
/// quantum critic ([`QuantumCriticConfig`]: their layers, exact and in f64 whatever noise,
/// shots or precision they run with), any other actors the MLP critic.
#[derive(Debug, Clone, PartialEq)]
pub enum Critic {
    /// The quantum critic.
    Quantum(QuantumCriticConfig),
    /// The MLP critic `state() → hidden… → 1` (ReLU).
    Mlp(MlpConfig),
}

impl Critic {
    /// The critic of `[qmacn.critic]` (`config`) for actors configured by `actors`.
    pub fn for_actors(actors: &PolicyConfig, config: &QmacnCriticConfig) -> Self {
        match actors {
            PolicyConfig::Quantum(layers) => Critic::Quantum(QuantumCriticConfig::new(
                layers,
                config.qubits,
                config.scale,
                config.learning_rate,
            )),
            PolicyConfig::Mlp(_) | PolicyConfig::MlpMatched(_) => Critic::Mlp(MlpConfig {
                hidden: config.hidden.clone(),
                learning_rate: config.mlp_learning_rate,
            }),
        }
    }

    /// Checks that the critic can be built on `state_dim` inputs ([`Critic::build`] fails
    /// exactly when this does).
    pub fn validate(&self, state_dim: usize) -> Result<(), PolicyError> {
        match self {
            Critic::Quantum(c) => c.validate(state_dim),
            Critic::Mlp(c) => c.validate(state_dim, 1),
        }
    }

    /// The critic on `state_dim` inputs, initialised from `rng`.
    pub fn build<R: rand::Rng + ?Sized>(
        &self,
        state_dim: usize,
        rng: &mut R,
    ) -> Result<Box<dyn Policy>, PolicyError> {
        Ok(match self {
            Critic::Quantum(c) => Box::new(QuantumCritic::from_config(c, state_dim, rng)?),
            Critic::Mlp(c) => {
                c.validate(state_dim, 1)?;
                Box::new(MlpPolicy::new(c.clone(), state_dim, 1, rng)?)
            }
        })
    }
}

/// The MLP critic `state() → hidden… → 1` (ReLU), weights from `rng`.
pub fn mlp_critic<R: rand::Rng + ?Sized>(
    hidden: &[usize],
    state_dim: usize,
    learning_rate: f64,
    rng: &mut R,
) -> Result<MlpPolicy, PolicyError> {
    MlpPolicy::new(
        MlpConfig {
            hidden: hidden.to_vec(),
            learning_rate,
        },
        state_dim,
        1,
        rng,
    )
}
