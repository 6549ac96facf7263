//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong when building or running a circuit.
///
/// Bad input is always reported as one of these values, never as a panic.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum QsimError {
    /// The qubit count is zero or above [`crate::MAX_QUBITS`].
    #[error("invalid qubit count {n_qubits}: must be between 1 and {max}")]
    InvalidQubitCount {
        /// The requested qubit count.
        n_qubits: usize,
        /// The largest supported qubit count.
        max: usize,
    },
    /// A gate names a wire that the register does not have.
    #[error("wire {wire} out of range for a {n_qubits}-qubit register")]
    WireOutOfRange {
        /// The offending wire.
        wire: usize,
        /// The register's qubit count.
        n_qubits: usize,
    },
    /// A two-qubit gate names the same wire twice (e.g. a control equal to its target).
    #[error("gate {gate} uses wire {wire} twice (control equal to target)")]
    DuplicateWire {
        /// The gate's name.
        gate: &'static str,
        /// The repeated wire.
        wire: usize,
    },
    /// A gate was given the wrong number of wires.
    #[error("gate {gate} takes {expected} wire(s), got {got}")]
    WrongWireCount {
        /// The gate's name.
        gate: &'static str,
        /// Wires the gate takes.
        expected: usize,
        /// Wires given.
        got: usize,
    },
    /// A gate was given the wrong number of angles.
    #[error("gate {gate} takes {expected} angle(s), got {got}")]
    WrongAngleCount {
        /// The gate's name.
        gate: &'static str,
        /// Angles the gate takes.
        expected: usize,
        /// Angles given.
        got: usize,
    },
    /// An angle refers to a trainable-parameter slot the circuit does not declare.
    #[error("parameter slot {slot} does not exist (circuit has {n_params})")]
    ParamSlotOutOfRange {
        /// The requested slot.
        slot: usize,
        /// Declared parameter count.
        n_params: usize,
    },
    /// An angle refers to an input slot the circuit does not declare.
    #[error("input slot {slot} does not exist (circuit has {n_inputs})")]
    InputSlotOutOfRange {
        /// The requested slot.
        slot: usize,
        /// Declared input count.
        n_inputs: usize,
    },
    /// An angle, scale or value is NaN or infinite where a finite number is required.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which value.
        what: &'static str,
    },
    /// The batch is larger than the simulator was sized for.
    #[error("batch {batch} exceeds the simulator's max batch {max_batch}")]
    BatchTooLarge {
        /// The requested batch.
        batch: usize,
        /// The simulator's capacity.
        max_batch: usize,
    },
    /// A slice has the wrong length for the circuit and batch.
    #[error("{what}: expected length {expected}, got {got}")]
    LengthMismatch {
        /// Which argument.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A call needs the results of a preceding `forward` that has not been run.
    #[error("no forward pass to use: call forward first")]
    NoForward,
    /// A sample index beyond the batch of the last forward pass.
    #[error("sample {sample} out of range for batch {batch}")]
    SampleOutOfRange {
        /// The requested sample.
        sample: usize,
        /// The batch size.
        batch: usize,
    },
    /// Finite-shot sampling was asked for zero shots.
    #[error("shots must be at least 1")]
    ZeroShots,
    /// The finite-difference step is not a positive finite number.
    #[error("finite-difference step {step} must be positive and finite")]
    InvalidStep {
        /// The given step.
        step: f64,
    },
    /// The requested buffers would not fit in memory addressing (qubits × batch too large).
    #[error("state buffer of {n_qubits} qubits × batch {batch} is too large")]
    TooLarge {
        /// Qubit count.
        n_qubits: usize,
        /// Batch size.
        batch: usize,
    },
}
