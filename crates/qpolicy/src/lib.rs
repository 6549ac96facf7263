//! placeholder: the Policy trait is in policy.rs; QuantumPolicy and MlpPolicy come with issue 3.
mod policy;
pub use policy::{ParamCount, Policy};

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
}
