//! The [`Policy`] trait: what `mdrl` and `trainer` see of an actor network.

use serde::{Deserialize, Serialize};

/// Number of trainable parameters, split by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ParamCount {
    /// Gate angles of a quantum circuit (0 for a classical network).
    pub quantum: usize,
    /// Classical weights and biases (the quantum policy's readout head, or a whole MLP).
    pub classical: usize,
}

impl ParamCount {
    /// `quantum + classical`.
    pub fn total(&self) -> usize {
        self.quantum + self.classical
    }
}

/// An action-value network `Q(o, ·)` over a discrete action set, evaluated on batches.
///
/// Layouts are row-major: observations are `batch × obs_dim()`, values and their
/// gradients `batch × action_count()`. Parameters are one flat vector whose order each
/// implementation documents.
///
/// `backward` uses what the immediately preceding `forward` cached (the adjoint sweep
/// reuses the forward state); it accumulates into the gradient buffer, which
/// `zero_grad` clears.
pub trait Policy: Send + Sync {
    /// Observation dimension `D`.
    fn obs_dim(&self) -> usize;
    /// Number of actions `A` (the length of a row of values).
    fn action_count(&self) -> usize;
    /// Parameter count split into quantum angles and classical weights.
    fn param_count(&self) -> ParamCount;
    /// The learning rate this policy is configured with (quantum 1e-2, MLP 1e-3 by default).
    fn learning_rate(&self) -> f64;
    /// Batched forward pass: `obs` is `batch × D`, `values` (`batch × A`) is overwritten.
    fn forward(&mut self, obs: &[f64], batch: usize, values: &mut [f64]) -> Result<(), crate::PolicyError>;
    /// Given `∂L/∂values` (`batch × A`) for the batch of the last `forward`, add `∂L/∂params`
    /// into the gradient buffer.
    fn backward(&mut self, d_values: &[f64]) -> Result<(), crate::PolicyError>;
    /// The flat parameter vector.
    fn params(&self) -> &[f64];
    /// The flat parameter vector, writable (optimisers step it in place).
    fn params_mut(&mut self) -> &mut [f64];
    /// The accumulated gradient, same order and length as `params()`.
    fn grads(&self) -> &[f64];
    /// Set every gradient entry to 0.
    fn zero_grad(&mut self);
    /// Copy parameters from another policy of the same shape (hard target update).
    fn copy_params_from(&mut self, other: &dyn Policy) -> Result<(), crate::PolicyError> {
        let src = other.params();
        let dst = self.params_mut();
        if src.len() != dst.len() {
            return Err(crate::PolicyError::ParamLength { expected: dst.len(), got: src.len() });
        }
        dst.copy_from_slice(src);
        Ok(())
    }
}
