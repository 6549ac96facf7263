//! Policies of the drones: the paper's quantum Q-policy and the classical MLP baseline,
//! behind one [`Policy`] trait.
//!
//! - [`QuantumPolicy`]: a data re-uploading parameterised circuit on `q = A` qubits
//!   (`A` = number of actions), simulated with `qsim`; `⟨Z_k⟩` readout and a classical head
//!   `Q(a) = w_a ⟨Z_a⟩ + b_a`. Its module docs give the exact gate and parameter order.
//!   Optional device noise ([`NoiseConfig`]: channels after every gate or layer, readout
//!   error) runs it on `qsim`'s density-matrix simulator, and `shots` turns its values into
//!   seeded shot estimates (`docs/noise.md`); with both off it is the noiseless policy bit
//!   for bit. A calibrated device model ([`DeviceConfig`], `[policy.quantum.device]`) runs
//!   it compiled to the device's native gates under Qiskit Aer's noise model (`qdevice`).
//! - [`MlpPolicy`]: `D → hidden… → A` with ReLU, hand-written backward pass.
//! - [`AnyPolicy`]: either of them, built from a [`PolicyConfig`]; what `mdrl` and
//!   `trainer` hold when they should not care which kind it is.
//! - [`softmax`] and [`greedy_action`]: the paper's action distribution and its arg-max.
//!
//! What this crate is not: it knows nothing about drones, environments, replay or
//! training; it has no optimiser (the trainer steps [`Policy::params_mut`] with
//! [`Policy::grads`] and [`Policy::learning_rate`]) and writes no files.
//!
//! Invariants it owns:
//! - the flat parameter order of each policy (documented in [`quantum`] and [`mlp`]) is
//!   stable: checkpoints and target networks rely on it;
//! - the same seed gives the same initial parameters, and evaluation is deterministic
//!   (plain loops, no run-time CPU dispatch, no threads): bit-identical on any x86-64;
//! - every transcendental function here (softmax's `exp`) is the pure-Rust `libm` crate's,
//!   never std's (glibc picks FMA variants at load time, which may differ across CPUs and
//!   glibc versions); `sqrt`, `+ − × ÷` are IEEE-exact and stay;
//! - a non-finite observation is an error ([`PolicyError::NonFiniteObservation`]), never a
//!   NaN that spreads into the values;
//! - a batch gives the same values and accumulated gradients as its samples one at a time;
//! - serialised policies hold configuration and parameters only; work buffers are rebuilt.

pub mod any;
pub mod config;
pub mod critic;
pub mod device;
mod engine;
pub mod mlp;
mod policy;
pub mod quantum;

pub use any::AnyPolicy;
pub use config::{
    AngleInit, DEFAULT_FD_STEP, EncoderGate, GradientMethod, Head, LayerKind, MlpConfig,
    MlpMatchedConfig, NoiseAfter, NoiseConfig, PolicyConfig, Precision, QuantumConfig,
};
pub use critic::{QuantumCritic, QuantumCriticConfig};
pub use device::{DeviceConfig, DeviceLayout, DeviceReadout, Idle};
pub use mlp::MlpPolicy;
pub use policy::{ParamCount, Policy, greedy_action, softmax};
pub use quantum::QuantumPolicy;

/// Errors of policy construction and evaluation.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// A parameter vector of the wrong length.
    #[error("parameter vector has length {got}, expected {expected}")]
    ParamLength {
        /// expected
        expected: usize,
        /// got
        got: usize,
    },
    /// A quantum policy with 0 actions, i.e. 0 qubits.
    #[error("a quantum policy needs at least one qubit (action)")]
    ZeroQubits,
    /// An MLP with 0 outputs.
    #[error("a policy needs at least one action")]
    ZeroActions,
    /// An observation dimension of 0.
    #[error("a policy needs at least one input")]
    ZeroInputs,
    /// A layer kind other than `u3cu3` or `cu3`.
    #[error("unknown layer kind {0:?} (expected \"u3cu3\" or \"cu3\")")]
    UnknownLayerKind(String),
    /// An encoder gate other than `rx`, `ry` or `rz`.
    #[error("unknown encoder gate {0:?} (expected \"rx\", \"ry\" or \"rz\")")]
    UnknownEncoderGate(String),
    /// A finite-difference step that is not finite and positive.
    #[error("finite-difference step must be finite and > 0, got {0}")]
    InvalidStep(f64),
    /// Another invalid configuration value.
    #[error("invalid configuration: {field} {reason}")]
    InvalidConfig {
        /// The offending field.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// No MLP comes within 10 % of the requested parameter count.
    #[error("no MLP has a parameter count within 10% of {target}")]
    NoParamMatch {
        /// The requested count.
        target: usize,
    },
    /// `forward` called with batch size 0.
    #[error("batch size must be at least 1")]
    EmptyBatch,
    /// Observation slice of the wrong length.
    #[error("observations have length {got}, expected batch × obs_dim = {expected}")]
    ObsLength {
        /// expected
        expected: usize,
        /// got
        got: usize,
    },
    /// Values slice of the wrong length.
    #[error("values have length {got}, expected batch × actions = {expected}")]
    ValuesLength {
        /// expected
        expected: usize,
        /// got
        got: usize,
    },
    /// `∂L/∂values` slice of the wrong length for the last forward's batch.
    #[error(
        "value gradients have length {got}, expected {expected} (last forward's batch × actions)"
    )]
    GradLength {
        /// expected
        expected: usize,
        /// got
        got: usize,
    },
    /// A NaN or infinite observation entry.
    #[error("observation {index} of sample {sample} is not finite ({value})")]
    NonFiniteObservation {
        /// Sample (row) of the batch.
        sample: usize,
        /// Entry within the sample.
        index: usize,
        /// The offending value.
        value: f64,
    },
    /// `backward` without a successful `forward` before it.
    #[error("backward called without a preceding successful forward")]
    BackwardWithoutForward,
    /// An error of the circuit simulator (a bug in the circuit this crate built, if it
    /// happens).
    #[error("circuit simulator: {0}")]
    Sim(#[from] qsim::QsimError),
    /// An invalid `device.*` setting, or a setting a device excludes (`key` is relative to
    /// the quantum configuration, e.g. `device.name` or `noise.depolarizing`).
    #[error("{key}: {message}")]
    DeviceConfig {
        /// The offending key.
        key: &'static str,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The device simulator refused a call (a bug in the circuit this crate built, if it
    /// happens).
    #[error("device simulator: {0}")]
    Device(#[from] qdevice::DeviceError),
}
