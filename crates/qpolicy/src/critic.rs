//! [`QuantumCritic`]: a value network `V(s)` of one output built from the Q-policy's circuit —
//! QMACN's centralised quantum critic (QMACN.md), a [`Policy`] like any other.
//!
//! Its configuration is [`QuantumCriticConfig`], the one place that says what the critic
//! takes from the actors' `[policy.quantum]` (layers, encoder, angle initialisation) and what
//! it never takes (head, gradient method, noise, shots, precision): the critic is a
//! training-time device and stays exact, adjoint-differentiated and in f64 whatever the
//! actors run in. Whoever builds a critic and whoever validates a configuration for one go
//! through it, so the two cannot disagree.

use crate::{
    GradientMethod, Head, NoiseConfig, ParamCount, Policy, PolicyError, Precision, QuantumConfig,
    QuantumPolicy,
};

/// What a [`QuantumCritic`] is built from: its circuit's configuration, its qubit count and
/// the initial readout weight.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantumCriticConfig {
    circuit: QuantumConfig,
    qubits: usize,
    scale: f64,
}

impl QuantumCriticConfig {
    /// The critic of actors configured by `layers`: their layers, encoder and angle
    /// initialisation on `qubits` qubits, with a fixed unit head (its circuit's values are
    /// `⟨Z_k⟩`), adjoint gradients, no noise, exact expectation values, f64 and the critic's
    /// own `learning_rate`; readout weights start at `scale`.
    pub fn new(layers: &QuantumConfig, qubits: usize, scale: f64, learning_rate: f64) -> Self {
        let circuit = QuantumConfig {
            head: Head::Fixed { scale: 1.0 },
            gradient: GradientMethod::Adjoint,
            learning_rate,
            noise: NoiseConfig::default(),
            shots: 0,
            precision: Precision::F64,
            ..layers.clone()
        };
        Self {
            circuit,
            qubits,
            scale,
        }
    }

    /// The circuit's configuration (as a [`QuantumPolicy`] on `qubits` outputs).
    pub fn circuit(&self) -> &QuantumConfig {
        &self.circuit
    }

    /// Qubits of the critic's circuit.
    pub fn qubits(&self) -> usize {
        self.qubits
    }

    /// Checks that the critic can be built on `state_dim` inputs.
    pub fn validate(&self, state_dim: usize) -> Result<(), PolicyError> {
        if !self.scale.is_finite() {
            return Err(PolicyError::InvalidConfig {
                field: "scale",
                reason: "must be finite",
            });
        }
        self.circuit.validate(state_dim, self.qubits)
    }
}

/// The quantum critic: a re-uploading circuit (QPOLICY.md's layers, `q` qubits, a fixed unit
/// head so that its values are `⟨Z_k⟩`) and the affine readout `V = Σ_k w_k ⟨Z_k⟩ + b`.
///
/// Parameter order: the circuit's angles (as [`QuantumPolicy`]), then `w_0 … w_{q−1}`, then
/// `b`. Always differentiated with the adjoint method, noiseless, in f64
/// ([`QuantumCriticConfig`]).
#[derive(Debug, Clone)]
pub struct QuantumCritic {
    circuit: QuantumPolicy,
    q: usize,
    n_angles: usize,
    learning_rate: f64,
    params: Vec<f64>,
    grads: Vec<f64>,
    z: Vec<f64>,
    dz: Vec<f64>,
    last_batch: usize,
}

impl QuantumCritic {
    /// The critic of [`QuantumCriticConfig::new`]`(layers, qubits, scale, learning_rate)` on
    /// `state_dim` inputs ([`QuantumCritic::from_config`]).
    pub fn new<R: rand::Rng + ?Sized>(
        layers: &QuantumConfig,
        state_dim: usize,
        qubits: usize,
        scale: f64,
        learning_rate: f64,
        rng: &mut R,
    ) -> Result<Self, PolicyError> {
        let config = QuantumCriticConfig::new(layers, qubits, scale, learning_rate);
        Self::from_config(&config, state_dim, rng)
    }

    /// The critic `config` describes on `state_dim` inputs: angles drawn from `rng` as the
    /// circuit's initialisation says, `w = scale` on every qubit and `b = 0`.
    pub fn from_config<R: rand::Rng + ?Sized>(
        config: &QuantumCriticConfig,
        state_dim: usize,
        rng: &mut R,
    ) -> Result<Self, PolicyError> {
        config.validate(state_dim)?;
        let qubits = config.qubits;
        let circuit = QuantumPolicy::new(config.circuit.clone(), state_dim, qubits, rng)?;
        let n_angles = circuit.params().len();
        let mut params = circuit.params().to_vec();
        params.extend(std::iter::repeat_n(config.scale, qubits));
        params.push(0.0);
        Ok(Self {
            circuit,
            q: qubits,
            n_angles,
            learning_rate: config.circuit.learning_rate,
            grads: vec![0.0; params.len()],
            params,
            z: Vec::new(),
            dz: Vec::new(),
            last_batch: 0,
        })
    }

    /// The circuit's configuration as built.
    pub fn circuit_config(&self) -> &QuantumConfig {
        self.circuit.config()
    }
}

impl Policy for QuantumCritic {
    fn obs_dim(&self) -> usize {
        self.circuit.obs_dim()
    }

    fn action_count(&self) -> usize {
        1
    }

    fn param_count(&self) -> ParamCount {
        ParamCount {
            quantum: self.n_angles,
            classical: self.q + 1,
        }
    }

    fn learning_rate(&self) -> f64 {
        self.learning_rate
    }

    fn forward(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        self.last_batch = 0;
        if values.len() != batch {
            return Err(PolicyError::ValuesLength {
                expected: batch,
                got: values.len(),
            });
        }
        self.circuit
            .params_mut()
            .copy_from_slice(&self.params[..self.n_angles]);
        self.z.resize(batch * self.q, 0.0);
        self.circuit.forward(obs, batch, &mut self.z)?;
        let (w, b) = self.params[self.n_angles..].split_at(self.q);
        for (v, z) in values.iter_mut().zip(self.z.chunks_exact(self.q)) {
            *v = w.iter().zip(z).map(|(w, z)| w * z).sum::<f64>() + b[0];
        }
        self.last_batch = batch;
        Ok(())
    }

    fn backward(&mut self, d_values: &[f64]) -> Result<(), PolicyError> {
        if self.last_batch == 0 {
            return Err(PolicyError::BackwardWithoutForward);
        }
        if d_values.len() != self.last_batch {
            return Err(PolicyError::GradLength {
                expected: self.last_batch,
                got: d_values.len(),
            });
        }
        let (n, q) = (self.n_angles, self.q);
        self.dz.resize(self.last_batch * q, 0.0);
        for ((dz, z), &dv) in self
            .dz
            .chunks_exact_mut(q)
            .zip(self.z.chunks_exact(q))
            .zip(d_values)
        {
            for k in 0..q {
                dz[k] = dv * self.params[n + k];
                self.grads[n + k] += dv * z[k];
            }
            self.grads[n + q] += dv;
        }
        self.circuit.zero_grad();
        self.circuit.backward(&self.dz)?;
        for (g, c) in self.grads[..n].iter_mut().zip(self.circuit.grads()) {
            *g += c;
        }
        Ok(())
    }

    fn params(&self) -> &[f64] {
        &self.params
    }

    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    fn grads(&self) -> &[f64] {
        &self.grads
    }

    fn zero_grad(&mut self) {
        self.grads.iter_mut().for_each(|g| *g = 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn states() -> Vec<f64> {
        (0..3 * 22).map(|i| (i as f64 * 0.37).sin()).collect()
    }

    /// The critic of actors configured by `layers` on three 22-dimensional states.
    fn values(layers: &QuantumConfig) -> Vec<u64> {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut c = QuantumCritic::new(layers, 22, 4, 10.0, 1e-2, &mut rng).expect("critic");
        let mut v = vec![0.0; 3];
        c.forward(&states(), 3, &mut v).expect("forward");
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn the_critic_ignores_the_actors_noise_shots_and_precision() {
        let exact = values(&QuantumConfig::default());
        let noisy = QuantumConfig {
            noise: NoiseConfig {
                depolarizing: 0.1,
                readout: 0.05,
                ..NoiseConfig::default()
            },
            shots: 100,
            ..QuantumConfig::default()
        };
        assert_eq!(values(&noisy), exact, "noise and shots");
        // QMACN.md: the critic stays f64 when the actors run in f32 (the f32 kernels give
        // other bits: ⟨Z⟩ within ~1e-6, QPOLICY.md)
        let single = QuantumConfig {
            precision: Precision::F32,
            ..QuantumConfig::default()
        };
        assert_eq!(values(&single), exact, "precision");
        let config = QuantumCriticConfig::new(&single, 4, 10.0, 1e-2);
        assert_eq!(config.circuit().precision, Precision::F64);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let built = QuantumCritic::from_config(&config, 22, &mut rng).expect("critic");
        assert_eq!(built.circuit_config(), config.circuit());
    }

    #[test]
    fn validation_refuses_what_building_refuses() {
        let layers = QuantumConfig::default();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for (qubits, scale, state_dim) in [(0, 10.0, 22), (4, f64::NAN, 22), (4, 10.0, 0)] {
            let config = QuantumCriticConfig::new(&layers, qubits, scale, 1e-2);
            assert!(config.validate(state_dim).is_err(), "{qubits} {scale}");
            assert!(QuantumCritic::from_config(&config, state_dim, &mut rng).is_err());
        }
        let good = QuantumCriticConfig::new(&layers, 4, 10.0, 1e-2);
        good.validate(22).expect("valid");
        let c = QuantumCritic::from_config(&good, 22, &mut rng).expect("critic");
        assert_eq!(c.params().len(), c.param_count().total());
        assert_eq!(
            &c.params()[c.params().len() - 5..],
            &[10.0, 10.0, 10.0, 10.0, 0.0]
        );
    }
}
