//! [`AnyPolicy`]: a quantum or an MLP policy, chosen at run time from a
//! [`crate::PolicyConfig`].

use serde::{Deserialize, Serialize};

use crate::{MlpPolicy, ParamCount, Policy, PolicyError, QuantumPolicy};

/// Either policy kind; implements [`Policy`] by delegation. Serialised externally tagged
/// (`{"quantum": {config, obs_dim, action_count, params}}` in JSON), which works with
/// non-self-describing formats such as postcard too.
// A quantum policy holds its simulator's small buffers inline; agents hold a handful of
// policies, so the variant size difference does not matter and boxing would only add an
// indirection on every call.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AnyPolicy {
    /// The quantum policy.
    Quantum(QuantumPolicy),
    /// The MLP.
    Mlp(MlpPolicy),
}

impl AnyPolicy {
    /// `"quantum"` or `"mlp"`.
    pub fn kind(&self) -> &'static str {
        match self {
            AnyPolicy::Quantum(_) => "quantum",
            AnyPolicy::Mlp(_) => "mlp",
        }
    }

    /// Sets a quantum policy's shot stream ([`QuantumPolicy::set_shot_rng`]); an MLP has
    /// none and ignores it.
    pub fn set_shot_rng(&mut self, rng: rand_chacha::ChaCha8Rng) {
        if let AnyPolicy::Quantum(p) = self {
            p.set_shot_rng(rng);
        }
    }

    /// A quantum policy's shot stream in its current state (to checkpoint it); `None` for
    /// an MLP.
    pub fn shot_rng(&self) -> Option<&rand_chacha::ChaCha8Rng> {
        match self {
            AnyPolicy::Quantum(p) => Some(p.shot_rng()),
            AnyPolicy::Mlp(_) => None,
        }
    }

    fn inner(&self) -> &dyn Policy {
        match self {
            AnyPolicy::Quantum(p) => p,
            AnyPolicy::Mlp(p) => p,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn Policy {
        match self {
            AnyPolicy::Quantum(p) => p,
            AnyPolicy::Mlp(p) => p,
        }
    }
}

impl Policy for AnyPolicy {
    fn obs_dim(&self) -> usize {
        self.inner().obs_dim()
    }
    fn action_count(&self) -> usize {
        self.inner().action_count()
    }
    fn param_count(&self) -> ParamCount {
        self.inner().param_count()
    }
    fn learning_rate(&self) -> f64 {
        self.inner().learning_rate()
    }
    fn forward(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.inner_mut().forward(obs, batch, values)
    }
    fn forward_rows(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.inner_mut().forward_rows(obs, batch, values)
    }
    /// Quantum networks share one simulator call ([`QuantumPolicy`]'s `forward_each`); MLPs
    /// (and a mixed list) run one forward each.
    fn forward_each(
        nets: &mut [&mut Self],
        obs: &[f64],
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        let k = nets.len();
        if !nets.iter().all(|n| matches!(**n, AnyPolicy::Quantum(_))) {
            return crate::policy::forward_each_loop(nets, obs, values);
        }
        let mut quantum: Vec<&mut QuantumPolicy> = Vec::with_capacity(k);
        for net in nets.iter_mut() {
            if let AnyPolicy::Quantum(p) = &mut **net {
                quantum.push(p);
            }
        }
        QuantumPolicy::forward_each(&mut quantum, obs, values)
    }
    fn backward(&mut self, d_values: &[f64]) -> Result<(), PolicyError> {
        self.inner_mut().backward(d_values)
    }
    fn params(&self) -> &[f64] {
        self.inner().params()
    }
    fn params_mut(&mut self) -> &mut [f64] {
        self.inner_mut().params_mut()
    }
    fn grads(&self) -> &[f64] {
        self.inner().grads()
    }
    fn zero_grad(&mut self) {
        self.inner_mut().zero_grad()
    }
    fn set_params(&mut self, src: &[f64]) -> Result<(), PolicyError> {
        self.inner_mut().set_params(src)
    }
    fn last_readout(&self) -> &[f64] {
        self.inner().last_readout()
    }
    fn rng_state(&self) -> Option<rand_chacha::ChaCha8Rng> {
        self.inner().rng_state()
    }
    fn set_rng_state(&mut self, rng: rand_chacha::ChaCha8Rng) {
        self.inner_mut().set_rng_state(rng);
    }
}
